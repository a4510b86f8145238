/*
 * FMU states of the project's FMI layers, written once for FMI 2.0 and FMI 3.0
 * (fmi2_layer.c, fmi3_layer.c): get, set, free, serialise and deserialise, in the blob
 * format of state_blob.h. The layers' exported functions check the instance and the
 * calling state (their ENTER), then call these; each returns 0 (the layer returns OK)
 * or -1 (the reason is logged, the layer returns Error), and leaves everything as it
 * was on -1 (all or nothing).
 *
 * Header-only (static functions), included by each layer after it has defined
 *   Instance     with the fields n, values, state, inputs_dirty, params_dirty,
 *                stop_defined, time, start_time, stop_time, slave, bridge and states
 *                (void *, the instance's live FMU states: NULL at instantiation);
 *   the String-parameter helpers (fmu_strings.h: the Python part of a state holds the
 *                strings, the layer's copies are taken again after a set state);
 *   LOG_ERROR(c, ...), FMU_GUID, ANY_STATE, STATE_MAGIC, and
 *   GUID_NAME    what FMU_GUID is called in messages ("GUID", "instantiation token"),
 *   STATE_ARG    and the FMU-state argument ("FMUstate", "FMUState").
 * An FMU state (fmi2FMUstate, fmi3FMUState: a void pointer) is a State.
 */
#ifndef AUVFMU_FMU_STATES_H
#define AUVFMU_FMU_STATES_H

#include <stdlib.h>
#include <string.h>

#include "bridge.h"
#include "state_blob.h"

typedef struct State {           /* an FMU state: magic + a serialised blob */
    unsigned magic;
    size_t size;
    char *blob;
    Instance *owner;            /* the instance that made it, which frees it at the latest */
    struct State *prev, *next;  /* in owner->states, the owner's live states */
} State;

/* FreeInstance frees everything the FMU allocated (FMI 2.0 section 2.1.5; FMI 3.0 likewise),
 * the FMU states the host did not free included: each instance keeps its live states in a
 * list (c->states), and states_release frees them all. A state is used and freed through
 * its owner (FMI: an FMU state belongs to the instance that made it). */
static void state_link(Instance *c, State *st)
{
    st->owner = c;
    st->prev = NULL;
    st->next = (State *)c->states;
    if (st->next) st->next->prev = st;
    c->states = st;
}

static void state_unlink(State *st)
{
    if (st->prev) st->prev->next = st->next;
    else if (st->owner) st->owner->states = st->next;
    if (st->next) st->next->prev = st->prev;
    st->prev = st->next = NULL;
    st->owner = NULL;
}

static void state_destroy(State *st)
{
    state_unlink(st);
    st->magic = 0;
    free(st->blob);
    free(st);
}

static void states_release(Instance *c)
{
    while (c->states) state_destroy((State *)c->states);
}

static State *checked_state(Instance *c, const char *fn, void *s)
{
    State *st = (State *)s;
    if (!st || st->magic != STATE_MAGIC) {
        LOG_ERROR(c, "%s: not an FMU state of this FMU (NULL or freed)", fn);
        return NULL;
    }
    return st;
}

static const BlobHeader *checked_blob(Instance *c, const char *fn, const char *blob, size_t size)
{
    char why[256];
    const BlobHeader *h = blob_header(blob, size, FMU_GUID, GUID_NAME, c->n, ANY_STATE, why,
                                      sizeof why);
    if (!h) LOG_ERROR(c, "%s: %s", fn, why);
    return h;
}

/* *slot: the state `old` (reused, its blob replaced) or a new one, holding `blob` of
 * `size` bytes; -1 (blob freed, *slot unchanged) when out of memory. */
static int store_blob(Instance *c, void **slot, State *old, char *blob, size_t size)
{
    State *st = old ? old : calloc(1, sizeof(State));
    if (!blob || !st) {
        free(blob);
        if (!old) free(st);
        return -1;
    }
    if (old) free(old->blob);
    else state_link(c, st);
    st->magic = STATE_MAGIC;
    st->blob = blob;
    st->size = size;
    *slot = st;
    return 0;
}

/* The state *slot to reuse: NULL if *slot is NULL; -1 if it is not a state of this FMU. */
static int reusable(Instance *c, const char *fn, void **slot, State **old)
{
    *old = NULL;
    if (*slot && !(*old = checked_state(c, fn, *slot))) return -1;
    return 0;
}

