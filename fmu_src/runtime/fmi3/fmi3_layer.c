/*
 * The project's FMI 3.0 co-simulation layer, stage 1: the FMI 3.0 front-end
 * beside the FMI 2.0 one (../fmi2/fmi2_layer.c), on the same runtime
 * (../common/runtime.c), the same bridge (../common/python_bridge.c) and the
 * same Python model (fmislave.TableSlave): one model, two thin C front-ends,
 * as the Modelica Reference-FMUs have one model code under fmi2Functions.c
 * and fmi3Functions.c. Compiled by the build once per FMU into
 * binaries/<platform>/<MODEL_IDENTIFIER>.so of the FMI 3.0 FMU.
 *
 * What is done here, in C, without Python (as in the FMI 2.0 layer):
 * - the FMI 3.0 co-simulation state machine without event mode (hasEventMode
 *   = false): Instantiated -> InitializationMode -> StepMode (<-> StepDiscarded
 *   after a rejected step) -> Terminated, and the Error state; a call the
 *   state does not allow returns fmi3Error with a log line and changes nothing;
 * - argument checks: null pointers, value references (bounds, type,
 *   causality, variability), nValues, step size and communication point,
 *   instantiation token, resource path;
 * - the value buffer: Float64 and Int32 variables (Int32 stored as exact
 *   doubles); the independent variable "time" has the value reference after
 *   the last variable and is read from the instance's current time; String
 *   parameters (../common/fmu_strings.h): held by the Python slave,
 *   fmi3SetString hands a copy to it, fmi3GetString returns the layer's copy;
 * - FMU states as self-contained blobs, the same format as the FMI 2.0 layer
 *   (a state of another FMU or build, or of the FMI 2.0 FMU, is refused by
 *   its token);
 * - co-simulation only: fmi3InstantiateModelExchange and
 *   fmi3InstantiateScheduledExecution return NULL with a log line; the
 *   functions of model exchange, scheduled execution, event mode, clocks,
 *   configuration mode and derivatives return fmi3Error with a log line.
 *
 * fmi3DoStep runs synchronously and never asks for events or an early return:
 * eventHandlingNeeded = earlyReturn = false, and lastSuccessfulTime is the
 * FMU's time after the call (the end of the step, or the unchanged time after
 * fmi3Discard). terminateSimulation is true only with an fmi3Discard after
 * which the model cannot continue from its state (the plant at the pitch
 * singularity, a non-finite state): the FMU cannot go on and the importer
 * should end the simulation (fmi3Terminate); after any other discard it is
 * false and the importer may retry (fmi3SetFMUState).
 *
 * Threading (FMI 3.0): one instance must not be called from two threads at
 * once; different instances, of this FMU or others, may be called from
 * different threads at the same time, instantiation and fmi3FreeInstance
 * included (runtime.c). Every symbol but the fmi3 functions is hidden.
 * fmi3Fatal is never returned.
 *
 * Build-time definitions: MODEL_IDENTIFIER, FMU_GUID (the instantiation
 * token), BUNDLE_PACKAGE, and those of runtime.c.
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi3Functions.h"
#include "bridge.h"
#include "runtime.h"
#include "state_blob.h"

#define STR_(x) #x
#define STR(x) STR_(x)

/* ------------------------------------------------------------------------ */
/* states of the FMI 3.0 co-simulation state machine (no event mode)        */
/* ------------------------------------------------------------------------ */
enum {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    StepMode = 1 << 2,
    StepDiscarded = 1 << 3,
    Terminated = 1 << 4,
    ErrorState = 1 << 5,
};

#define ANY_STATE (Instantiated | InitializationMode | StepMode | StepDiscarded | Terminated | ErrorState)
#define MASK_SetDebugLogging ANY_STATE
#define MASK_EnterInitializationMode Instantiated
#define MASK_ExitInitializationMode InitializationMode
#define MASK_Terminate (StepMode | StepDiscarded)
#define MASK_Reset ANY_STATE
#define MASK_Get (InitializationMode | StepMode | StepDiscarded | Terminated | ErrorState)
#define MASK_Set (Instantiated | InitializationMode | StepMode)
#define MASK_FMUState ANY_STATE
#define MASK_DoStep StepMode

