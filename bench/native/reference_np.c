/* The reference trajectory (fmu/reference/trajectory.c) behind plain functions, doing what the
 * reference FMU's model.c does at fmi2ExitInitializationMode and fmi2DoStep. */
#include <stdlib.h>

#include "np_vars.h"
#include "trajectory.h"

typedef struct NpReference {
    Vars v;
} NpReference;

void *np_reference_new(void) {
    NpReference *r = calloc(1, sizeof *r);
    if (r) vars_set_defaults(&r->v);
    return r;
}

void np_reference_free(void *r) { free(r); }

int np_reference_set(void *r, const char *name, double value) {
    return np_vars_set(&((NpReference *)r)->v, name, value);
}

const double *np_reference_real(void *r, const char *name) {
    return np_vars_real(&((NpReference *)r)->v, name);
}

static void set_outputs(NpReference *r, double t) {
    double x[3];
    trajectory_eval(&r->v, t, x);
    r->v.angle_ref = x[0];
    r->v.angle_ref_der = x[1];
    r->v.angle_ref_der2 = x[2];
}

int np_reference_init(void *ptr, double t0, char *msg, size_t len) {
    NpReference *r = ptr;
    if (vars_check_range(&r->v, VARS_PARAMETERS, msg, len)) return 1;
    set_outputs(r, t0);
    return 0;
}

void np_reference_step(void *ptr, double t, double h) { set_outputs(ptr, t + h); }
