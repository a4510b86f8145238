/*
 * Threaded FMI 2.0 co-simulation host in plain C, used by tests/test_threads.py.
 *
 *   thread_host <config-file> parallel|serial
 *
 * No libpython is linked and no LD_PRELOAD is used: the FMUs' own layer loads
 * libpython when the process has none. Every FMU of the config runs in a
 * thread of its own: dlopen of its library, then (parallel) all threads wait
 * at one barrier and call fmi2Instantiate at the same moment, then set up,
 * initialise and take their steps, free the instance and (optionally)
 * dlclose the library while the other threads are still stepping. In serial
 * mode the same threads run one after another (the reference).
 *
 * config-file, one block per thread:
 *     fmu     <library.so> <guid> <resource-uri>
 *     steps   <N>                        (communication steps of 0.01 s)
 *     inputs  <n> <vr_1> <start_1> ... <vr_n> <start_n>
 *     outputs <m> <vr_1> ... <vr_m>
 *     integer <vr> <value>               (any number; set in initialization mode)
 *     unload  <0|1>                      (dlclose after fmi2FreeInstance)
 *     end
 * Inputs before step k are start_j + a_j sin(0.37 (k + 1) (j + 1)), with
 * a_j = 0.01 max(1, |start_j|).
 *
 * stdout: one line per thread "thread <i> steps <N> hash <h> last <y_1>",
 * where h is the 64-bit FNV-1a hash of the bytes of every output after every
 * step ("%016llx") and y_1 the last value of the first output ("%.17g").
 * Any FMI status other than fmi2OK, or a NULL instance, prints the call to
 * stderr and ends the program with exit code 4 (usage and file errors: 2,
 * dlopen/dlsym errors: 3). FMU messages go to stderr.
 */
#include "thread_common.h"
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    if (status >= fmi2Warning)
        fprintf(stderr, "[%s] status %d %s: %s\n", name ? name : "?", (int)status,
                category ? category : "", message ? message : "");
}

#define CHECK(call, what)                                                  \
    do {                                                                   \
        fmi2Status st_ = (call);                                           \
        if (st_ != fmi2OK) die(4, "thread %d: %s returned %d", i, what, (int)st_); \
    } while (0)

static void *run(void *arg)
{
    int i = (int)(intptr_t)arg;
    Job *j = &jobs[i];
    void *h = dlopen(j->lib, RTLD_NOW | RTLD_LOCAL);
    if (!h) die(3, "dlopen %s: %s", j->lib, dlerror());
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)sym(h, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)sym(h, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)sym(h, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init =
        (fmi2ExitInitializationModeTYPE *)sym(h, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)sym(h, "fmi2SetReal");
    fmi2SetIntegerTYPE *set_int = (fmi2SetIntegerTYPE *)sym(h, "fmi2SetInteger");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)sym(h, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)sym(h, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)sym(h, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)sym(h, "fmi2FreeInstance");
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    char name[32];
    snprintf(name, sizeof name, "t%d", i);
    if (parallel) pthread_barrier_wait(&barrier);
    fmi2Component c = instantiate(name, fmi2CoSimulation, j->guid, j->uri, &cb, fmi2False,
                                  fmi2False);
    if (!c) die(4, "thread %d: fmi2Instantiate returned NULL", i);
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    CHECK(enter(c), "fmi2EnterInitializationMode");
    if (j->n_int) CHECK(set_int(c, j->int_vr, (size_t)j->n_int, j->int_val), "fmi2SetInteger");
    if (j->n_in) CHECK(set_real(c, j->in_vr, (size_t)j->n_in, j->in_start), "fmi2SetReal");
    CHECK(exit_init(c), "fmi2ExitInitializationMode");
    double u[MAX_VARS], y[MAX_VARS];
    uint64_t hash = HASH_START;
    for (int k = 0; k < j->steps; k++) {
        inputs_at(j, k, u);
        if (j->n_in) CHECK(set_real(c, j->in_vr, (size_t)j->n_in, u), "fmi2SetReal");
        CHECK(do_step(c, k * 0.01, 0.01, fmi2True), "fmi2DoStep");
        CHECK(get_real(c, j->out_vr, (size_t)j->n_out, y), "fmi2GetReal");
        hash = hash_outputs(hash, y, j->n_out);
    }
    CHECK(terminate(c), "fmi2Terminate");
    free_instance(c);
    j->hash = hash;
    j->last = y[0];
    if (j->unload && dlclose(h) != 0) die(3, "dlclose %s: %s", j->lib, dlerror());
    return NULL;
}

int main(int argc, char **argv)
{
    return host_main(argc, argv, "thread_host", run);
}