static const char *state_name(int s)
{
    switch (s) {
    case Instantiated: return "Instantiated";
    case InitializationMode: return "InitializationMode";
    case StepMode: return "StepMode";
    case StepDiscarded: return "StepDiscarded";
    case Terminated: return "Terminated";
    case ErrorState: return "Error";
    default: return "unknown";
    }
}

static const char *CATEGORIES[] = {"logStatusError", "logStatusWarning", "logStatusDiscard",
                                   "logAll"};
#define N_CATEGORIES 4

#define INSTANCE_MAGIC 0x33554D41u  /* "AMU3" */
#define STATE_MAGIC 0x33534D41u     /* "AMS3" */

typedef struct {
    unsigned magic;
    char *name;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    int logging_on;
    unsigned categories;
    int state;
    double time, start_time, stop_time;
    int stop_defined;
    int inputs_dirty, params_dirty;
    size_t n;                   /* variables in the buffer; "time" has value reference n */
    double *values;             /* owned by the bridge slave */
    const unsigned char *table; /* 3 n bytes: type r/i/s, causality i/o/p, variability c/f/t */
    char **strings;             /* copies of the String parameters (fmu_strings.h) */
    BridgeSlave *slave;
    void *states;               /* the live FMU states it made (fmu_states.h) */
    const Bridge *bridge;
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

static void log_text(Instance *c, fmi3Status status, const char *category, const char *text)
{
    if (!c || !c->logger) return;
    int idx = category_index(category);
    if (status < fmi3Error && !(c->logging_on && (c->categories & (1u << idx)))) return;
    /* FMI 3.0 logs the message as it is (no printf format) */
    c->logger(c->env, status, CATEGORIES[idx], text);
}

static void logf_(Instance *c, fmi3Status status, const char *category, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static void logf_(Instance *c, fmi3Status status, const char *category, const char *fmt, ...)
{
    char buf[1024];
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

#define LOG_ERROR(c, ...) logf_(c, fmi3Error, "logStatusError", __VA_ARGS__)

static void bridge_log(void *env, int status, const char *category, const char *message)
{
    log_text((Instance *)env, (fmi3Status)status, category, message);
}

/* ------------------------------------------------------------------------ */
/* helpers                                                                   */
/* ------------------------------------------------------------------------ */
static Instance *checked(fmi3Instance inst)
{
    Instance *c = (Instance *)inst;
    return (c && c->magic == INSTANCE_MAGIC) ? c : NULL;
}

static int allowed(Instance *c, int mask, const char *fn)
{
    if (c->state & mask) return 1;
    LOG_ERROR(c, "%s: illegal call sequence: not allowed in state %s", fn, state_name(c->state));
    return 0;
}

#define ENTER(fn, mask)                                   \
    Instance *c = checked(instance);                      \
    if (!c) return fmi3Error;                             \
    if (!allowed(c, mask, fn)) return fmi3Error;

static int null_args(Instance *c, const char *fn, size_t nvr, const void *vr, const void *value,
                     size_t nValues)
{
    if (nvr > 0 && (!vr || !value)) {
        LOG_ERROR(c, "%s: valueReferences[] or values[] is NULL with nValueReferences = %zu", fn,
                  nvr);
        return 1;
    }
    if (nValues != nvr) {
        LOG_ERROR(c, "%s: nValues = %zu, but the %zu variables are scalars (nValues must equal "
                     "nValueReferences)", fn, nValues, nvr);
        return 1;
    }
    return 0;
}

static char type_of(Instance *c, fmi3ValueReference vr) { return (char)c->table[3 * vr]; }
static char causality_of(Instance *c, fmi3ValueReference vr) { return (char)c->table[3 * vr + 1]; }
static char variability_of(Instance *c, fmi3ValueReference vr) { return (char)c->table[3 * vr + 2]; }

/* the value reference of the independent variable "time" */
static int is_time(Instance *c, fmi3ValueReference vr) { return (size_t)vr == c->n; }

static int check_vr(Instance *c, const char *fn, fmi3ValueReference vr, char type)
{
    if (is_time(c, vr)) {
        if (type == 'r') return 1;
        LOG_ERROR(c, "%s: value reference %u is the independent variable time, a Float64", fn, vr);
        return 0;
    }
    if ((size_t)vr > c->n) {
        LOG_ERROR(c, "%s: value reference %u does not exist (the FMU has 0..%zu)", fn, vr, c->n);
        return 0;
    }
    if (type_of(c, vr) != type) {
        char t = type_of(c, vr);
        LOG_ERROR(c, "%s: value reference %u is %s, not %s", fn, vr,
                  t == 'r' ? "a Float64" : t == 'i' ? "an Int32" : "a String",
                  type == 'r' ? "Float64" : type == 'i' ? "Int32" : "String");
        return 0;
    }
    return 1;
}

static int check_settable(Instance *c, const char *fn, fmi3ValueReference vr)
{
    if (is_time(c, vr)) {
        LOG_ERROR(c, "%s: value reference %u is the independent variable time and cannot be set",
                  fn, vr);
        return 0;
    }
    char cz = causality_of(c, vr), va = variability_of(c, vr);
    if (cz == 'o') {
        LOG_ERROR(c, "%s: value reference %u is an output and cannot be set", fn, vr);
        return 0;
    }
    if (cz == 'p' && va == 'f' && !(c->state & (Instantiated | InitializationMode))) {
        LOG_ERROR(c, "%s: value reference %u is a fixed parameter: it can only be set before "
                     "fmi3ExitInitializationMode", fn, vr);
        return 0;
    }
    return 1;
}

static void mark_dirty(Instance *c, fmi3ValueReference vr)
{
    if (causality_of(c, vr) == 'p') c->params_dirty = 1;
    else c->inputs_dirty = 1;
}

static fmi3Status model_status(Instance *c, int st)
{
    if (st >= BRIDGE_ERROR) {
        c->state = ErrorState;
        return fmi3Error;
    }
    return (fmi3Status)st;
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

/* a function this FMU does not provide: fmi3Error and why */
static fmi3Status not_provided(fmi3Instance instance, const char *fn, const char *why)
{
    Instance *c = checked(instance);
    if (!c) return fmi3Error;
    LOG_ERROR(c, "%s: not provided by this co-simulation FMU (%s)", fn, why);
    return fmi3Error;
}

/* ------------------------------------------------------------------------ */
/* inquire version, logging                                                  */
/* ------------------------------------------------------------------------ */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    ENTER("fmi3SetDebugLogging", MASK_SetDebugLogging)
    if (nCategories > 0 && !categories) {
        LOG_ERROR(c, "fmi3SetDebugLogging: categories is NULL with nCategories = %zu", nCategories);
        return fmi3Error;
    }
    unsigned mask = 0;
    for (size_t i = 0; i < nCategories; i++) {
        int k = -1;
        for (int j = 0; j < N_CATEGORIES; j++)
            if (categories[i] && strcmp(categories[i], CATEGORIES[j]) == 0) k = j;
        if (k < 0) {
            LOG_ERROR(c, "fmi3SetDebugLogging: unknown log category %s (known: logStatusError, "
                         "logStatusWarning, logStatusDiscard, logAll)",
                      categories[i] ? categories[i] : "(null)");
            return fmi3Error;
        }
        mask |= 1u << k;
    }
    c->logging_on = loggingOn ? 1 : 0;
    c->categories = nCategories ? mask : (1u << N_CATEGORIES) - 1;
    if (c->categories & (1u << (N_CATEGORIES - 1))) c->categories = (1u << N_CATEGORIES) - 1;
    return fmi3OK;
}

/* ------------------------------------------------------------------------ */
/* creation and destruction                                                  */
/* ------------------------------------------------------------------------ */
fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: " STR(MODEL_IDENTIFIER)
                   " supports co-simulation only (fmi3InstantiateCoSimulation)");
    (void)instanceName;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName,
                                               fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: " STR(MODEL_IDENTIFIER)
                   " supports co-simulation only (fmi3InstantiateCoSimulation)");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    Instance *c = calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->magic = INSTANCE_MAGIC;
    c->env = instanceEnvironment;
    c->logger = logMessage;
    c->logging_on = loggingOn ? 1 : 0;
    c->categories = (1u << N_CATEGORIES) - 1;
    c->name = strdup(instanceName ? instanceName : "");
    c->state = Instantiated;
    char *res = NULL, *bundle = NULL;
    if (!instanceName || !*instanceName) {
        LOG_ERROR(c, "fmi3InstantiateCoSimulation: instanceName must be a non-empty string");
        goto fail;
    }
    if (eventModeUsed) {
        LOG_ERROR(c, "fmi3InstantiateCoSimulation: eventModeUsed = true, but %s has no event mode "
                     "(hasEventMode = false)", STR(MODEL_IDENTIFIER));
        goto fail;
    }
    if (nRequiredIntermediateVariables > 0) {
        LOG_ERROR(c, "fmi3InstantiateCoSimulation: %zu required intermediate variables, but %s "
                     "provides no intermediate update", nRequiredIntermediateVariables,
                  STR(MODEL_IDENTIFIER));
        goto fail;
    }
    if (!instantiationToken || strcmp(instantiationToken, FMU_GUID) != 0) {
        LOG_ERROR(c, "fmi3InstantiateCoSimulation: instantiationToken %s does not match this FMU's "
                     "%s (a modelDescription.xml of another build?)",
                  instantiationToken ? instantiationToken : "(null)", FMU_GUID);
        goto fail;
    }
    if (!resourcePath || resourcePath[0] != '/') {
        LOG_ERROR(c, "fmi3InstantiateCoSimulation: resourcePath %s is not an absolute path of the "
                     "FMU's resources folder", resourcePath ? resourcePath : "(null)");
        goto fail;
    }
    size_t rlen = strlen(resourcePath);
    res = strdup(resourcePath);
    if (!res) goto fail;
    while (rlen > 1 && res[rlen - 1] == '/') res[--rlen] = '\0';
    bundle = malloc(rlen + 16);
    if (!bundle) goto fail;
    snprintf(bundle, rlen + 16, "%s/python", res);
    struct stat sb;
    if (stat(bundle, &sb) != 0 || !S_ISDIR(sb.st_mode)) {
        LOG_ERROR(c, "fmi3InstantiateCoSimulation: no Python bundle at %s (resourcePath %s)",
                  bundle, resourcePath);
        goto fail;
    }
    char load_why[1024];
    c->bridge = runtime_bridge(load_why, sizeof load_why);
    if (!c->bridge) {
        LOG_ERROR(c, "fmi3InstantiateCoSimulation: %s", load_why);
        goto fail;
    }
    c->slave = c->bridge->create(bundle, BUNDLE_PACKAGE, c->name, res, FMU_GUID, 3, bridge_log, c,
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

void fmi3FreeInstance(fmi3Instance instance)
{
    Instance *c = checked(instance);
    if (c) free_instance(c);
}

/* ------------------------------------------------------------------------ */
/* initialisation, termination, reset                                        */
/* ------------------------------------------------------------------------ */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined; (void)tolerance;
    ENTER("fmi3EnterInitializationMode", MASK_EnterInitializationMode)
    if (!isfinite(startTime)) {
        LOG_ERROR(c, "fmi3EnterInitializationMode: startTime = %g must be finite", startTime);
        return fmi3Error;
    }
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime)) {
        LOG_ERROR(c, "fmi3EnterInitializationMode: stopTime = %g must be finite and >= startTime "
                     "= %g", stopTime, startTime);
        return fmi3Error;
    }
    int st = c->bridge->call(c->slave, CALL_SETUP_EXPERIMENT, startTime,
                             stopTimeDefined ? stopTime : NAN, 0);
    if (st >= BRIDGE_ERROR) return fmi3Error;   /* nothing changed: stay Instantiated */
    c->start_time = c->time = startTime;
    c->stop_defined = stopTimeDefined ? 1 : 0;
    c->stop_time = stopTime;
    int st2 = c->bridge->call(c->slave, CALL_ENTER_INIT, 0.0, 0.0, 0);
    if (st2 >= BRIDGE_ERROR) return model_status(c, st2);
    c->state = InitializationMode;
    c->inputs_dirty = c->params_dirty = 1;
    return (fmi3Status)(st > st2 ? st : st2);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    ENTER("fmi3ExitInitializationMode", MASK_ExitInitializationMode)
    int st = c->bridge->call(c->slave, CALL_EXIT_INIT, 0.0, 0.0, 0);
    if (st >= BRIDGE_DISCARD) {
        if (st == BRIDGE_DISCARD) LOG_ERROR(c, "fmi3ExitInitializationMode: initialisation failed");
        c->state = ErrorState;
        return fmi3Error;
    }
    c->state = StepMode;
    c->inputs_dirty = c->params_dirty = 0;
    return (fmi3Status)st;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ENTER("fmi3Terminate", MASK_Terminate)
    int st = c->bridge->call(c->slave, CALL_TERMINATE, 0.0, 0.0, 0);
    if (st >= BRIDGE_ERROR) return model_status(c, st);
    c->state = Terminated;
    return (fmi3Status)st;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    ENTER("fmi3Reset", MASK_Reset)
    int st = c->bridge->call(c->slave, CALL_RESET, 0.0, 0.0, 0);
    if (st >= BRIDGE_ERROR) return model_status(c, st);
    if (strings_sync(c)) return model_status(c, BRIDGE_ERROR);
    c->state = Instantiated;
    c->time = c->start_time = 0.0;
    c->stop_defined = 0;
    c->inputs_dirty = c->params_dirty = 1;
    return (fmi3Status)st;
}

