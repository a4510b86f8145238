/*
 * Stage 2 of the project's FMI layer: the CPython bridge (see bridge.h).
 *
 * Written against the stable ABI (Py_LIMITED_API = 3.9): one binary joins any
 * CPython from 3.9 on (stage 1 accepts 3.9 to 3.13, the versions tested). It
 * is not linked to libpython: stage 1 makes sure libpython's symbols are in
 * the process (a Python host has them; otherwise stage 1 loads libpython with
 * RTLD_GLOBAL) before it loads this library, by path and RTLD_LOCAL, so every
 * FMU binary binds its own copy and nothing here can be interposed by another
 * FMU's.
 *
 * Rules kept here:
 * - every entry point takes the GIL with PyGILState_Ensure and releases it,
 *   so any host thread may call; an interpreter this bridge started is
 *   released (PyEval_SaveThread) right after initialisation and never
 *   finalised; stage 1 calls bridge init under its process-wide lock, so
 *   the interpreter is started once per process, whatever the number of
 *   FMUs and threads;
 * - no Python exception leaves a call: it is formatted (message only for the
 *   model's own errors, the whole traceback otherwise) and logged at status
 *   error, and the call returns BRIDGE_ERROR with every object still valid;
 * - a bundle is imported as a package named after its build (stage 1 passes
 *   the name), never through sys.path, under one import lock per process
 *   (kept in the sys module, shared by every copy of this bridge), so a
 *   thread never sees another thread's half-imported bundle; the package is
 *   kept in sys.modules, so the same build loads any number of times and
 *   different builds never meet;
 * - the value buffer is exported to Python as a memoryview that is released
 *   before the buffer is freed: Python code that kept it gets ValueError,
 *   never freed memory.
 *
 * Starting CPython in a host without Python: the stable ABI has no
 * configuration API, and its Py_InitializeEx ends the process when the
 * interpreter cannot start. This bridge therefore calls the PyConfig
 * functions that every CPython 3.8 to 3.13 exports with the same signatures
 * (PyConfig_InitIsolatedConfig, Py_InitializeFromConfig, PyConfig_Clear,
 * looked up with dlsym) on an opaque buffer larger than any version's
 * PyConfig, setting no field itself: the isolated configuration installs no
 * signal handlers and ignores the environment, and the interpreter's home
 * is given with Py_SetPythonHome, which that configuration reads. A failure is
 * then a status with a message (PyStatus has had the same layout since 3.8),
 * never the end of the host process.
 */
#define Py_LIMITED_API 0x03090000
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>

#include "bridge.h"

#ifndef BRIDGE_SYMBOL
#error BRIDGE_SYMBOL must name the exported entry point
#endif

#define EXPORT __attribute__((visibility("default")))

#ifndef PyBUF_WRITE          /* the flag of PyMemoryView_FromMemory (3.3 on); limited API from 3.11 */
#define PyBUF_WRITE 0x200
#endif

struct BridgeSlave {
    PyObject *obj;          /* the Python slave */
    PyObject *raw_view;     /* memoryview over values (format 'B') */
    PyObject *do_step;      /* bound method, the hot path */
    PyObject *messages;     /* list of (status, category, text) the slave appends to */
    double *values;
    size_t n;
    unsigned char *table;
    bridge_log_fn log;
    void *env;
    int fmi;                /* 0: an FMI 2.0 front-end, 1: FMI 3.0 (names in messages) */
};

/* The helper functions below, as a dict, made by the first bridge_create of this
 * library's life and released by the bridge_destroy of its last slave: a host that
 * unloads the FMU (fmpy's freeInstance) unloads this library, whose statics are then
 * gone, so what they held must be released before (else a dict and two functions per
 * load stay in the interpreter). Both counters change only under the GIL. */
static PyObject *helpers = NULL;
static long live_slaves = 0;
static int (*is_finalizing)(void) = NULL;

