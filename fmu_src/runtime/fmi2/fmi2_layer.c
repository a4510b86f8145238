/*
 * The project's FMI 2.0 co-simulation layer, stage 1: one C file for every FMU
 * of the project (as the Modelica Reference-FMUs have one FMI layer for all
 * models), compiled by build_fmu.py once per FMU into
 * binaries/<platform>/<MODEL_IDENTIFIER>.so.
 *
 * What is done here, in C, without Python:
 * - the FMI 2.0 co-simulation state machine: a call in a state where the
 *   standard does not allow it returns fmi2Error with a log line and changes
 *   nothing;
 * - argument checks: null pointers, value references (bounds, type,
 *   causality, variability), step size and communication point, GUID,
 *   interface type, resource URI (fully percent-decoded);
 * - the value buffer of all variables (Integer values are stored as exact
 *   doubles); fmi2Set and fmi2Get copy into and out of it without calling
 *   Python, so only fmi2DoStep, initialisation and state calls cross into
 *   Python; String parameters (../common/fmu_strings.h) are held by the Python
 *   slave, fmi2SetString hands a copy to it, fmi2GetString returns the layer's
 *   own copy;
 * - FMU states as self-contained blobs (header with magic, format version,
 *   GUID and size, the value buffer, the machine state and the Python
 *   model's state): fmi2GetFMUstate into an existing state reuses it,
 *   fmi2SetFMUstate is all or nothing, serialised states of another FMU or
 *   build are refused;
 * - loading (../common/runtime.c): libpython is found and loaded (RTLD_GLOBAL) only
 *   when the host process has no Python, so hosts need no LD_PRELOAD; a
 *   Python host's own interpreter (CPython 3.9 to 3.13) is used as it is,
 *   and a second libpython is never loaded; the interpreter is started once
 *   per process under a lock every FMU binary shares; then this binary's own
 *   bridge (stage 2) is loaded, RTLD_LOCAL.
 *
 * Threading (FMI 2.0): one instance must not be called from two threads at
 * once; different instances, of this FMU or others, may be called from
 * different threads at the same time, fmi2Instantiate and fmi2FreeInstance
 * included. Every symbol but the fmi2 functions is hidden, and the binary is
 * linked with -Bsymbolic, so no other FMU binary in the process can bind or
 * interpose its helpers.
 *
 * Error statuses: an invalid call or argument returns fmi2Error and leaves
 * the instance as it was; an error of the model (a Python exception, failed
 * initialisation) returns fmi2Error and puts the instance into the Error
 * state, from which fmi2Reset, fmi2SetFMUstate, fmi2GetXXX and
 * fmi2FreeInstance remain; a step the model rejects (fmi2Discard) leaves its
 * state and outputs as they were, puts the instance into StepFailed, and
 * fmi2SetFMUstate or fmi2Reset make it step again. When the model cannot
 * continue from its state (the plant at the pitch singularity, a non-finite
 * state), the fmi2Discard comes with a terminate request:
 * fmi2GetBooleanStatus(fmi2Terminated) is then true (FMI 2.0 section 4.2.3: the
 * slave wants to terminate the simulation; fmi2LastSuccessfulTime is the time it
 * stopped at) until fmi2SetFMUstate or fmi2Reset; after any other discard it is
 * false. fmi2Fatal is never
 * returned. Nothing runs at process exit; an interpreter this layer started is
 * never finalised.
 *
 * Build-time definitions: MODEL_IDENTIFIER, FMU_GUID, BUNDLE_PACKAGE, and
 * those of runtime.c. Run-time overrides: AUVFMU_LIBPYTHON (path of the
 * libpython to load in a host without Python), AUVFMU_PYTHONHOME (that
 * interpreter's prefix); see runtime.c for the search order.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi2Functions.h"
#include "bridge.h"
#include "runtime.h"
#include "state_blob.h"

#define STR_(x) #x
#define STR(x) STR_(x)

/* ------------------------------------------------------------------------ */
/* states of the FMI 2.0 co-simulation state machine                        */
/* ------------------------------------------------------------------------ */
enum {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    StepComplete = 1 << 2,
    StepFailed = 1 << 3,
    Terminated = 1 << 4,
    ErrorState = 1 << 5,
};

