/*
 * FMI 2.0 co-simulation master in plain C for several FMUs in a closed loop,
 * used by tests/test_c_loop.py (the project's controller, plant and reference
 * trajectory FMUs, and its navigation sensors).
 *
 *   loop_host <config-file>
 *
 * Each FMU's shared library is loaded with dlopen/dlsym; the program has no
 * link-time dependency on the FMUs or on libpython and needs no LD_PRELOAD:
 * the FMUs' own FMI layer loads libpython when the process has none.
 *
 * config-file (whitespace-separated keywords; value references from
 * modelDescription.xml, FMUs numbered 0.. in the order of their "fmu" lines):
 *     fmu     <library.so> <guid> <resource-uri> <instance-name>
 *     steps   <N>
 *     step    <h>
 *     integer <fmu> <vr> <value>      (set in initialization mode)
 *     real    <fmu> <vr> <value>      (set in initialization mode)
 *     connect <from-fmu> <output-vr> <to-fmu> <input-vr>
 *     record  <fmu> <n> <vr_1> ... <vr_n>
 *
 * Stepping is Gauss-Seidel in the order of the "fmu" lines: at t_k each FMU
 * gets its inputs from the current outputs of its sources, then steps to
 * t_k + h, so an FMU listed after its source sees the source's output at
 * t_k + h, one listed before it the output at t_k. For the AUV loop the order
 * controller, plant, trajectory is harness/cosim/master.py's gauss-seidel scheme:
 * the controller reads the plant and the trajectory at t_k, the plant the
 * controller's command of that step (data flow trajectory -> controller ->
 * plant). With the navigation sensors the order is sensors, controller, plant,
 * trajectory: at t_k the sensors read the plant's state at t_k, the controller
 * their measurement of t_k (data flow trajectory -> sensors -> controller ->
 * plant), as the harness's master. Initialization: enter initialization mode and set the parameters of
 * all FMUs, then propagate the connections in the same order once, then exit
 * initialization mode in the order of the "fmu" lines.
 *
 * stdout: "init <recorded outputs of FMU 0> <of FMU 1> ..." after
 * initialization, then per step "step k t <recorded outputs of each FMU
 * after its step from t_k>", numbers with "%.17g", then "done".
 *
 * Every FMI call's status is checked: any status other than fmi2OK prints the
 * function name to stderr and ends the program with exit code 4 (usage and
 * file errors: 2, dlopen/dlsym/dlclose errors: 3).
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define MAX_FMUS 8
#define MAX_ITEMS 512
#define MAX_REC 128

typedef struct {
    char lib_path[1024], guid[128], resources[1024], instance[128];
    void *lib;
    fmi2Component c;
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
    size_t n_rec;
    fmi2ValueReference rec[MAX_REC];
} Fmu;

typedef struct { int fmu; fmi2ValueReference vr; int is_int; double value; } Param;
typedef struct { int from; fmi2ValueReference out; int to; fmi2ValueReference in; } Link;

static Fmu fmus[MAX_FMUS];
static int n_fmus = 0;
static Param params[MAX_ITEMS];
static size_t n_params = 0;
static Link links[MAX_ITEMS];
static size_t n_links = 0;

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
    fprintf(stderr, "loop_host: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    fflush(stdout);
    fflush(stderr);
    _exit(code);
}

static void check(const Fmu *f, const char *function, fmi2Status status)
{
    if (status != fmi2OK)
        die(4, "%s: %s returned %s (%d)", f->instance, function, status_name(status), (int)status);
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

static int fmu_index(FILE *cfg, const char *what)
{
    int i;
    if (fscanf(cfg, "%d", &i) != 1 || i < 0 || i >= n_fmus)
        die(2, "config: bad FMU number in %s (define FMUs first)", what);
    return i;
}

static void load(Fmu *f)
{
    f->lib = dlopen(f->lib_path, RTLD_NOW | RTLD_LOCAL);
    if (f->lib == NULL)
        die(3, "dlopen(%s): %s", f->lib_path, dlerror());
    f->Instantiate = (fmi2InstantiateTYPE *)sym(f->lib, "fmi2Instantiate");
    f->SetupExperiment = (fmi2SetupExperimentTYPE *)sym(f->lib, "fmi2SetupExperiment");
    f->EnterInitializationMode =
        (fmi2EnterInitializationModeTYPE *)sym(f->lib, "fmi2EnterInitializationMode");
    f->ExitInitializationMode =
        (fmi2ExitInitializationModeTYPE *)sym(f->lib, "fmi2ExitInitializationMode");
    f->SetInteger = (fmi2SetIntegerTYPE *)sym(f->lib, "fmi2SetInteger");
    f->SetReal = (fmi2SetRealTYPE *)sym(f->lib, "fmi2SetReal");
    f->GetReal = (fmi2GetRealTYPE *)sym(f->lib, "fmi2GetReal");
    f->DoStep = (fmi2DoStepTYPE *)sym(f->lib, "fmi2DoStep");
    f->Terminate = (fmi2TerminateTYPE *)sym(f->lib, "fmi2Terminate");
    f->FreeInstance = (fmi2FreeInstanceTYPE *)sym(f->lib, "fmi2FreeInstance");
}

/* inputs of FMU `to` from the current outputs of its sources */
static void set_inputs(int to)
{
    size_t i;
    for (i = 0; i < n_links; i++) {
        fmi2Real v;
        if (links[i].to != to)
            continue;
        check(&fmus[links[i].from], "fmi2GetReal",
              fmus[links[i].from].GetReal(fmus[links[i].from].c, &links[i].out, 1, &v));
        check(&fmus[to], "fmi2SetReal", fmus[to].SetReal(fmus[to].c, &links[i].in, 1, &v));
    }
}