static const char *HELPER_CODE =
    "import _thread, importlib.util, sys, traceback\n"
    "_lock = sys.__dict__.setdefault('_auvfmu_import_lock', _thread.RLock())\n"
    "def load(name, path):\n"
    "    with _lock:\n"
    "        mod = sys.modules.get(name)\n"
    "        if mod is not None:\n"
    "            return mod\n"
    "        spec = importlib.util.spec_from_file_location(\n"
    "            name, path + '/__init__.py', submodule_search_locations=[path])\n"
    "        if spec is None:\n"
    "            raise ImportError('no Python bundle in ' + path)\n"
    "        mod = importlib.util.module_from_spec(spec)\n"
    "        sys.modules[name] = mod\n"
    "        try:\n"
    "            spec.loader.exec_module(mod)\n"
    "        except BaseException:\n"
    "            for key in [k for k in sys.modules if k == name or k.startswith(name + '.')]:\n"
    "                del sys.modules[key]\n"
    "            raise\n"
    "        return mod\n"
    "def describe(exc):\n"
    "    if getattr(exc, 'fmi_user_error', False):\n"
    "        return str(exc)\n"
    "    return ''.join(traceback.format_exception(type(exc), exc, exc.__traceback__)).rstrip()\n";

static const char *METHODS[CALL_COUNT] = {
    "setup_experiment", "enter_initialization_mode", "refresh", "exit_initialization_mode",
    "do_step", "reset", "terminate"};
/* the FMI function of each call, as the front-end (FMI 2.0 or 3.0) names it */
static const char *FMI_NAMES[2][CALL_COUNT] = {
    {"fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2GetXXX (initial outputs)",
     "fmi2ExitInitializationMode", "fmi2DoStep", "fmi2Reset", "fmi2Terminate"},
    {"fmi3EnterInitializationMode", "fmi3EnterInitializationMode",
     "fmi3GetXXX (initial outputs)", "fmi3ExitInitializationMode", "fmi3DoStep", "fmi3Reset",
     "fmi3Terminate"}};
static const char *FMI_GET_STATE[2] = {"fmi2GetFMUstate", "fmi3GetFMUState"};
static const char *FMI_SET_STATE[2] = {"fmi2SetFMUstate", "fmi3SetFMUState"};
static const char *FMI_FREE[2] = {"fmi2FreeInstance", "fmi3FreeInstance"};

static int finalizing(void)
{
    return is_finalizing ? is_finalizing() : 0;
}

static void log_to(bridge_log_fn log, void *env, int status, const char *category,
                   const char *msg)
{
    if (log) log(env, status, category, msg);
}

/* UTF-8 bytes of a str (a new reference, NULL with the error cleared) */
static PyObject *utf8(PyObject *str)
{
    PyObject *b = (str && PyUnicode_Check(str)) ? PyUnicode_AsUTF8String(str) : NULL;
    if (!b) PyErr_Clear();
    return b;
}

/* Log the pending Python exception (and clear it). */
static void log_exception(bridge_log_fn log, void *env, const char *what)
{
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    if (!type) return;
    PyErr_NormalizeException(&type, &value, &tb);
    if (tb && value) PyException_SetTraceback(value, tb);
    PyObject *describe = helpers ? PyDict_GetItemString(helpers, "describe") : NULL;
    PyObject *s = (describe && value) ? PyObject_CallFunctionObjArgs(describe, value, NULL) : NULL;
    PyObject *b = utf8(s);
    const char *text = b ? PyBytes_AsString(b) : NULL;
    if (!text) {
        PyErr_Clear();
        text = "a Python exception that could not be formatted";
    }
    size_t len = strlen(what) + strlen(text) + 4;
    char *msg = malloc(len);
    if (msg) {
        snprintf(msg, len, "%s: %s", what, text);
        log_to(log, env, BRIDGE_ERROR, "logStatusError", msg);
        free(msg);
    }
    Py_XDECREF(b);
    Py_XDECREF(s);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    PyErr_Clear();
}