/* ------------------------------------------------------------------------ */
/* get and set: Float64 and Int32                                            */
/* ------------------------------------------------------------------------ */
static fmi3Status refresh_if_needed(Instance *c)
{
    if (c->state == InitializationMode && (c->inputs_dirty || c->params_dirty)) {
        int st = c->bridge->call(c->slave, CALL_REFRESH, 0.0, 0.0, 0);
        if (st >= BRIDGE_ERROR) return model_status(c, st);
        c->inputs_dirty = c->params_dirty = 0;
    }
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    ENTER("fmi3GetFloat64", MASK_Get)
    if (null_args(c, "fmi3GetFloat64", nvr, vr, values, nValues)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++)
        if (!check_vr(c, "fmi3GetFloat64", vr[i], 'r')) return fmi3Error;
    if (nvr && refresh_if_needed(c) != fmi3OK) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) values[i] = is_time(c, vr[i]) ? c->time : c->values[vr[i]];
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    ENTER("fmi3GetInt32", MASK_Get)
    if (null_args(c, "fmi3GetInt32", nvr, vr, values, nValues)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++)
        if (!check_vr(c, "fmi3GetInt32", vr[i], 'i')) return fmi3Error;
    if (nvr && refresh_if_needed(c) != fmi3OK) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) values[i] = (fmi3Int32)c->values[vr[i]];
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    ENTER("fmi3SetFloat64", MASK_Set)
    if (null_args(c, "fmi3SetFloat64", nvr, vr, values, nValues)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++)   /* all or nothing */
        if (!check_vr(c, "fmi3SetFloat64", vr[i], 'r') ||
            !check_settable(c, "fmi3SetFloat64", vr[i]))
            return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        c->values[vr[i]] = values[i];
        mark_dirty(c, vr[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    ENTER("fmi3SetInt32", MASK_Set)
    if (null_args(c, "fmi3SetInt32", nvr, vr, values, nValues)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++)
        if (!check_vr(c, "fmi3SetInt32", vr[i], 'i') || !check_settable(c, "fmi3SetInt32", vr[i]))
            return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        c->values[vr[i]] = (double)values[i];
        mark_dirty(c, vr[i]);
    }
    return fmi3OK;
}

