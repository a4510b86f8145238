/*
 * Loading the Python runtime of an FMU binary (see runtime.h).
 *
 * Build-time definitions: BRIDGE_FILE (file name of this binary's bridge, in
 * the same folder), BRIDGE_SYMBOL (its entry point), LIBPYTHON_BUILD (path of
 * the build's libpython), PYTHONHOME_BUILD (its prefix).
 *
 * Which interpreter runs the model:
 * 1. A process with Python (a Python host, or a host that loaded libpython):
 *    its interpreter, when it is CPython 3.PY_MINOR_MIN to 3.PY_MINOR_MAX;
 *    another version is refused with a message naming the supported range.
 *    A libpython the host loaded privately (RTLD_LOCAL) is made global
 *    (RTLD_NOLOAD), never loaded a second time.
 * 2. Otherwise libpython is loaded (RTLD_GLOBAL), the first that loads of:
 *    $AUVFMU_LIBPYTHON (if set, and then only it), the build's libpython
 *    (LIBPYTHON_BUILD), then libpython3.13.so.1.0 ... libpython3.9.so.1.0
 *    through the dynamic loader's search path (LD_LIBRARY_PATH, ld.so.cache,
 *    system folders). Its home (the prefix holding lib/python3.x) is
 *    $AUVFMU_PYTHONHOME if set, the build's prefix for the build's library,
 *    else found from the library's own folder (<prefix>/lib or
 *    <prefix>/lib/<multiarch>); without one the load is refused with a
 *    message rather than started blind.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <link.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "runtime.h"

#define STR_(x) #x
#define STR(x) STR_(x)
#define HIDDEN __attribute__((visibility("hidden")))

/* libauvfmu_process_lock.so.1 (process_lock.c): one mutex per process */
void auvfmu_process_lock_v1(void);
void auvfmu_process_unlock_v1(void);

static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;   /* this binary's */
static const Bridge *bridge = NULL;    /* opened and initialised */
static const Bridge *opened = NULL;    /* opened, interpreter running */
static void *bridge_handle = NULL;
static char load_error[1024] = "";
static int live_instances = 0;

typedef const char *(*version_fn)(void);

/* x of a "3.x..." version string; -1 if it is not CPython 3 */
static int minor_of(const char *v)
{
    if (!v || v[0] != '3' || v[1] != '.' || v[2] < '0' || v[2] > '9') return -1;
    return (int)strtol(v + 2, NULL, 10);
}

/* "3.12.1" of "3.12.1 (main, ...) \n[GCC ...]" */
static void version_number(const char *v, char *out, size_t n)
{
    size_t k = 0;
    while (v && v[k] && v[k] != ' ' && v[k] != '\n' && k + 1 < n) k++;
    snprintf(out, n, "%.*s", (int)k, v ? v : "?");
}

static int supported(int minor) { return minor >= PY_MINOR_MIN && minor <= PY_MINOR_MAX; }

#define RANGE "CPython 3." STR(PY_MINOR_MIN) " to 3." STR(PY_MINOR_MAX)

/* a libpython3.x mapped into the process (by path), or "" */
static int find_mapped(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    const char *name = info->dlpi_name, *base = name ? strrchr(name, '/') : NULL;
    base = base ? base + 1 : name;
    if (base && strncmp(base, "libpython3.", 11) == 0 && base[11] >= '0' && base[11] <= '9') {
        snprintf((char *)data, PATH_MAX, "%s", name);
        return 1;
    }
    return 0;
}

static int has_stdlib(const char *prefix, int minor)
{
    char path[PATH_MAX + 32];
    struct stat sb;
    snprintf(path, sizeof path, "%s/lib/python3.%d/os.py", prefix, minor);
    return stat(path, &sb) == 0 && S_ISREG(sb.st_mode);
}