/* Forward the messages the slave queued, then empty the queue. */
static void drain(BridgeSlave *s)
{
    Py_ssize_t n = s->messages ? PyList_Size(s->messages) : 0;
    if (n <= 0) {
        PyErr_Clear();
        return;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = PyList_GetItem(s->messages, i);   /* borrowed */
        long status = BRIDGE_ERROR;
        PyObject *cat = NULL, *txt = NULL;
        if (item && PyTuple_Check(item) && PyTuple_Size(item) == 3) {
            status = PyLong_AsLong(PyTuple_GetItem(item, 0));
            cat = utf8(PyTuple_GetItem(item, 1));
            txt = utf8(PyTuple_GetItem(item, 2));
        }
        const char *category = cat ? PyBytes_AsString(cat) : NULL;
        const char *text = txt ? PyBytes_AsString(txt) : NULL;
        if (PyErr_Occurred() || !category || !text) {
            PyErr_Clear();
            log_to(s->log, s->env, BRIDGE_ERROR, "logStatusError",
                   "the slave queued a malformed log message");
        } else {
            log_to(s->log, s->env, (int)status, category, text);
        }
        Py_XDECREF(cat);
        Py_XDECREF(txt);
    }
    if (PyList_SetSlice(s->messages, 0, n, NULL) < 0) PyErr_Clear();
}

/* The helper functions, compiled in this interpreter (GIL held). */
static int make_helpers(char *err, size_t errlen)
{
    if (helpers) return 0;
    PyObject *d = PyDict_New();
    PyObject *b = d ? PyEval_GetBuiltins() : NULL;   /* borrowed */
    PyObject *code = NULL, *r = NULL;
    if (d && b && PyDict_SetItemString(d, "__builtins__", b) == 0)
        code = Py_CompileString(HELPER_CODE, "<auvfmu bridge>", Py_file_input);
    if (code) r = PyEval_EvalCode(code, d, d);
    if (r && !helpers) {      /* the helper code released the GIL: keep one */
        helpers = d;
        d = NULL;
    } else if (!r) {
        PyErr_Clear();
        snprintf(err, errlen, "the bridge's helper code did not run in this interpreter");
    }
    Py_XDECREF(r);
    Py_XDECREF(code);
    Py_XDECREF(d);
    return helpers ? 0 : -1;
}

/* Release the helpers (GIL held): clear the dict first, since its functions refer to it
 * as their globals (a cycle only the garbage collector would break). */
static void release_helpers(void)
{
    PyObject *d = helpers;
    helpers = NULL;
    if (d) {
        PyDict_Clear(d);
        Py_DECREF(d);
    }
}

typedef struct {               /* PyStatus, the same in CPython 3.8 to 3.13 */
    int type;
    const char *func;
    const char *err_msg;
    int exitcode;
} Status;

/* Start an interpreter in a process that has none (see the file comment). */
static int start_interpreter(const char *python_home, char *err, size_t errlen)
{
    void (*init_isolated)(void *) = (void (*)(void *))dlsym(RTLD_DEFAULT,
                                                            "PyConfig_InitIsolatedConfig");
    Status (*from_config)(const void *) = (Status (*)(const void *))dlsym(
        RTLD_DEFAULT, "Py_InitializeFromConfig");
    void (*clear)(void *) = (void (*)(void *))dlsym(RTLD_DEFAULT, "PyConfig_Clear");
    void (*set_home)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(RTLD_DEFAULT,
                                                                         "Py_SetPythonHome");
    if (!init_isolated || !from_config || !clear || !set_home) {
        snprintf(err, errlen, "the loaded libpython lacks the start-up functions of CPython "
                              "3.8 to 3.13 (PyConfig_InitIsolatedConfig, Py_InitializeFromConfig, "
                              "Py_SetPythonHome)");
        return -1;
    }
    if (python_home && *python_home) {
        /* kept for the life of the process, as Py_SetPythonHome requires */
        wchar_t *home = Py_DecodeLocale(python_home, NULL);
        if (!home) {
            snprintf(err, errlen, "the Python home %s cannot be decoded", python_home);
            return -1;
        }
        set_home(home);
    }
    static union { double align; char bytes[16384]; } config;   /* > sizeof(PyConfig) */
    memset(&config, 0, sizeof config);
    init_isolated(&config);
    Status st = from_config(&config);
    clear(&config);
    if (st.type != 0) {
        snprintf(err, errlen, "CPython could not be started (home %s): %s%s%s",
                 python_home && *python_home ? python_home : "(default)",
                 st.func ? st.func : "", st.func ? ": " : "",
                 st.err_msg ? st.err_msg : "unknown error");
        return -1;
    }
    PyEval_SaveThread();
    return 0;
}

