/* The controller model behind plain functions: the model API of fmu/common/model_api.h
 * (model_start, model_advance: every sample due in [t, t + h)), the same functions the FMU
 * calls, without the FMI layer. */
#include <stdlib.h>

#include "model_api.h"
#include "np_vars.h"

typedef struct NpController {
    Vars v;
    ModelState s;
} NpController;

void *np_controller_new(void) {
    NpController *c = calloc(1, sizeof *c);
    if (c) vars_set_defaults(&c->v);
    return c;
}

void np_controller_free(void *c) { free(c); }

int np_controller_set(void *c, const char *name, double value) {
    return np_vars_set(&((NpController *)c)->v, name, value);
}

const double *np_controller_real(void *c, const char *name) {
    return np_vars_real(&((NpController *)c)->v, name);
}

int np_controller_init(void *ptr, double t0, char *msg, size_t len) {
    NpController *c = ptr;
    return model_start(&c->s, &c->v, t0, msg, len) == MODEL_ERROR;
}

int np_controller_step(void *ptr, double y, double x1d, double dx1d, double t, double h,
                       char *msg, size_t len) {
    NpController *c = ptr;
    c->v.angle_meas = y;
    c->v.angle_ref = x1d;
    c->v.angle_ref_der = dx1d;
    return model_advance(&c->s, &c->v, t, h, msg, len) == MODEL_ERROR;
}
