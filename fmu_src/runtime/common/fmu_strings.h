/*
 * String parameters of the project's FMI layers, written once for FMI 2.0 and FMI 3.0
 * (fmi2_layer.c, fmi3_layer.c). The Python slave holds each String parameter's value
 * (a variable of type 's' in the table; its slot in the value buffer is unused); the
 * layer keeps its own copy of every one in Instance.strings (n pointers, NULL for the
 * other variables), which fmi2GetString / fmi3GetString return: the copies are owned
 * by the instance and stay valid until that variable is set again, fmi2Reset /
 * fmi3Reset, a set FMU state or the instance's free, whichever comes first.
 * fmiXSetString copies the host's string (the host may free it on return) and gives
 * it to the slave; after instantiation, reset and a set FMU state the copies are
 * taken from the slave again (the FMU state carries the strings in its Python part).
 *
 * Header-only (static functions), included by each layer after it has defined
 *   Instance     with the fields n, table, strings, slave and bridge, and LOG_ERROR(c, ...).
 */
#ifndef AUVFMU_FMU_STRINGS_H
#define AUVFMU_FMU_STRINGS_H

#include <stdlib.h>
#include <string.h>

#include "bridge.h"

/* The copies from the slave's values; -1 (the reason logged) on failure. */
static int strings_sync(Instance *c)
{
    for (size_t vr = 0; vr < c->n; vr++) {
        if (c->table[3 * vr] != 's') continue;
        char *v = NULL;
        if (c->bridge->get_string(c->slave, vr, &v) != BRIDGE_OK) {
            LOG_ERROR(c, "String parameter %zu: its value could not be read", vr);
            return -1;
        }
        free(c->strings[vr]);
        c->strings[vr] = v;
    }
    return 0;
}

/* Allocate the copies and fill them (after the slave is created). */
static int strings_init(Instance *c)
{
    c->strings = calloc(c->n ? c->n : 1, sizeof(char *));
    if (!c->strings) return -1;
    return strings_sync(c);
}

static void strings_free(Instance *c)
{
    if (!c->strings) return;
    for (size_t vr = 0; vr < c->n; vr++) free(c->strings[vr]);
    free(c->strings);
    c->strings = NULL;
}

/* Set String parameter vr (checked by the caller) to a copy of value. */
static int strings_set(Instance *c, const char *fn, size_t vr, const char *value)
{
    char *copy = strdup(value);
    if (!copy) {
        LOG_ERROR(c, "%s: out of memory", fn);
        return -1;
    }
    if (c->bridge->set_string(c->slave, vr, value) != BRIDGE_OK) {
        free(copy);
        return -1;
    }
    free(c->strings[vr]);
    c->strings[vr] = copy;
    return 0;
}

/* A variable's value (for messages): never NULL. */
static const char *string_of(Instance *c, size_t vr)
{
    return (c->strings && c->strings[vr]) ? c->strings[vr] : "";
}

#endif