static int states_get(Instance *c, const char *fn, void **FMUstate)
{
    if (!FMUstate) {
        LOG_ERROR(c, "%s: " STATE_ARG " is NULL", fn);
        return -1;
    }
    State *old;
    if (reusable(c, fn, FMUstate, &old)) return -1;
    char *py = NULL;
    size_t py_size = 0;
    if (c->bridge->get_state(c->slave, &py, &py_size) != BRIDGE_OK) return -1;
    size_t size = sizeof(BlobHeader) + c->n * sizeof(double) + py_size;
    char *blob = calloc(1, size);
    if (blob) {
        BlobHeader *h = (BlobHeader *)blob;
        memcpy(h->magic, BLOB_MAGIC, sizeof BLOB_MAGIC);
        h->version = BLOB_VERSION;
        snprintf(h->guid, sizeof h->guid, "%s", FMU_GUID);
        h->n = c->n;
        h->state = c->state;
        h->inputs_dirty = c->inputs_dirty;
        h->params_dirty = c->params_dirty;
        h->stop_defined = c->stop_defined;
        h->time = c->time;
        h->start_time = c->start_time;
        h->stop_time = c->stop_time;
        h->py_size = py_size;
        memcpy(blob + sizeof(BlobHeader), c->values, c->n * sizeof(double));
        memcpy(blob + sizeof(BlobHeader) + c->n * sizeof(double), py, py_size);
    }
    free(py);
    if (store_blob(c, FMUstate, old, blob, size)) {
        LOG_ERROR(c, "%s: out of memory", fn);
        return -1;
    }
    return 0;
}

static int states_set(Instance *c, const char *fn, void *FMUstate)
{
    State *st = checked_state(c, fn, FMUstate);
    if (!st) return -1;
    const BlobHeader *h = checked_blob(c, fn, st->blob, st->size);
    if (!h) return -1;
    double *saved = malloc(c->n * sizeof(double));
    if (!saved) return -1;
    memcpy(saved, c->values, c->n * sizeof(double));
    memcpy(c->values, st->blob + sizeof(BlobHeader), c->n * sizeof(double));
    const char *py = st->blob + sizeof(BlobHeader) + c->n * sizeof(double);
    if (c->bridge->set_state(c->slave, py, (size_t)h->py_size) != BRIDGE_OK) {
        memcpy(c->values, saved, c->n * sizeof(double));   /* all or nothing */
        free(saved);
        return -1;
    }
    free(saved);
    if (strings_sync(c)) return -1;   /* the String parameters the slave now holds */
    c->state = h->state;
    c->inputs_dirty = h->inputs_dirty;
    c->params_dirty = h->params_dirty;
    c->stop_defined = h->stop_defined;
    c->time = h->time;
    c->start_time = h->start_time;
    c->stop_time = h->stop_time;
    return 0;
}

static int states_free(Instance *c, const char *fn, void **FMUstate)
{
    if (!FMUstate) {
        LOG_ERROR(c, "%s: " STATE_ARG " is NULL", fn);
        return -1;
    }
    if (!*FMUstate) return 0;
    State *st = checked_state(c, fn, *FMUstate);
    if (!st) return -1;
    state_destroy(st);
    *FMUstate = NULL;
    return 0;
}

static int states_size(Instance *c, const char *fn, void *FMUstate, size_t *size)
{
    State *st = checked_state(c, fn, FMUstate);
    if (!st) return -1;
    if (!size) {
        LOG_ERROR(c, "%s: size is NULL", fn);
        return -1;
    }
    *size = st->size;
    return 0;
}

static int states_serialize(Instance *c, const char *fn, void *FMUstate, void *buffer, size_t size)
{
    State *st = checked_state(c, fn, FMUstate);
    if (!st) return -1;
    if (!buffer || size != st->size) {
        LOG_ERROR(c, "%s: buffer NULL or size %zu differs from %zu", fn, size, st->size);
        return -1;
    }
    memcpy(buffer, st->blob, size);
    return 0;
}

static int states_deserialize(Instance *c, const char *fn, const void *buffer, size_t size,
                              void **FMUstate)
{
    if (!buffer || !FMUstate) {
        LOG_ERROR(c, "%s: serializedState or " STATE_ARG " is NULL", fn);
        return -1;
    }
    if (!checked_blob(c, fn, (const char *)buffer, size)) return -1;
    State *old;
    if (reusable(c, fn, FMUstate, &old)) return -1;
    char *blob = malloc(size);
    if (blob) memcpy(blob, buffer, size);
    return store_blob(c, FMUstate, old, blob, size);
}

#endif