#define ANY_STATE (Instantiated | InitializationMode | StepComplete | StepFailed | Terminated | ErrorState)
#define MASK_SetDebugLogging ANY_STATE
#define MASK_FreeInstance ANY_STATE
#define MASK_SetupExperiment Instantiated
#define MASK_EnterInitializationMode Instantiated
#define MASK_ExitInitializationMode InitializationMode
#define MASK_Terminate (StepComplete | StepFailed)
#define MASK_Reset ANY_STATE
#define MASK_Get (InitializationMode | StepComplete | StepFailed | Terminated | ErrorState)
#define MASK_SetReal (Instantiated | InitializationMode | StepComplete)
#define MASK_SetInteger (Instantiated | InitializationMode | StepComplete)
#define MASK_SetString (Instantiated | InitializationMode | StepComplete)
#define MASK_FMUstate ANY_STATE
#define MASK_DoStep StepComplete
#define MASK_GetStatus (StepComplete | StepFailed | Terminated)
#define MASK_InputDerivatives (Instantiated | InitializationMode | StepComplete)
#define MASK_OutputDerivatives (StepComplete | StepFailed | Terminated | ErrorState)

static const char *state_name(int s)
{
    switch (s) {
    case Instantiated: return "Instantiated";
    case InitializationMode: return "InitializationMode";
    case StepComplete: return "StepComplete";
    case StepFailed: return "StepFailed";
    case Terminated: return "Terminated";
    case ErrorState: return "Error";
    default: return "unknown";
    }
}

/* log categories (modelDescription.xml lists the same names) */
static const char *CATEGORIES[] = {"logStatusError", "logStatusWarning", "logStatusDiscard",
                                   "logAll"};
#define N_CATEGORIES 4

#define INSTANCE_MAGIC 0x46554D41u  /* "AMUF" */
#define STATE_MAGIC 0x54534D41u     /* "AMST" */

typedef struct {
    unsigned magic;
    char *name;
    fmi2CallbackFunctions cb;
    int logging_on;
    unsigned categories;        /* bit i: CATEGORIES[i] enabled */
    int state;
    double time;                /* current communication point */
    double start_time;
    int stop_defined;
    double stop_time;
    int inputs_dirty, params_dirty;
    int terminal;               /* the model asked to terminate (fmi2Terminated) */
    size_t n;
    double *values;             /* owned by the bridge slave */
    const unsigned char *table; /* 3 n bytes: type r/i/s, causality i/o/p, variability c/f/t */
    char **strings;             /* copies of the String parameters (fmu_strings.h) */
    BridgeSlave *slave;
    void *states;               /* the live FMU states it made (fmu_states.h) */
    const Bridge *bridge;       /* this binary's bridge (runtime.h) */
} Instance;


/* ------------------------------------------------------------------------ */
/* logging                                                                   */
/* ------------------------------------------------------------------------ */
static int category_index(const char *category)
{
    for (int i = 0; i < N_CATEGORIES; i++)
        if (category && strcmp(category, CATEGORIES[i]) == 0) return i;
    return N_CATEGORIES - 1;
}

static void log_text(Instance *c, fmi2Status status, const char *category, const char *text)
{
    if (!c || !c->cb.logger) return;
    int idx = category_index(category);
    /* errors always reach the host; everything else when logging is on and the
     * category is enabled */
    if (status < fmi2Error && !(c->logging_on && (c->categories & (1u << idx)))) return;
    /* The logger's message is a printf format. Hosts written in C format it,
     * hosts calling through ctypes (fmpy) cannot read variadic arguments: pass
     * the text itself as the format, with '%' doubled. */
    size_t len = strlen(text), extra = 0;
    for (size_t i = 0; i < len; i++) extra += text[i] == '%';
    char *fmt = malloc(len + extra + 1);
    if (!fmt) return;
    for (size_t i = 0, j = 0; i <= len; i++) {
        fmt[j++] = text[i];
        if (text[i] == '%') fmt[j++] = '%';
    }
    c->cb.logger(c->cb.componentEnvironment, c->name ? c->name : "?", status, CATEGORIES[idx], fmt);
    free(fmt);
}

