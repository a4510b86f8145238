/*
 * Minimal FMI 2.0 co-simulation host in plain C, used by tests/test_c_host.py.
 *
 *   fmu_host <library.so> <guid> <resource-uri> <config-file> <input-file>
 *
 * The FMU's shared library is loaded at run time with dlopen/dlsym: the program
 * has no link-time dependency on the FMU or on libpython, and needs no
 * LD_PRELOAD: the FMU's own FMI layer loads libpython when the process has none.
 *
 * config-file: whitespace-separated keywords, all value references taken from
 * modelDescription.xml by the caller:
 *     instance   <name>
 *     start_time <t0>
 *     logging_on <0|1>               (loggingOn of fmi2Instantiate, default 0)
 *     steps      <N>
 *     inputs     <n> <vr_1> ... <vr_n>
 *     outputs    <m> <vr_1> ... <vr_m>
 *     integer    <vr> <value>        (any number of these; set in init mode)
 *     real       <vr> <value>        (any number of these; set in init mode)
 *
 * input-file: first line = the n inputs set in initialization mode; then N
 * lines "t h u_1 ... u_n": inputs set before fmi2DoStep(t, h).
 *
 * stdout: "init y_1 ... y_m" after fmi2ExitInitializationMode, then one line
 * "step k t y_1 ... y_m" per step, all numbers printed with "%.17g".
 *
 * Every FMI call's status is checked: any status other than fmi2OK prints the
 * function name to stderr and ends the program with exit code 4 (usage and
 * file errors: 2, dlopen/dlsym/dlclose errors: 3). Messages of the FMU go to
 * stderr as "[<instance>] <status> <category>: <message>".
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define MAX_VARS 256
#define MAX_PARAMS 256

static const char *status_name(fmi2Status s)
{
    switch (s) {
    case fmi2OK: return "fmi2OK";
    case fmi2Warning: return "fmi2Warning";
    case fmi2Discard: return "fmi2Discard";
    case fmi2Error: return "fmi2Error";
    case fmi2Fatal: return "fmi2Fatal";
    case fmi2Pending: return "fmi2Pending";
    default: return "unknown status";
    }
}

static void die(int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "fmu_host: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    fflush(stdout);
    fflush(stderr);
    /* _exit: do not run library destructors of a half-used FMU */
    _exit(code);
}

static void check(const char *function, fmi2Status status)
{
    if (status != fmi2OK)
        die(4, "%s returned %s (%d)", function, status_name(status), (int)status);
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s] %s %s: ", instance ? instance : "?", status_name(status),
            category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message ? message : "", ap);
    va_end(ap);
    fprintf(stderr, "\n");
    fflush(stderr);
}

static void *sym(void *lib, const char *name)
{
    void *p;
    dlerror();
    p = dlsym(lib, name);
    if (p == NULL) {
        const char *err = dlerror();
        die(3, "dlsym(%s): %s", name, err ? err : "symbol is NULL");
    }
    return p;
}

static void read_values(FILE *f, const char *what, int line, int n, double *v)
{
    int i;
    for (i = 0; i < n; i++)
        if (fscanf(f, "%lf", &v[i]) != 1)
            die(2, "input file: cannot read %s value %d on line %d", what, i + 1, line);
}