/* the types this FMU has no variables of: every value reference is unknown */
static fmi3Status no_such_type(Instance *c, const char *fn, size_t nvr,
                               const fmi3ValueReference vr[], const void *values)
{
    if (nvr > 0 && (!vr || !values)) {
        LOG_ERROR(c, "%s: valueReferences[] or values[] is NULL with nValueReferences = %zu", fn,
                  nvr);
        return fmi3Error;
    }
    if (nvr > 0) {
        LOG_ERROR(c, "%s: value reference %u does not exist (this FMU has no variables of this type)",
                  fn, vr[0]);
        return fmi3Error;
    }
    return fmi3OK;
}

#define NO_GET(T, CT)                                                                         \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,   \
                          CT values[], size_t nValues)                                        \
    {                                                                                         \
        (void)nValues;                                                                        \
        ENTER("fmi3Get" #T, MASK_Get)                                                         \
        return no_such_type(c, "fmi3Get" #T, nvr, vr, values);                                \
    }
#define NO_SET(T, CT)                                                                         \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,   \
                          const CT values[], size_t nValues)                                  \
    {                                                                                         \
        (void)nValues;                                                                        \
        ENTER("fmi3Set" #T, MASK_Set)                                                         \
        return no_such_type(c, "fmi3Set" #T, nvr, vr, values);                                \
    }

NO_GET(Float32, fmi3Float32)
NO_GET(Int8, fmi3Int8)
NO_GET(UInt8, fmi3UInt8)
NO_GET(Int16, fmi3Int16)
NO_GET(UInt16, fmi3UInt16)
NO_GET(UInt32, fmi3UInt32)
NO_GET(Int64, fmi3Int64)
NO_GET(UInt64, fmi3UInt64)
NO_GET(Boolean, fmi3Boolean)
NO_SET(Float32, fmi3Float32)
NO_SET(Int8, fmi3Int8)
NO_SET(UInt8, fmi3UInt8)
NO_SET(Int16, fmi3Int16)
NO_SET(UInt16, fmi3UInt16)
NO_SET(UInt32, fmi3UInt32)
NO_SET(Int64, fmi3Int64)
NO_SET(UInt64, fmi3UInt64)
NO_SET(Boolean, fmi3Boolean)

/* the instance's copies (fmu_strings.h): valid until the variable is set again, fmi3Reset,
 * fmi3SetFMUState or fmi3FreeInstance */
fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    ENTER("fmi3GetString", MASK_Get)
    if (null_args(c, "fmi3GetString", nvr, vr, values, nValues)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++)
        if (!check_vr(c, "fmi3GetString", vr[i], 's')) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) values[i] = string_of(c, vr[i]);
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    ENTER("fmi3SetString", MASK_Set)
    if (null_args(c, "fmi3SetString", nvr, vr, values, nValues)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {   /* all checked before any is set */
        if (!check_vr(c, "fmi3SetString", vr[i], 's') || !check_settable(c, "fmi3SetString", vr[i]))
            return fmi3Error;
        if (!values[i]) {
            LOG_ERROR(c, "fmi3SetString: values[%zu] (value reference %u) is NULL", i, vr[i]);
            return fmi3Error;
        }
    }
    for (size_t i = 0; i < nvr; i++) {
        if (strings_set(c, "fmi3SetString", vr[i], values[i])) return fmi3Error;
        mark_dirty(c, vr[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)nValues;
    ENTER("fmi3GetBinary", MASK_Get)
    return no_such_type(c, "fmi3GetBinary", nvr, vr, values);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)nValues;
    ENTER("fmi3SetBinary", MASK_Set)
    return no_such_type(c, "fmi3SetBinary", nvr, vr, values);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    ENTER("fmi3GetClock", ANY_STATE)
    return no_such_type(c, "fmi3GetClock", nvr, vr, values);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    ENTER("fmi3SetClock", ANY_STATE)
    return no_such_type(c, "fmi3SetClock", nvr, vr, values);
}

/* ------------------------------------------------------------------------ */
/* variable dependencies: in modelDescription.xml only                       */
/* ------------------------------------------------------------------------ */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr,
                                               size_t *nDependencies)
{
    (void)vr; (void)nDependencies;
    return not_provided(instance, "fmi3GetNumberOfVariableDependencies",
                        "providesPerElementDependencies = false; see ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return not_provided(instance, "fmi3GetVariableDependencies",
                        "providesPerElementDependencies = false; see ModelStructure");
}

/* ------------------------------------------------------------------------ */
/* FMU states (fmu_states.h, shared with the FMI 2.0 layer)                          */
/* ------------------------------------------------------------------------ */
#define GUID_NAME "instantiation token"
#define STATE_ARG "FMUState"
#include "fmu_states.h"

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    ENTER("fmi3GetFMUState", MASK_FMUState)
    return states_get(c, "fmi3GetFMUState", FMUState) ? fmi3Error : fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    ENTER("fmi3SetFMUState", MASK_FMUState)
    return states_set(c, "fmi3SetFMUState", FMUState) ? fmi3Error : fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    ENTER("fmi3FreeFMUState", MASK_FMUState)
    return states_free(c, "fmi3FreeFMUState", FMUState) ? fmi3Error : fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    ENTER("fmi3SerializedFMUStateSize", MASK_FMUState)
    return states_size(c, "fmi3SerializedFMUStateSize", FMUState, size) ? fmi3Error : fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    ENTER("fmi3SerializeFMUState", MASK_FMUState)
    return states_serialize(c, "fmi3SerializeFMUState", FMUState, serializedState, size) ? fmi3Error : fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    ENTER("fmi3DeserializeFMUState", MASK_FMUState)
    return states_deserialize(c, "fmi3DeserializeFMUState", serializedState, size, FMUState) ? fmi3Error : fmi3OK;
}

/* ------------------------------------------------------------------------ */
/* co-simulation                                                             */
/* ------------------------------------------------------------------------ */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER("fmi3DoStep", MASK_DoStep)
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        LOG_ERROR(c, "fmi3DoStep: an output argument is NULL (eventHandlingNeeded %p, "
                     "terminateSimulation %p, earlyReturn %p, lastSuccessfulTime %p): each must "
                     "point to a variable the FMU writes", (void *)eventHandlingNeeded,
                  (void *)terminateSimulation, (void *)earlyReturn, (void *)lastSuccessfulTime);
        return fmi3Error;
    }
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = c->time;
    if (!isfinite(t) || !isfinite(h) || !(h > 0.0) || !(t + h > t)) {
        LOG_ERROR(c, "fmi3DoStep: currentCommunicationPoint = %.17g and communicationStepSize = "
                     "%.17g must be finite, with a step > 0 that advances time", t, h);
        return fmi3Error;
    }
    double tol = 1e-9 * fmax(1.0, fabs(t));
    if (fabs(t - c->time) > tol) {
        LOG_ERROR(c, "fmi3DoStep: currentCommunicationPoint = %.17g, but the FMU is at t = %.17g "
                     "(steps must follow each other)", t, c->time);
        return fmi3Error;
    }
    if (c->stop_defined && t + h > c->stop_time + 1e-9 * fmax(1.0, fabs(c->stop_time))) {
        LOG_ERROR(c, "fmi3DoStep: the step to t = %.17g passes the stop time %.17g of "
                     "fmi3EnterInitializationMode", t + h, c->stop_time);
        return fmi3Error;
    }
    int st = c->bridge->call(c->slave, CALL_DO_STEP, t, h, c->params_dirty);
    if (st == BRIDGE_DISCARD || st == BRIDGE_DISCARD_TERMINAL) {
        c->state = StepDiscarded;
        if (st == BRIDGE_DISCARD_TERMINAL) *terminateSimulation = fmi3True;
        return fmi3Discard;
    }
    if (st >= BRIDGE_ERROR) return model_status(c, st);
    c->time = t + h;
    c->inputs_dirty = c->params_dirty = 0;
    *lastSuccessfulTime = c->time;
    return (fmi3Status)st;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return not_provided(instance, "fmi3EnterStepMode",
                        "no event mode: fmi3ExitInitializationMode enters step mode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return not_provided(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder = 0");
}