static void logf_(Instance *c, fmi2Status status, const char *category, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static void logf_(Instance *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    char buf[1024];          /* messages are never cut: a longer one is allocated */
    va_list ap, again;
    va_start(ap, fmt);
    va_copy(again, ap);
    int len = vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (len >= (int)sizeof buf) {
        char *big = malloc((size_t)len + 1);
        if (big) {
            vsnprintf(big, (size_t)len + 1, fmt, again);
            log_text(c, status, category, big);
            free(big);
            va_end(again);
            return;
        }
    }
    va_end(again);
    log_text(c, status, category, buf);
}

#define LOG_ERROR(c, ...) logf_(c, fmi2Error, "logStatusError", __VA_ARGS__)

static void bridge_log(void *env, int status, const char *category, const char *message)
{
    log_text((Instance *)env, (fmi2Status)status, category, message);
}

/* ------------------------------------------------------------------------ */
/* helpers                                                                   */
/* ------------------------------------------------------------------------ */
static Instance *checked(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    return (c && c->magic == INSTANCE_MAGIC) ? c : NULL;
}

static int allowed(Instance *c, int mask, const char *fn)
{
    if (c->state & mask) return 1;
    LOG_ERROR(c, "%s: illegal call sequence: not allowed in state %s", fn, state_name(c->state));
    return 0;
}

#define ENTER(fn, mask)                                   \
    Instance *c = checked(comp);                          \
    if (!c) return fmi2Error;                             \
    if (!allowed(c, mask, fn)) return fmi2Error;

static int null_args(Instance *c, const char *fn, size_t nvr, const void *vr, const void *value)
{
    if (nvr > 0 && (!vr || !value)) {
        LOG_ERROR(c, "%s: vr[] or value[] is NULL with nvr = %zu", fn, nvr);
        return 1;
    }
    return 0;
}

static char type_of(Instance *c, fmi2ValueReference vr) { return (char)c->table[3 * vr]; }
static char causality_of(Instance *c, fmi2ValueReference vr) { return (char)c->table[3 * vr + 1]; }
static char variability_of(Instance *c, fmi2ValueReference vr) { return (char)c->table[3 * vr + 2]; }

static int check_vr(Instance *c, const char *fn, fmi2ValueReference vr, char type)
{
    if ((size_t)vr >= c->n) {
        LOG_ERROR(c, "%s: value reference %u does not exist (the FMU has 0..%zu)", fn, vr, c->n - 1);
        return 0;
    }
    if (type_of(c, vr) != type) {
        char t = type_of(c, vr);
        LOG_ERROR(c, "%s: value reference %u is %s, not %s", fn, vr,
                  t == 'r' ? "a Real" : t == 'i' ? "an Integer" : "a String",
                  type == 'r' ? "Real" : type == 'i' ? "Integer" : "String");
        return 0;
    }
    return 1;
}

static int check_settable(Instance *c, const char *fn, fmi2ValueReference vr)
{
    char cz = causality_of(c, vr), va = variability_of(c, vr);
    if (cz == 'o') {
        LOG_ERROR(c, "%s: value reference %u is an output and cannot be set", fn, vr);
        return 0;
    }
    if (cz == 'p' && va == 'f' && !(c->state & (Instantiated | InitializationMode))) {
        LOG_ERROR(c, "%s: value reference %u is a fixed parameter: it can only be set before "
                     "fmi2ExitInitializationMode", fn, vr);
        return 0;
    }
    return 1;
}

static void mark_dirty(Instance *c, fmi2ValueReference vr)
{
    if (causality_of(c, vr) == 'p') c->params_dirty = 1;
    else c->inputs_dirty = 1;
}

/* results of model calls: an error puts the instance into the Error state */
static fmi2Status model_status(Instance *c, int st)
{
    if (st >= BRIDGE_ERROR) {
        c->state = ErrorState;
        return fmi2Error;
    }
    return (fmi2Status)st;
}

/* percent-decode a file URI (file:///p, file:/p, file://localhost/p) or take
 * an absolute path; returns a malloc'd path or NULL */
static char *uri_to_path(const char *uri, const char **why)
{
    const char *p = uri;
    if (!uri || !*uri) { *why = "no resource location given"; return NULL; }
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            if (strncmp(p, "localhost/", 10) == 0) p += 9;
            else if (*p != '/') { *why = "the resource URI names a remote host"; return NULL; }
        }
    } else if (*p != '/') {
        *why = "the resource location is neither a file URI nor an absolute path";
        return NULL;
    }
    size_t len = strlen(p);
    char *out = malloc(len + 1);
    if (!out) { *why = "out of memory"; return NULL; }
    size_t j = 0;
    for (size_t i = 0; i < len; i++) {
        if (p[i] == '%') {
            int hi, lo;
            char h1 = i + 1 < len ? p[i + 1] : 0, h2 = i + 2 < len ? p[i + 2] : 0;
            hi = (h1 >= '0' && h1 <= '9') ? h1 - '0' : (h1 >= 'a' && h1 <= 'f') ? h1 - 'a' + 10
               : (h1 >= 'A' && h1 <= 'F') ? h1 - 'A' + 10 : -1;
            lo = (h2 >= '0' && h2 <= '9') ? h2 - '0' : (h2 >= 'a' && h2 <= 'f') ? h2 - 'a' + 10
               : (h2 >= 'A' && h2 <= 'F') ? h2 - 'A' + 10 : -1;
            if (hi < 0 || lo < 0 || (hi == 0 && lo == 0)) {
                free(out);
                *why = "the resource URI has an invalid percent escape";
                return NULL;
            }
            out[j++] = (char)(hi * 16 + lo);
            i += 2;
        } else {
            out[j++] = p[i];
        }
    }
    while (j > 1 && out[j - 1] == '/') j--;
    out[j] = '\0';
    return out;
}