/* the prefix of the libpython that defines `symbol`, or "" */
static void derive_home(void *symbol, int minor, char *home, size_t n)
{
    Dl_info info;
    char real[PATH_MAX];
    home[0] = '\0';
    if (!dladdr(symbol, &info) || !info.dli_fname || !realpath(info.dli_fname, real)) return;
    for (int up = 0; up < 3; up++) {        /* <prefix>/lib[/<multiarch>]/libpython... */
        char *slash = strrchr(real, '/');
        if (!slash || slash == real) return;
        *slash = '\0';
        if (has_stdlib(real, minor)) {
            snprintf(home, n, "%s", real);
            return;
        }
    }
}

/* libpython for a process without Python: the handle, its path in `used` */
static void *open_libpython(char *used, size_t n)
{
    const char *env = getenv("AUVFMU_LIBPYTHON");
    if (env && *env) {
        void *h = dlopen(env, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
        if (!h)
            snprintf(load_error, sizeof load_error,
                     "the host has no Python, and AUVFMU_LIBPYTHON = %s could not be loaded (%s)",
                     env, dlerror());
        else
            snprintf(used, n, "%s", env);
        return h;
    }
    static const char *by_name[] = {"libpython3.13.so.1.0", "libpython3.12.so.1.0",
                                    "libpython3.11.so.1.0", "libpython3.10.so.1.0",
                                    "libpython3.9.so.1.0"};
    const char *candidates[1 + sizeof by_name / sizeof *by_name];
    size_t k = 0;
    candidates[k++] = LIBPYTHON_BUILD;
    for (size_t i = 0; i < sizeof by_name / sizeof *by_name; i++) candidates[k++] = by_name[i];
    for (size_t i = 0; i < k; i++) {
        void *h = dlopen(candidates[i], RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
        if (h) {
            snprintf(used, n, "%s", candidates[i]);
            return h;
        }
    }
    snprintf(load_error, sizeof load_error,
             "the host has no Python, and no " RANGE " shared library was found (tried %s, then "
             "libpython3.13.so.1.0 ... libpython3.9.so.1.0 on the library search path); set "
             "AUVFMU_LIBPYTHON to the path of one (and AUVFMU_PYTHONHOME to its prefix)",
             LIBPYTHON_BUILD);
    return NULL;
}

/* libpython in the process and the home to start it with ("" for a running
 * interpreter); 0 on success, else load_error is set */
static int ensure_libpython(char *home, size_t n)
{
    char version[64], mapped[PATH_MAX] = "", used[PATH_MAX] = "";
    home[0] = '\0';
    version_fn get_version = (version_fn)dlsym(RTLD_DEFAULT, "Py_GetVersion");
    if (!get_version && dl_iterate_phdr(find_mapped, mapped) && mapped[0]) {
        /* the host loaded libpython privately: make that same library global */
        if (dlopen(mapped, RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD | RTLD_NODELETE))
            get_version = (version_fn)dlsym(RTLD_DEFAULT, "Py_GetVersion");
    }
    if (get_version) {                       /* a process with Python: its interpreter */
        version_number(get_version(), version, sizeof version);
        if (!supported(minor_of(version))) {
            snprintf(load_error, sizeof load_error,
                     "this FMU runs in " RANGE ", but the host process runs CPython %s; use a "
                     "host with CPython 3.%d to 3.%d", version, PY_MINOR_MIN, PY_MINOR_MAX);
            return -1;
        }
        return 0;
    }
    void *h = open_libpython(used, sizeof used);
    if (!h) return -1;
    get_version = (version_fn)dlsym(h, "Py_GetVersion");
    if (!get_version) {
        snprintf(load_error, sizeof load_error, "%s is not a CPython library (no Py_GetVersion); "
                 "set AUVFMU_LIBPYTHON to a " RANGE " library", used);
        return -1;
    }
    version_number(get_version(), version, sizeof version);
    int minor = minor_of(version);
    if (!supported(minor)) {
        snprintf(load_error, sizeof load_error, "%s is CPython %s; this FMU runs in " RANGE
                 " (set AUVFMU_LIBPYTHON to one)", used, version);
        return -1;
    }
    const char *env = getenv("AUVFMU_PYTHONHOME");
    if (env && *env) {
        snprintf(home, n, "%s", env);
    } else if (strcmp(used, LIBPYTHON_BUILD) == 0 && has_stdlib(PYTHONHOME_BUILD, minor)) {
        snprintf(home, n, "%s", PYTHONHOME_BUILD);
    } else {
        derive_home((void *)get_version, minor, home, n);
        if (!home[0]) {
            snprintf(load_error, sizeof load_error,
                     "found %s (CPython %s) but not its standard library (lib/python3.%d/os.py "
                     "under its prefix); set AUVFMU_PYTHONHOME to that prefix", used, version,
                     minor);
            return -1;
        }
    }
    return 0;
}

/* this binary's own bridge, loaded by path next to it, RTLD_LOCAL */
static const Bridge *open_bridge(void)
{
    Dl_info info;
    if (!dladdr((void *)&open_bridge, &info) || !info.dli_fname) {
        snprintf(load_error, sizeof load_error, "cannot locate this FMU's binary folder");
        return NULL;
    }
    char dir[PATH_MAX];
    snprintf(dir, sizeof dir, "%s", info.dli_fname);
    char *slash = strrchr(dir, '/');
    if (slash) *slash = '\0'; else snprintf(dir, sizeof dir, ".");
    char path[PATH_MAX + 64];
    snprintf(path, sizeof path, "%s/%s", dir, BRIDGE_FILE);
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
        snprintf(load_error, sizeof load_error, "cannot load the Python bridge %s: %s", path,
                 dlerror());
        return NULL;
    }
    bridge_entry_fn entry = (bridge_entry_fn)dlsym(h, STR(BRIDGE_SYMBOL));
    const Bridge *b = entry ? entry() : NULL;
    if (!b || b->abi_version != BRIDGE_ABI_VERSION) {
        snprintf(load_error, sizeof load_error, "%s is not the bridge of this build (entry %s, "
                 "ABI version %d)", path, STR(BRIDGE_SYMBOL), BRIDGE_ABI_VERSION);
        dlclose(h);
        return NULL;
    }
    bridge_handle = h;
    return b;
}

HIDDEN const Bridge *runtime_bridge(char *err, size_t errlen)
{
    const Bridge *b = __atomic_load_n(&bridge, __ATOMIC_ACQUIRE);
    if (b) return b;
    /* Loading and starting take this binary's lock, then the process-wide one;
     * neither is ever held while waiting for the GIL (a host thread holding
     * the GIL may be waiting for them), so the helpers are made after both
     * are released, under the GIL, which makes them once. */
    pthread_mutex_lock(&load_lock);
    if (!opened && !load_error[0]) {
        auvfmu_process_lock_v1();
        char home[PATH_MAX];
        const Bridge *nb = NULL;
        if (ensure_libpython(home, sizeof home) == 0 && (nb = open_bridge()) != NULL) {
            char why[800];
            if (nb->start(home, why, sizeof why) == 0)
                opened = nb;
            else
                snprintf(load_error, sizeof load_error, "%s", why);
        }
        auvfmu_process_unlock_v1();
    }
    b = opened;
    if (!b) snprintf(err, errlen, "%s", load_error);
    pthread_mutex_unlock(&load_lock);
    if (!b) return NULL;
    if (b->init(err, errlen) != 0) return NULL;
    __atomic_store_n(&bridge, b, __ATOMIC_RELEASE);
    return b;
}

HIDDEN void runtime_instance_created(void) { __atomic_add_fetch(&live_instances, 1, __ATOMIC_ACQ_REL); }

HIDDEN void runtime_instance_freed(void) { __atomic_sub_fetch(&live_instances, 1, __ATOMIC_ACQ_REL); }

/* Unloading this binary unloads its bridge too, unless an instance is still
 * alive (a host that unloads a library with live instances keeps the bridge:
 * they may still be freed). At process exit the loader keeps every library
 * mapped, so this dlclose unloads nothing then. */
__attribute__((destructor)) static void runtime_unload(void)
{
    if (bridge_handle && __atomic_load_n(&live_instances, __ATOMIC_ACQUIRE) == 0) {
        __atomic_store_n(&bridge, NULL, __ATOMIC_RELEASE);
        opened = NULL;
        dlclose(bridge_handle);
        bridge_handle = NULL;
    }
}