int main(int argc, char **argv)
{
    const char *lib_path, *guid, *resources, *config_path, *input_path;
    char instance[256] = "fmu_host", key[64];
    double start_time = 0.0;
    int logging_on = 0;
    long steps = -1, k;
    size_t n_in = 0, n_out = 0, n_int = 0, n_real = 0, i;
    fmi2ValueReference vr_in[MAX_VARS], vr_out[MAX_VARS];
    fmi2ValueReference vr_int[MAX_PARAMS], vr_real[MAX_PARAMS];
    fmi2Integer val_int[MAX_PARAMS];
    fmi2Real val_real[MAX_PARAMS], u[MAX_VARS], y[MAX_VARS], t, h;
    FILE *cfg, *inp;
    void *lib;
    fmi2Component c;
    fmi2CallbackFunctions callbacks;

    fmi2InstantiateTYPE *Instantiate;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetRealTYPE *SetReal;
    fmi2GetRealTYPE *GetReal;
    fmi2DoStepTYPE *DoStep;
    fmi2TerminateTYPE *Terminate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2GetVersionTYPE *GetVersion;
    fmi2GetTypesPlatformTYPE *GetTypesPlatform;

    if (argc != 6)
        die(2, "usage: %s <library.so> <guid> <resource-uri> <config-file> <input-file>",
            argv[0]);
    lib_path = argv[1];
    guid = argv[2];
    resources = argv[3];
    config_path = argv[4];
    input_path = argv[5];

    /* ---- configuration ---------------------------------------------- */
    cfg = fopen(config_path, "r");
    if (cfg == NULL)
        die(2, "cannot open config file %s", config_path);
    while (fscanf(cfg, "%63s", key) == 1) {
        if (strcmp(key, "instance") == 0) {
            if (fscanf(cfg, "%255s", instance) != 1)
                die(2, "config: bad instance");
        } else if (strcmp(key, "start_time") == 0) {
            if (fscanf(cfg, "%lf", &start_time) != 1)
                die(2, "config: bad start_time");
        } else if (strcmp(key, "logging_on") == 0) {
            if (fscanf(cfg, "%d", &logging_on) != 1)
                die(2, "config: bad logging_on");
        } else if (strcmp(key, "steps") == 0) {
            if (fscanf(cfg, "%ld", &steps) != 1 || steps < 0)
                die(2, "config: bad steps");
        } else if (strcmp(key, "inputs") == 0 || strcmp(key, "outputs") == 0) {
            int is_in = key[0] == 'i';
            size_t *n = is_in ? &n_in : &n_out;
            fmi2ValueReference *vr = is_in ? vr_in : vr_out;
            if (fscanf(cfg, "%zu", n) != 1 || *n == 0 || *n > MAX_VARS)
                die(2, "config: bad count for %s", key);
            for (i = 0; i < *n; i++)
                if (fscanf(cfg, "%u", &vr[i]) != 1)
                    die(2, "config: bad value reference %zu of %s", i + 1, key);
        } else if (strcmp(key, "integer") == 0) {
            if (n_int == MAX_PARAMS ||
                fscanf(cfg, "%u %d", &vr_int[n_int], &val_int[n_int]) != 2)
                die(2, "config: bad integer parameter");
            n_int++;
        } else if (strcmp(key, "real") == 0) {
            if (n_real == MAX_PARAMS ||
                fscanf(cfg, "%u %lf", &vr_real[n_real], &val_real[n_real]) != 2)
                die(2, "config: bad real parameter");
            n_real++;
        } else {
            die(2, "config: unknown keyword '%s'", key);
        }
    }
    fclose(cfg);
    if (n_in == 0 || n_out == 0 || steps < 0)
        die(2, "config: inputs, outputs and steps are required");

    inp = fopen(input_path, "r");
    if (inp == NULL)
        die(2, "cannot open input file %s", input_path);

    /* ---- load the FMU's binary ---------------------------------------- */
    lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL)
        die(3, "dlopen(%s): %s", lib_path, dlerror());
    GetVersion = (fmi2GetVersionTYPE *)sym(lib, "fmi2GetVersion");
    GetTypesPlatform = (fmi2GetTypesPlatformTYPE *)sym(lib, "fmi2GetTypesPlatform");
    Instantiate = (fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate");
    SetupExperiment = (fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment");
    EnterInitializationMode =
        (fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode");
    ExitInitializationMode =
        (fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode");
    SetInteger = (fmi2SetIntegerTYPE *)sym(lib, "fmi2SetInteger");
    SetReal = (fmi2SetRealTYPE *)sym(lib, "fmi2SetReal");
    GetReal = (fmi2GetRealTYPE *)sym(lib, "fmi2GetReal");
    DoStep = (fmi2DoStepTYPE *)sym(lib, "fmi2DoStep");
    Terminate = (fmi2TerminateTYPE *)sym(lib, "fmi2Terminate");
    FreeInstance = (fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance");

    if (strcmp(GetVersion(), fmi2Version) != 0)
        die(4, "fmi2GetVersion returned '%s', expected '%s'", GetVersion(), fmi2Version);
    if (strcmp(GetTypesPlatform(), fmi2TypesPlatform) != 0)
        die(4, "fmi2GetTypesPlatform returned '%s', expected '%s'", GetTypesPlatform(),
            fmi2TypesPlatform);

    /* ---- instantiate and initialise ------------------------------------ */
    memset(&callbacks, 0, sizeof callbacks);
    callbacks.logger = logger;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;
    callbacks.stepFinished = NULL;
    callbacks.componentEnvironment = NULL;

    c = Instantiate(instance, fmi2CoSimulation, guid, resources, &callbacks, fmi2False,
                    logging_on ? fmi2True : fmi2False);
    if (c == NULL)
        die(4, "fmi2Instantiate returned NULL");

    check("fmi2SetupExperiment", SetupExperiment(c, fmi2False, 0.0, start_time, fmi2False, 0.0));
    check("fmi2EnterInitializationMode", EnterInitializationMode(c));
    if (n_int > 0)
        check("fmi2SetInteger", SetInteger(c, vr_int, n_int, val_int));
    if (n_real > 0)
        check("fmi2SetReal", SetReal(c, vr_real, n_real, val_real));
    read_values(inp, "initial input", 1, (int)n_in, u);
    check("fmi2SetReal", SetReal(c, vr_in, n_in, u));
    check("fmi2ExitInitializationMode", ExitInitializationMode(c));

    check("fmi2GetReal", GetReal(c, vr_out, n_out, y));
    printf("init");
    for (i = 0; i < n_out; i++)
        printf(" %.17g", y[i]);
    printf("\n");

    /* ---- step ------------------------------------------------------------ */
    for (k = 0; k < steps; k++) {
        if (fscanf(inp, "%lf %lf", &t, &h) != 2)
            die(2, "input file: cannot read t, h on line %ld", k + 2);
        read_values(inp, "input", (int)k + 2, (int)n_in, u);
        check("fmi2SetReal", SetReal(c, vr_in, n_in, u));
        check("fmi2DoStep", DoStep(c, t, h, fmi2True));
        check("fmi2GetReal", GetReal(c, vr_out, n_out, y));
        printf("step %ld %.17g", k, t);
        for (i = 0; i < n_out; i++)
            printf(" %.17g", y[i]);
        printf("\n");
    }
    fclose(inp);

    /* ---- shut down ------------------------------------------------------- */
    check("fmi2Terminate", Terminate(c));
    FreeInstance(c);
    fflush(stdout);
    if (dlclose(lib) != 0)
        die(3, "dlclose: %s", dlerror());
    printf("done\n");
    return 0;
}