static void print_recorded(const Fmu *f)
{
    fmi2Real y[MAX_REC];
    size_t i;
    if (f->n_rec == 0)
        return;
    check(f, "fmi2GetReal", f->GetReal(f->c, f->rec, f->n_rec, y));
    for (i = 0; i < f->n_rec; i++)
        printf(" %.17g", y[i]);
}

int main(int argc, char **argv)
{
    char key[64];
    long steps = -1, k;
    double h = 0.0, t;
    int i;
    size_t j;
    FILE *cfg;
    fmi2CallbackFunctions callbacks;

    if (argc != 2)
        die(2, "usage: %s <config-file>", argv[0]);
    cfg = fopen(argv[1], "r");
    if (cfg == NULL)
        die(2, "cannot open config file %s", argv[1]);
    while (fscanf(cfg, "%63s", key) == 1) {
        if (strcmp(key, "fmu") == 0) {
            Fmu *f;
            if (n_fmus == MAX_FMUS)
                die(2, "config: more than %d FMUs", MAX_FMUS);
            f = &fmus[n_fmus];
            memset(f, 0, sizeof *f);
            if (fscanf(cfg, "%1023s %127s %1023s %127s", f->lib_path, f->guid, f->resources,
                       f->instance) != 4)
                die(2, "config: fmu needs <library> <guid> <resource-uri> <instance>");
            n_fmus++;
        } else if (strcmp(key, "steps") == 0) {
            if (fscanf(cfg, "%ld", &steps) != 1 || steps < 0)
                die(2, "config: bad steps");
        } else if (strcmp(key, "step") == 0) {
            if (fscanf(cfg, "%lf", &h) != 1 || !(h > 0.0))
                die(2, "config: bad step");
        } else if (strcmp(key, "integer") == 0 || strcmp(key, "real") == 0) {
            Param *p = &params[n_params];
            if (n_params == MAX_ITEMS)
                die(2, "config: too many parameters");
            p->is_int = key[0] == 'i';
            p->fmu = fmu_index(cfg, key);
            if (fscanf(cfg, "%u %lf", &p->vr, &p->value) != 2)
                die(2, "config: bad %s parameter", key);
            n_params++;
        } else if (strcmp(key, "connect") == 0) {
            Link *l = &links[n_links];
            if (n_links == MAX_ITEMS)
                die(2, "config: too many connections");
            l->from = fmu_index(cfg, key);
            if (fscanf(cfg, "%u", &l->out) != 1)
                die(2, "config: bad output vr in connect");
            l->to = fmu_index(cfg, key);
            if (fscanf(cfg, "%u", &l->in) != 1)
                die(2, "config: bad input vr in connect");
            n_links++;
        } else if (strcmp(key, "record") == 0) {
            Fmu *f = &fmus[fmu_index(cfg, key)];
            if (fscanf(cfg, "%zu", &f->n_rec) != 1 || f->n_rec > MAX_REC)
                die(2, "config: bad record count");
            for (j = 0; j < f->n_rec; j++)
                if (fscanf(cfg, "%u", &f->rec[j]) != 1)
                    die(2, "config: bad record vr %zu", j + 1);
        } else {
            die(2, "config: unknown keyword '%s'", key);
        }
    }
    fclose(cfg);
    if (n_fmus == 0 || steps < 0 || !(h > 0.0))
        die(2, "config: fmu, steps and step are required");

    memset(&callbacks, 0, sizeof callbacks);
    callbacks.logger = logger;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;

    /* ---- instantiate, parameters, initialization --------------------- */
    for (i = 0; i < n_fmus; i++) {
        Fmu *f = &fmus[i];
        load(f);
        f->c = f->Instantiate(f->instance, fmi2CoSimulation, f->guid, f->resources, &callbacks,
                              fmi2False, fmi2False);
        if (f->c == NULL)
            die(4, "%s: fmi2Instantiate returned NULL", f->instance);
        check(f, "fmi2SetupExperiment", f->SetupExperiment(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        check(f, "fmi2EnterInitializationMode", f->EnterInitializationMode(f->c));
    }
    for (j = 0; j < n_params; j++) {
        Fmu *f = &fmus[params[j].fmu];
        if (params[j].is_int) {
            fmi2Integer v = (fmi2Integer)params[j].value;
            check(f, "fmi2SetInteger", f->SetInteger(f->c, &params[j].vr, 1, &v));
        } else {
            fmi2Real v = params[j].value;
            check(f, "fmi2SetReal", f->SetReal(f->c, &params[j].vr, 1, &v));
        }
    }
    for (i = 0; i < n_fmus; i++)
        set_inputs(i);
    for (i = 0; i < n_fmus; i++)
        check(&fmus[i], "fmi2ExitInitializationMode", fmus[i].ExitInitializationMode(fmus[i].c));
    printf("init");
    for (i = 0; i < n_fmus; i++)
        print_recorded(&fmus[i]);
    printf("\n");

    /* ---- Gauss-Seidel steps -------------------------------------------- */
    for (k = 0; k < steps; k++) {
        t = (double)k * h;
        for (i = 0; i < n_fmus; i++) {
            set_inputs(i);
            check(&fmus[i], "fmi2DoStep", fmus[i].DoStep(fmus[i].c, t, h, fmi2True));
        }
        printf("step %ld %.17g", k, t);
        for (i = 0; i < n_fmus; i++)
            print_recorded(&fmus[i]);
        printf("\n");
    }

    /* ---- shut down ------------------------------------------------------- */
    for (i = 0; i < n_fmus; i++) {
        check(&fmus[i], "fmi2Terminate", fmus[i].Terminate(fmus[i].c));
        fmus[i].FreeInstance(fmus[i].c);
    }
    fflush(stdout);
    for (i = 0; i < n_fmus; i++)
        if (dlclose(fmus[i].lib) != 0)
            die(3, "dlclose: %s", dlerror());
    printf("done\n");
    return 0;
}