#include "fmu_strings.h"

static void states_release(Instance *c);     /* fmu_states.h, below */

static void free_instance(Instance *c)
{
    if (!c) return;
    states_release(c);           /* the FMU states the host did not free */
    if (c->slave && c->bridge) {
        c->bridge->destroy(c->slave);
        runtime_instance_freed();
    }
    strings_free(c);
    c->magic = 0;
    free(c->name);
    free(c);
}

/* ------------------------------------------------------------------------ */
/* FMI 2.0: common functions                                                 */
/* ------------------------------------------------------------------------ */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)visible;
    if (!functions) return NULL;
    Instance *c = calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->magic = INSTANCE_MAGIC;
    c->cb = *functions;
    c->logging_on = loggingOn ? 1 : 0;
    c->categories = (1u << N_CATEGORIES) - 1;
    c->name = strdup(instanceName ? instanceName : "");
    c->state = Instantiated;
    const char *why = NULL;
    char *res = NULL, *bundle = NULL;
    if (!instanceName || !*instanceName) {
        LOG_ERROR(c, "fmi2Instantiate: instanceName must be a non-empty string");
        goto fail;
    }
    if (fmuType != fmi2CoSimulation) {
        LOG_ERROR(c, "fmi2Instantiate: %s supports co-simulation only (fmuType = %d requested)",
                  STR(MODEL_IDENTIFIER), (int)fmuType);
        goto fail;
    }
    if (!fmuGUID || strcmp(fmuGUID, FMU_GUID) != 0) {
        LOG_ERROR(c, "fmi2Instantiate: GUID %s does not match this FMU's %s (a modelDescription.xml "
                     "of another build?)", fmuGUID ? fmuGUID : "(null)", FMU_GUID);
        goto fail;
    }
    res = uri_to_path(fmuResourceLocation, &why);
    if (!res) {
        LOG_ERROR(c, "fmi2Instantiate: resource location %s: %s",
                  fmuResourceLocation ? fmuResourceLocation : "(null)", why);
        goto fail;
    }
    size_t blen = strlen(res) + 16;
    bundle = malloc(blen);
    if (!bundle) goto fail;
    snprintf(bundle, blen, "%s/python", res);
    struct stat sb;
    if (stat(bundle, &sb) != 0 || !S_ISDIR(sb.st_mode)) {
        LOG_ERROR(c, "fmi2Instantiate: no Python bundle at %s (resource location %s)", bundle,
                  fmuResourceLocation);
        goto fail;
    }
    char load_why[1024];
    c->bridge = runtime_bridge(load_why, sizeof load_why);
    if (!c->bridge) {
        LOG_ERROR(c, "fmi2Instantiate: %s", load_why);
        goto fail;
    }
    c->slave = c->bridge->create(bundle, BUNDLE_PACKAGE, c->name, res, FMU_GUID, 2, bridge_log, c,
                                 &c->values, &c->n, &c->table);
    if (!c->slave) goto fail;
    runtime_instance_created();
    if (strings_init(c)) goto fail;
    c->inputs_dirty = c->params_dirty = 1;
    free(res);
    free(bundle);
    return c;