static int bridge_start(const char *python_home, char *err, size_t errlen)
{
    if (!is_finalizing) {
        is_finalizing = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsFinalizing");      /* 3.13 */
        if (!is_finalizing) is_finalizing = (int (*)(void))dlsym(RTLD_DEFAULT, "_Py_IsFinalizing");
    }
    if (Py_IsInitialized()) return 0;
    return start_interpreter(python_home, err, errlen);
}

static int bridge_init(char *err, size_t errlen)
{
    PyGILState_STATE g = PyGILState_Ensure();
    int ok = make_helpers(err, errlen);
    PyGILState_Release(g);
    return ok;
}

static BridgeSlave *bridge_create(const char *bundle_dir, const char *package,
                                  const char *instance_name, const char *resource_dir,
                                  const char *guid, int fmi_version, bridge_log_fn log,
                                  void *env, double **values, size_t *n,
                                  const unsigned char **table)
{
    PyGILState_STATE g = PyGILState_Ensure();
    BridgeSlave *s = calloc(1, sizeof(BridgeSlave));
    PyObject *mod = NULL, *factory = NULL, *tab = NULL, *r = NULL;
    int counted = 0;
    if (!s) goto fail;
    s->fmi = fmi_version == 3 ? 1 : 0;
    s->log = log;
    s->env = env;
    char why[200];
    if (make_helpers(why, sizeof why) != 0) {   /* released with the last slave: again */
        log_to(log, env, BRIDGE_ERROR, "logStatusError", why);
        goto fail;
    }
    /* counted from here: importing and creating release the GIL, and a slave freed
     * meanwhile on another thread must not release the helpers this one is using */
    live_slaves++;
    counted = 1;
    PyObject *load = PyDict_GetItemString(helpers, "load");   /* borrowed */
    mod = PyObject_CallFunction(load, "ss", package, bundle_dir);
    if (!mod) { log_exception(log, env, "importing the FMU's Python code failed"); goto fail; }
    factory = PyObject_GetAttrString(mod, "create_slave");
    if (!factory) { log_exception(log, env, "the FMU's Python code has no create_slave"); goto fail; }
    s->obj = PyObject_CallFunction(factory, "sss", instance_name, resource_dir, guid);
    if (!s->obj) { log_exception(log, env, "creating the slave failed"); goto fail; }
    s->messages = PyObject_GetAttrString(s->obj, "messages");
    if (!s->messages || !PyList_Check(s->messages)) {
        if (PyErr_Occurred()) log_exception(log, env, "slave.messages");
        log_to(log, env, BRIDGE_ERROR, "logStatusError", "slave.messages must be a list");
        goto fail;
    }
    tab = PyObject_GetAttrString(s->obj, "table");
    if (!tab || !PyBytes_Check(tab) || PyBytes_Size(tab) % 3 != 0 || PyBytes_Size(tab) == 0) {
        if (PyErr_Occurred()) log_exception(log, env, "slave.table");
        log_to(log, env, BRIDGE_ERROR, "logStatusError",
               "slave.table must be bytes, 3 per variable");
        goto fail;
    }
    s->n = (size_t)PyBytes_Size(tab) / 3;
    s->table = malloc(3 * s->n);
    s->values = calloc(s->n, sizeof(double));
    if (!s->table || !s->values) goto fail;
    memcpy(s->table, PyBytes_AsString(tab), 3 * s->n);
    s->raw_view = PyMemoryView_FromMemory((char *)s->values, (Py_ssize_t)(s->n * sizeof(double)),
                                          PyBUF_WRITE);
    if (!s->raw_view) { log_exception(log, env, "memoryview"); goto fail; }
    r = PyObject_CallMethod(s->obj, "attach", "O", s->raw_view);
    if (!r) { log_exception(log, env, "attaching the value buffer failed"); goto fail; }
    s->do_step = PyObject_GetAttrString(s->obj, "do_step");
    if (!s->do_step) { log_exception(log, env, "slave.do_step"); goto fail; }
    drain(s);
    Py_XDECREF(r);
    Py_XDECREF(tab);
    Py_XDECREF(factory);
    Py_XDECREF(mod);
    *values = s->values;
    *n = s->n;
    *table = s->table;
    PyGILState_Release(g);
    return s;
fail:
    if (PyErr_Occurred()) log_exception(log, env, "creating the slave failed");
    if (s) drain(s);
    Py_XDECREF(r);
    Py_XDECREF(tab);
    Py_XDECREF(factory);
    Py_XDECREF(mod);
    if (counted && --live_slaves == 0) release_helpers();
    PyGILState_Release(g);
    if (s) {
        /* release what was made; the buffer only once no view can reach it */
        g = PyGILState_Ensure();
        int view_released = 1;
        if (s->raw_view) {
            PyObject *x = PyObject_CallMethod(s->raw_view, "release", NULL);
            if (!x) { PyErr_Clear(); view_released = 0; }
            Py_XDECREF(x);
        }
        Py_XDECREF(s->do_step);
        Py_XDECREF(s->raw_view);
        Py_XDECREF(s->messages);
        Py_XDECREF(s->obj);
        PyGILState_Release(g);
        free(s->table);
        if (view_released) free(s->values);
        free(s);
    }
    return NULL;
}

