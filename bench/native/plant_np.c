/* The plant model behind plain functions: the model API of fmu/common/model_api.h (model_start,
 * model_advance), the same functions the FMU calls, without the FMI layer. */
#include <stdlib.h>

#include "model_api.h"
#include "np_vars.h"

typedef struct NpPlant {
    Vars v;
    ModelState s;
    double t; /* time of the last communication point */
} NpPlant;

void *np_plant_new(void) {
    NpPlant *p = calloc(1, sizeof *p);
    if (p) vars_set_defaults(&p->v);
    return p;
}

void np_plant_free(void *p) { free(p); }

int np_plant_set(void *p, const char *name, double value) {
    return np_vars_set(&((NpPlant *)p)->v, name, value);
}

const double *np_plant_real(void *p, const char *name) {
    return np_vars_real(&((NpPlant *)p)->v, name);
}

int np_plant_init(void *ptr, char *msg, size_t len) {
    NpPlant *p = ptr;
    p->t = 0.0;
    return model_start(&p->s, &p->v, p->t, msg, len) == MODEL_ERROR;
}

int np_plant_step(void *ptr, double pump_speed_cmd, double h, char *msg, size_t len) {
    NpPlant *p = ptr;
    p->v.pump_speed_cmd = pump_speed_cmd;
    int rc = model_advance(&p->s, &p->v, p->t, h, msg, len) == MODEL_ERROR;
    p->t += h;
    return rc;
}

long np_plant_internal_steps(void *p) { return (long)((NpPlant *)p)->s.integ.n_steps; }