fail:
    free(res);
    free(bundle);
    free_instance(c);
    return NULL;
}

void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = checked(comp);
    if (c) free_instance(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging", MASK_SetDebugLogging)
    if (nCategories > 0 && !categories) {
        LOG_ERROR(c, "fmi2SetDebugLogging: categories is NULL with nCategories = %zu", nCategories);
        return fmi2Error;
    }
    unsigned mask = 0;
    for (size_t i = 0; i < nCategories; i++) {
        int k = -1;
        for (int j = 0; j < N_CATEGORIES; j++)
            if (categories[i] && strcmp(categories[i], CATEGORIES[j]) == 0) k = j;
        if (k < 0) {
            LOG_ERROR(c, "fmi2SetDebugLogging: unknown log category %s (known: logStatusError, "
                         "logStatusWarning, logStatusDiscard, logAll)",
                      categories[i] ? categories[i] : "(null)");
            return fmi2Error;
        }
        mask |= 1u << k;
    }
    c->logging_on = loggingOn ? 1 : 0;
    c->categories = nCategories ? mask : (1u << N_CATEGORIES) - 1;
    if (c->categories & (1u << (N_CATEGORIES - 1))) c->categories = (1u << N_CATEGORIES) - 1;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    ENTER("fmi2SetupExperiment", MASK_SetupExperiment)
    if (!isfinite(startTime)) {
        LOG_ERROR(c, "fmi2SetupExperiment: startTime = %g must be finite", startTime);
        return fmi2Error;
    }
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime)) {
        LOG_ERROR(c, "fmi2SetupExperiment: stopTime = %g must be finite and >= startTime = %g",
                  stopTime, startTime);
        return fmi2Error;
    }
    int st = c->bridge->call(c->slave, CALL_SETUP_EXPERIMENT, startTime,
                          stopTimeDefined ? stopTime : NAN, 0);
    if (st >= BRIDGE_ERROR) return fmi2Error;   /* nothing changed: stay Instantiated */
    c->start_time = c->time = startTime;
    c->stop_defined = stopTimeDefined ? 1 : 0;
    c->stop_time = stopTime;
    return (fmi2Status)st;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    ENTER("fmi2EnterInitializationMode", MASK_EnterInitializationMode)
    int st = c->bridge->call(c->slave, CALL_ENTER_INIT, 0.0, 0.0, 0);
    if (st >= BRIDGE_ERROR) return model_status(c, st);
    c->state = InitializationMode;
    c->inputs_dirty = c->params_dirty = 1;
    return (fmi2Status)st;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    ENTER("fmi2ExitInitializationMode", MASK_ExitInitializationMode)
    int st = c->bridge->call(c->slave, CALL_EXIT_INIT, 0.0, 0.0, 0);
    if (st >= BRIDGE_DISCARD) {
        if (st == BRIDGE_DISCARD) LOG_ERROR(c, "fmi2ExitInitializationMode: initialisation failed");
        c->state = ErrorState;
        return fmi2Error;
    }
    c->state = StepComplete;
    c->inputs_dirty = c->params_dirty = 0;
    return (fmi2Status)st;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    ENTER("fmi2Terminate", MASK_Terminate)
    int st = c->bridge->call(c->slave, CALL_TERMINATE, 0.0, 0.0, 0);
    if (st >= BRIDGE_ERROR) return model_status(c, st);
    c->state = Terminated;
    return (fmi2Status)st;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    ENTER("fmi2Reset", MASK_Reset)
    int st = c->bridge->call(c->slave, CALL_RESET, 0.0, 0.0, 0);
    if (st >= BRIDGE_ERROR) return model_status(c, st);
    if (strings_sync(c)) return model_status(c, BRIDGE_ERROR);
    c->state = Instantiated;
    c->terminal = 0;
    c->time = c->start_time = 0.0;
    c->stop_defined = 0;
    c->inputs_dirty = c->params_dirty = 1;
    return (fmi2Status)st;
}