static int status_of(BridgeSlave *s, PyObject *r, const char *what, int do_step)
{
    long st = BRIDGE_OK;
    if (!r) {
        log_exception(s->log, s->env, what);
        return BRIDGE_ERROR;
    }
    if (r != Py_None) {
        st = PyLong_AsLong(r);
        if (PyErr_Occurred()
            || !((st >= BRIDGE_OK && st <= BRIDGE_DISCARD) || (do_step && st == BRIDGE_DISCARD_TERMINAL))) {
            PyErr_Clear();
            log_to(s->log, s->env, BRIDGE_ERROR, "logStatusError",
                   "the slave returned an invalid status");
            st = BRIDGE_ERROR;
        }
    }
    Py_DECREF(r);
    return (int)st;
}

static int bridge_call(BridgeSlave *s, int what, double a, double b, int flag)
{
    if (what < 0 || what >= CALL_COUNT) return BRIDGE_ERROR;
    PyGILState_STATE g = PyGILState_Ensure();
    PyObject *r;
    if (what == CALL_DO_STEP) {
        PyObject *args[3] = {PyFloat_FromDouble(a), PyFloat_FromDouble(b), PyBool_FromLong(flag)};
        r = (args[0] && args[1] && args[2])
            ? PyObject_CallFunctionObjArgs(s->do_step, args[0], args[1], args[2], NULL) : NULL;
        Py_XDECREF(args[0]);
        Py_XDECREF(args[1]);
        Py_XDECREF(args[2]);
    } else if (what == CALL_SETUP_EXPERIMENT) {
        r = PyObject_CallMethod(s->obj, METHODS[what], "dd", a, b);
    } else {
        r = PyObject_CallMethod(s->obj, METHODS[what], NULL);
    }
    int st = status_of(s, r, FMI_NAMES[s->fmi][what], what == CALL_DO_STEP);
    drain(s);
    PyGILState_Release(g);
    return st;
}

static int bridge_get_state(BridgeSlave *s, char **data, size_t *size)
{
    PyGILState_STATE g = PyGILState_Ensure();
    int st = BRIDGE_ERROR;
    PyObject *r = PyObject_CallMethod(s->obj, "get_state", NULL);
    if (!r) {
        log_exception(s->log, s->env, FMI_GET_STATE[s->fmi]);
    } else if (!PyBytes_Check(r)) {
        log_to(s->log, s->env, BRIDGE_ERROR, "logStatusError", "get_state must return bytes");
    } else {
        *size = (size_t)PyBytes_Size(r);
        *data = malloc(*size ? *size : 1);
        if (*data) {
            memcpy(*data, PyBytes_AsString(r), *size);
            st = BRIDGE_OK;
        }
    }
    Py_XDECREF(r);
    drain(s);
    PyGILState_Release(g);
    return st;
}

