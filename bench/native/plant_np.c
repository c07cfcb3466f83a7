/* The plant model (fmu/plant/hydraulics.c, rosenbrock.c) behind plain functions, doing what the
 * plant FMU's model.c does at fmi2ExitInitializationMode and fmi2DoStep, without the FMI layer. */
#include <stdlib.h>
#include <string.h>

#include "hydraulics.h"
#include "np_vars.h"

typedef struct NpPlant {
    Vars v;
    double x[PLANT_NX];
    PlantIntegrator integ;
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

static void set_outputs(NpPlant *p) {
    plant_outputs(&p->v, p->x);
    p->v.integrator_steps = (int)(p->integ.n_steps < 2147483647.0 ? p->integ.n_steps : 2147483647.0);
}

int np_plant_init(void *ptr, char *msg, size_t len) {
    NpPlant *p = ptr;
    if (vars_check_range(&p->v, VARS_PARAMETERS, msg, len) || plant_check_params(&p->v, msg, len)) return 1;
    plant_initial_state(&p->v, p->x);
    memset(&p->integ, 0, sizeof p->integ);
    set_outputs(p);
    return 0;
}

int np_plant_step(void *ptr, double pump_speed_cmd, double h, char *msg, size_t len) {
    NpPlant *p = ptr;
    p->v.pump_speed_cmd = pump_speed_cmd;
    int rc = plant_advance(&p->v, p->x, h, &p->integ, msg, len);
    set_outputs(p);
    return rc;
}

long np_plant_internal_steps(void *p) { return (long)((NpPlant *)p)->integ.n_steps; }