/* ------------------------------------------------------------------------ */
/* get and set                                                               */
/* ------------------------------------------------------------------------ */
static fmi2Status refresh_if_needed(Instance *c)
{
    if (c->state == InitializationMode && (c->inputs_dirty || c->params_dirty)) {
        int st = c->bridge->call(c->slave, CALL_REFRESH, 0.0, 0.0, 0);
        if (st >= BRIDGE_ERROR) return model_status(c, st);
        c->inputs_dirty = c->params_dirty = 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    ENTER("fmi2GetReal", MASK_Get)
    if (null_args(c, "fmi2GetReal", nvr, vr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (!check_vr(c, "fmi2GetReal", vr[i], 'r')) return fmi2Error;
    if (nvr && refresh_if_needed(c) != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = c->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    ENTER("fmi2GetInteger", MASK_Get)
    if (null_args(c, "fmi2GetInteger", nvr, vr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (!check_vr(c, "fmi2GetInteger", vr[i], 'i')) return fmi2Error;
    if (nvr && refresh_if_needed(c) != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = (fmi2Integer)c->values[vr[i]];
    return fmi2OK;
}

static fmi2Status no_such_type(Instance *c, const char *fn, size_t nvr, const void *vr,
                               const void *value)
{
    if (null_args(c, fn, nvr, vr, value)) return fmi2Error;
    if (nvr > 0) {
        LOG_ERROR(c, "%s: value reference %u does not exist (this FMU has no variables of this type)",
                  fn, ((const fmi2ValueReference *)vr)[0]);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    ENTER("fmi2GetBoolean", MASK_Get)
    return no_such_type(c, "fmi2GetBoolean", nvr, vr, value);
}

/* the instance's copies (fmu_strings.h): valid until the variable is set again, fmi2Reset,
 * fmi2SetFMUstate or fmi2FreeInstance */
fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    ENTER("fmi2GetString", MASK_Get)
    if (null_args(c, "fmi2GetString", nvr, vr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (!check_vr(c, "fmi2GetString", vr[i], 's')) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = string_of(c, vr[i]);
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    ENTER("fmi2SetReal", MASK_SetReal)
    if (null_args(c, "fmi2SetReal", nvr, vr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)   /* all or nothing */
        if (!check_vr(c, "fmi2SetReal", vr[i], 'r') || !check_settable(c, "fmi2SetReal", vr[i]))
            return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        c->values[vr[i]] = value[i];
        mark_dirty(c, vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    ENTER("fmi2SetInteger", MASK_SetInteger)
    if (null_args(c, "fmi2SetInteger", nvr, vr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (!check_vr(c, "fmi2SetInteger", vr[i], 'i') || !check_settable(c, "fmi2SetInteger", vr[i]))
            return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        c->values[vr[i]] = (double)value[i];
        mark_dirty(c, vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    ENTER("fmi2SetBoolean", MASK_SetInteger)
    return no_such_type(c, "fmi2SetBoolean", nvr, vr, value);
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    ENTER("fmi2SetString", MASK_SetString)
    if (null_args(c, "fmi2SetString", nvr, vr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {   /* all checked before any is set */
        if (!check_vr(c, "fmi2SetString", vr[i], 's') || !check_settable(c, "fmi2SetString", vr[i]))
            return fmi2Error;
        if (!value[i]) {
            LOG_ERROR(c, "fmi2SetString: value[%zu] (value reference %u) is NULL", i, vr[i]);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nvr; i++) {
        if (strings_set(c, "fmi2SetString", vr[i], value[i])) return fmi2Error;
        mark_dirty(c, vr[i]);
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------------ */
/* FMU states (fmu_states.h, shared with the FMI 3.0 layer)                          */
/* ------------------------------------------------------------------------ */
#define GUID_NAME "GUID"
#define STATE_ARG "FMUstate"
#include "fmu_states.h"

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2GetFMUstate", MASK_FMUstate)
    return states_get(c, "fmi2GetFMUstate", FMUstate) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    ENTER("fmi2SetFMUstate", MASK_FMUstate)
    if (states_set(c, "fmi2SetFMUstate", FMUstate)) return fmi2Error;
    c->terminal = 0;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2FreeFMUstate", MASK_FMUstate)
    return states_free(c, "fmi2FreeFMUstate", FMUstate) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize", MASK_FMUstate)
    return states_size(c, "fmi2SerializedFMUstateSize", FMUstate, size) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    ENTER("fmi2SerializeFMUstate", MASK_FMUstate)
    return states_serialize(c, "fmi2SerializeFMUstate", FMUstate, serializedState, size) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    ENTER("fmi2DeSerializeFMUstate", MASK_FMUstate)
    return states_deserialize(c, "fmi2DeSerializeFMUstate", serializedState, size, FMUstate) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    Instance *c = checked(comp);
    if (!c) return fmi2Error;
    LOG_ERROR(c, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative = false)");
    return fmi2Error;
}

/* ------------------------------------------------------------------------ */
/* FMI 2.0 co-simulation                                                     */
/* ------------------------------------------------------------------------ */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    ENTER("fmi2SetRealInputDerivatives", MASK_InputDerivatives)
    LOG_ERROR(c, "fmi2SetRealInputDerivatives: this FMU cannot interpolate inputs "
                 "(canInterpolateInputs = false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    ENTER("fmi2GetRealOutputDerivatives", MASK_OutputDerivatives)
    LOG_ERROR(c, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER("fmi2DoStep", MASK_DoStep)
    if (!isfinite(t) || !isfinite(h) || !(h > 0.0) || !(t + h > t)) {
        LOG_ERROR(c, "fmi2DoStep: currentCommunicationPoint = %.17g and communicationStepSize = "
                     "%.17g must be finite, with a step > 0 that advances time", t, h);
        return fmi2Error;
    }
    double tol = 1e-9 * fmax(1.0, fabs(t));
    if (fabs(t - c->time) > tol) {
        LOG_ERROR(c, "fmi2DoStep: currentCommunicationPoint = %.17g, but the FMU is at t = %.17g "
                     "(steps must follow each other)", t, c->time);
        return fmi2Error;
    }
    if (c->stop_defined && t + h > c->stop_time + 1e-9 * fmax(1.0, fabs(c->stop_time))) {
        LOG_ERROR(c, "fmi2DoStep: the step to t = %.17g passes the stop time %.17g of "
                     "fmi2SetupExperiment", t + h, c->stop_time);
        return fmi2Error;
    }
    int st = c->bridge->call(c->slave, CALL_DO_STEP, t, h, c->params_dirty);
    if (st == BRIDGE_DISCARD || st == BRIDGE_DISCARD_TERMINAL) {
        c->state = StepFailed;
        c->terminal = st == BRIDGE_DISCARD_TERMINAL;
        return fmi2Discard;
    }
    if (st >= BRIDGE_ERROR) return model_status(c, st);
    c->time = t + h;
    c->inputs_dirty = c->params_dirty = 0;
    return (fmi2Status)st;
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    Instance *c = checked(comp);
    if (!c) return fmi2Error;
    LOG_ERROR(c, "fmi2CancelStep: fmi2DoStep never returns fmi2Pending for this FMU");
    return fmi2Error;
}

static fmi2Status status_unavailable(Instance *c, const char *fn, fmi2StatusKind s)
{
    logf_(c, fmi2Discard, "logStatusDiscard", "%s: status kind %d is not available from this FMU "
          "(fmi2DoStep runs synchronously)", fn, (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    ENTER("fmi2GetStatus", MASK_GetStatus)
    (void)value;
    return status_unavailable(c, "fmi2GetStatus", s);
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    ENTER("fmi2GetRealStatus", MASK_GetStatus)
    if (s == fmi2LastSuccessfulTime && value) {
        *value = c->time;
        return fmi2OK;
    }
    return status_unavailable(c, "fmi2GetRealStatus", s);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    ENTER("fmi2GetIntegerStatus", MASK_GetStatus)
    (void)value;
    return status_unavailable(c, "fmi2GetIntegerStatus", s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    ENTER("fmi2GetBooleanStatus", MASK_GetStatus)
    if (s == fmi2Terminated && value) {
        *value = c->terminal ? fmi2True : fmi2False;   /* the model cannot continue */
        return fmi2OK;
    }
    return status_unavailable(c, "fmi2GetBooleanStatus", s);
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    ENTER("fmi2GetStringStatus", MASK_GetStatus)
    (void)value;
    return status_unavailable(c, "fmi2GetStringStatus", s);
}