static int bridge_set_state(BridgeSlave *s, const char *data, size_t size)
{
    PyGILState_STATE g = PyGILState_Ensure();
    PyObject *b = PyBytes_FromStringAndSize(data, (Py_ssize_t)size);
    PyObject *r = b ? PyObject_CallMethod(s->obj, "set_state", "O", b) : NULL;
    int st = status_of(s, r, FMI_SET_STATE[s->fmi], 0);
    Py_XDECREF(b);
    drain(s);
    PyGILState_Release(g);
    return st;
}

static const char *FMI_SET_STRING[2] = {"fmi2SetString", "fmi3SetString"};
static const char *FMI_GET_STRING[2] = {"fmi2GetString", "fmi3GetString"};

static int bridge_set_string(BridgeSlave *s, size_t vr, const char *value)
{
    PyGILState_STATE g = PyGILState_Ensure();
    PyObject *text = PyUnicode_DecodeUTF8(value, (Py_ssize_t)strlen(value), "surrogateescape");
    PyObject *r = text ? PyObject_CallMethod(s->obj, "set_string", "nO", (Py_ssize_t)vr, text)
                       : NULL;
    int st = status_of(s, r, FMI_SET_STRING[s->fmi], 0);
    Py_XDECREF(text);
    drain(s);
    PyGILState_Release(g);
    return st;
}

static int bridge_get_string(BridgeSlave *s, size_t vr, char **value)
{
    PyGILState_STATE g = PyGILState_Ensure();
    int st = BRIDGE_ERROR;
    PyObject *r = PyObject_CallMethod(s->obj, "get_string", "n", (Py_ssize_t)vr);
    PyObject *b = (r && PyUnicode_Check(r))
                  ? PyUnicode_AsEncodedString(r, "utf-8", "surrogateescape") : NULL;
    if (!b) {
        if (PyErr_Occurred()) log_exception(s->log, s->env, FMI_GET_STRING[s->fmi]);
        else log_to(s->log, s->env, BRIDGE_ERROR, "logStatusError", "get_string must return str");
    } else {
        const char *text = PyBytes_AsString(b);
        size_t len = text ? strlen(text) : 0;
        *value = text ? malloc(len + 1) : NULL;
        if (*value) {
            memcpy(*value, text, len + 1);
            st = BRIDGE_OK;
        }
        PyErr_Clear();
    }
    Py_XDECREF(b);
    Py_XDECREF(r);
    drain(s);
    PyGILState_Release(g);
    return st;
}

static void bridge_destroy(BridgeSlave *s)
{
    if (!s) return;
    int view_released = 0;
    if (!finalizing()) {
        PyGILState_STATE g = PyGILState_Ensure();
        PyObject *r = PyObject_CallMethod(s->obj, "close", NULL);
        if (!r) log_exception(s->log, s->env, FMI_FREE[s->fmi]);
        Py_XDECREF(r);
        drain(s);
        r = PyObject_CallMethod(s->raw_view, "release", NULL);
        if (r) view_released = 1;
        else log_exception(s->log, s->env, "releasing the value buffer (kept allocated)");
        Py_XDECREF(r);
        Py_CLEAR(s->do_step);
        Py_CLEAR(s->raw_view);
        Py_CLEAR(s->messages);
        Py_CLEAR(s->obj);
        if (--live_slaves == 0) release_helpers();
        PyGILState_Release(g);
    }
    /* while the interpreter is finalizing, its objects are left to it and the
     * buffer is kept: a view may still reach it */
    free(s->table);
    if (view_released) free(s->values);
    free(s);
}

static const Bridge BRIDGE = {
    BRIDGE_ABI_VERSION, bridge_start, bridge_init, bridge_create, bridge_call, bridge_get_state,
    bridge_set_state, bridge_set_string, bridge_get_string, bridge_destroy};

EXPORT const Bridge *BRIDGE_SYMBOL(void)
{
    return &BRIDGE;
}
