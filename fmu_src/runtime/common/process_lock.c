/*
 * The process-wide lock of the project's FMI layer: libauvfmu_process_lock.so.1.
 *
 * Every FMU binary of the project (any model, any build, any number of
 * extracted copies) links this library by its SONAME. The dynamic loader
 * keeps one object per SONAME in a process: the first FMU binary loaded maps
 * it, and every later one binds to that same object instead of its own copy.
 * So the mutex below is one mutex per process, shared by all copies of the
 * FMI layer, and it serialises what must happen once per process:
 * finding or loading libpython and starting CPython. Loading is itself
 * serialised by the loader, so two threads loading their first FMUs at once
 * still end up with one object.
 *
 * The library is linked with -z nodelete: unloading an FMU never unloads it,
 * so the lock outlives every FMU binary. Its interface never changes; a change
 * would get a new SONAME (libauvfmu_process_lock.so.2) and new function names.
 */
#include <pthread.h>

#define EXPORT __attribute__((visibility("default")))

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;

EXPORT void auvfmu_process_lock_v1(void)
{
    pthread_mutex_lock(&lock);
}

EXPORT void auvfmu_process_unlock_v1(void)
{
    pthread_mutex_unlock(&lock);
}