/* ------------------------------------------------------------------------ */
/* what a co-simulation FMU without event mode, clocks, structural           */
/* parameters or derivatives does not provide                                */
/* ------------------------------------------------------------------------ */
#define NO_EVENT_MODE "hasEventMode = false"
#define NO_CLOCKS "the FMU has no clocks"
#define NO_ME "co-simulation only"

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{ return not_provided(instance, "fmi3EnterEventMode", NO_EVENT_MODE); }

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{ return not_provided(instance, "fmi3EnterConfigurationMode", "the FMU has no structural parameters"); }

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{ return not_provided(instance, "fmi3ExitConfigurationMode", "the FMU has no structural parameters"); }

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return not_provided(instance, "fmi3GetDirectionalDerivative",
                        "providesDirectionalDerivatives = false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return not_provided(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives = false");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return not_provided(instance, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return not_provided(instance, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return not_provided(instance, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return not_provided(instance, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    return not_provided(instance, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return not_provided(instance, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return not_provided(instance, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return not_provided(instance, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{ return not_provided(instance, "fmi3EvaluateDiscreteStates", "providesEvaluateDiscreteStates = false"); }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    return not_provided(instance, "fmi3UpdateDiscreteStates", NO_EVENT_MODE);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{ return not_provided(instance, "fmi3EnterContinuousTimeMode", NO_ME); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return not_provided(instance, "fmi3CompletedIntegratorStep", NO_ME);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return not_provided(instance, "fmi3SetTime", NO_ME);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return not_provided(instance, "fmi3SetContinuousStates", NO_ME);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    return not_provided(instance, "fmi3GetContinuousStateDerivatives", NO_ME);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    return not_provided(instance, "fmi3GetEventIndicators", NO_ME);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return not_provided(instance, "fmi3GetContinuousStates", NO_ME);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    return not_provided(instance, "fmi3GetNominalsOfContinuousStates", NO_ME);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return not_provided(instance, "fmi3GetNumberOfEventIndicators", NO_ME);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return not_provided(instance, "fmi3GetNumberOfContinuousStates", NO_ME);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return not_provided(instance, "fmi3ActivateModelPartition", "no scheduled execution");
}
