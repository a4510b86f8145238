/*
 * Threaded FMI 3.0 co-simulation host in plain C over the FMI 3.0 headers that
 * fmpy ships, used by tests/test_fmi3.py: tests/c_host/thread_host.c with the
 * FMI 3.0 API, the same config format and the same output, so that the FMI 3.0
 * FMUs' hashes can be compared with the FMI 2.0 FMUs' of thread_host.c.
 *
 *   fmi3_thread_host <config-file> parallel|serial
 *
 * No libpython is linked and no LD_PRELOAD is used: the FMUs' own layer loads
 * libpython when the process has none. Every FMU of the config runs in a
 * thread of its own: dlopen of its library, then (parallel) all threads wait
 * at one barrier and call fmi3InstantiateCoSimulation at the same moment, then
 * initialise and take their steps, free the instance and (optionally)
 * dlclose the library while the other threads are still stepping.
 * fmi3DoStep's outputs are checked on every step: eventHandlingNeeded,
 * terminateSimulation and earlyReturn false, lastSuccessfulTime the step's end. In serial
 * mode the same threads run one after another (the reference).
 *
 * config-file, one block per thread:
 *     fmu     <library.so> <instantiation token> <resource path>
 *     steps   <N>                        (communication steps of 0.01 s)
 *     inputs  <n> <vr_1> <start_1> ... <vr_n> <start_n>
 *     outputs <m> <vr_1> ... <vr_m>
 *     integer <vr> <value>               (any number; set in initialization mode)
 *     unload  <0|1>                      (dlclose after fmi3FreeInstance)
 *     end
 * Inputs before step k are start_j + a_j sin(0.37 (k + 1) (j + 1)), with
 * a_j = 0.01 max(1, |start_j|).
 *
 * stdout: one line per thread "thread <i> steps <N> hash <h> last <y_1>",
 * where h is the 64-bit FNV-1a hash of the bytes of every output after every
 * step ("%016llx") and y_1 the last value of the first output ("%.17g").
 * Any FMI status other than fmi3OK, or a NULL instance, prints the call to
 * stderr and ends the program with exit code 4 (usage and file errors: 2,
 * dlopen/dlsym errors: 3). FMU messages go to stderr.
 */
#include "thread_common.h"
#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message)
{
    const char *name = env ? (const char *)env : "?";
    if (status >= fmi3Warning)
        fprintf(stderr, "[%s] status %d %s: %s\n", name, (int)status,
                category ? category : "", message ? message : "");
}

#define CHECK(call, what)                                                  \
    do {                                                                   \
        fmi3Status st_ = (call);                                           \
        if (st_ != fmi3OK) die(4, "thread %d: %s returned %d", i, what, (int)st_); \
    } while (0)

static void *run(void *arg)
{
    int i = (int)(intptr_t)arg;
    Job *j = &jobs[i];
    void *h = dlopen(j->lib, RTLD_NOW | RTLD_LOCAL);
    if (!h) die(3, "dlopen %s: %s", j->lib, dlerror());
    fmi3InstantiateCoSimulationTYPE *instantiate =
        (fmi3InstantiateCoSimulationTYPE *)sym(h, "fmi3InstantiateCoSimulation");
    fmi3EnterInitializationModeTYPE *enter =
        (fmi3EnterInitializationModeTYPE *)sym(h, "fmi3EnterInitializationMode");
    fmi3ExitInitializationModeTYPE *exit_init =
        (fmi3ExitInitializationModeTYPE *)sym(h, "fmi3ExitInitializationMode");
    fmi3SetFloat64TYPE *set_real = (fmi3SetFloat64TYPE *)sym(h, "fmi3SetFloat64");
    fmi3SetInt32TYPE *set_int = (fmi3SetInt32TYPE *)sym(h, "fmi3SetInt32");
    fmi3GetFloat64TYPE *get_real = (fmi3GetFloat64TYPE *)sym(h, "fmi3GetFloat64");
    fmi3DoStepTYPE *do_step = (fmi3DoStepTYPE *)sym(h, "fmi3DoStep");
    fmi3TerminateTYPE *terminate = (fmi3TerminateTYPE *)sym(h, "fmi3Terminate");
    fmi3FreeInstanceTYPE *free_instance = (fmi3FreeInstanceTYPE *)sym(h, "fmi3FreeInstance");
    static char names[MAX_THREADS][32];
    char *name = names[i];
    snprintf(name, 32, "t%d", i);
    if (parallel) pthread_barrier_wait(&barrier);
    fmi3Instance c = instantiate(name, j->guid, j->uri, fmi3False, fmi3False, fmi3False,
                                 fmi3False, NULL, 0, name, logger, NULL);
    if (!c) die(4, "thread %d: fmi3InstantiateCoSimulation returned NULL", i);
    CHECK(enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), "fmi3EnterInitializationMode");
    if (j->n_int)
        CHECK(set_int(c, j->int_vr, (size_t)j->n_int, j->int_val, (size_t)j->n_int), "fmi3SetInt32");
    if (j->n_in)
        CHECK(set_real(c, j->in_vr, (size_t)j->n_in, j->in_start, (size_t)j->n_in), "fmi3SetFloat64");
    CHECK(exit_init(c), "fmi3ExitInitializationMode");
    double u[MAX_VARS], y[MAX_VARS];
    uint64_t hash = HASH_START;
    for (int k = 0; k < j->steps; k++) {
        inputs_at(j, k, u);
        if (j->n_in) CHECK(set_real(c, j->in_vr, (size_t)j->n_in, u, (size_t)j->n_in), "fmi3SetFloat64");
        fmi3Boolean event = fmi3True, term = fmi3True, early = fmi3True;
        fmi3Float64 last = -1.0;
        CHECK(do_step(c, k * 0.01, 0.01, fmi3True, &event, &term, &early, &last), "fmi3DoStep");
        if (event || term || early || last != k * 0.01 + 0.01)
            die(4, "thread %d: fmi3DoStep at step %d returned eventHandlingNeeded %d, "
                   "terminateSimulation %d, earlyReturn %d, lastSuccessfulTime %.17g", i, k,
                (int)event, (int)term, (int)early, last);
        CHECK(get_real(c, j->out_vr, (size_t)j->n_out, y, (size_t)j->n_out), "fmi3GetFloat64");
        hash = hash_outputs(hash, y, j->n_out);
    }
    CHECK(terminate(c), "fmi3Terminate");
    free_instance(c);
    j->hash = hash;
    j->last = y[0];
    if (j->unload && dlclose(h) != 0) die(3, "dlclose %s: %s", j->lib, dlerror());
    return NULL;
}

int main(int argc, char **argv)
{
    return host_main(argc, argv, "fmi3_thread_host", run);
}
