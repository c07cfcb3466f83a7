/* Name-based access to one model's Vars for the native loop (bench/native_loop.c).  Included
 * by each per-model wrapper, which is compiled with that model's folder on the include path,
 * so VAR_TABLE, Vars and the value types are that model's (fmu/<model>/variables.def). */
#ifndef VSPHS_NP_VARS_H
#define VSPHS_NP_VARS_H

#include <string.h>

#include "vartable.h"

/* Sets the parameter or input `name` to `value` (Integer and Boolean: rounded toward zero).
 * Returns 0, or 1 if the model has no such variable. */
static int np_vars_set(Vars *v, const char *name, double value) {
    for (int i = 0; i < N_VARS; i++) {
        const VarInfo *x = &VAR_TABLE[i];
        if (strcmp(x->name, name) != 0) continue;
        char *p = (char *)v + x->offset;
        if (x->type == VT_Real)
            *(double *)p = value;
        else
            *(int *)p = (int)value;
        return 0;
    }
    return 1;
}

/* The address of the Real variable `name` inside v, NULL if there is none. */
static const double *np_vars_real(const Vars *v, const char *name) {
    for (int i = 0; i < N_VARS; i++) {
        const VarInfo *x = &VAR_TABLE[i];
        if (x->type == VT_Real && strcmp(x->name, name) == 0)
            return (const double *)((const char *)v + x->offset);
    }
    return NULL;
}

#endif
