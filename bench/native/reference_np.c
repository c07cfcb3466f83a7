/* The reference trajectory behind plain functions: the model API of fmu/common/model_api.h,
 * the same functions the FMU calls, without the FMI layer. */
#include <stdlib.h>

#include "model_api.h"
#include "np_vars.h"

typedef struct NpReference {
    Vars v;
    ModelState s;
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

int np_reference_init(void *ptr, double t0, char *msg, size_t len) {
    NpReference *r = ptr;
    return model_start(&r->s, &r->v, t0, msg, len) == MODEL_ERROR;
}

void np_reference_step(void *ptr, double t, double h) {
    NpReference *r = ptr;
    char msg[8];
    model_advance(&r->s, &r->v, t, h, msg, sizeof msg);
}
