/* The controller model (every fmu/controller source but model.c) behind plain functions, doing
 * what the controller FMU's model.c does at fmi2ExitInitializationMode and fmi2DoStep (every sample due
 * in [t, t + h)), without the FMI layer. */
#include <stdlib.h>

#include "controller.h"
#include "np_vars.h"

typedef struct NpController {
    Vars v;
    ControllerState s;
    double t0; /* time of the first sample */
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

static void set_outputs(NpController *c) {
    const ControllerOutputs *o = &c->s.out;
    c->v.pump_speed_cmd = o->pump_speed_cmd;
    c->v.x2_hat = o->x2_hat;
    c->v.x3_hat = o->x3_hat;
    c->v.xe1_hat = o->xe1_hat;
    c->v.xe2_hat = o->xe2_hat;
    c->v.e1 = o->e1;
}

int np_controller_init(void *ptr, double t0, char *msg, size_t len) {
    NpController *c = ptr;
    if (vars_check_range(&c->v, VARS_PARAMETERS, msg, len) || controller_check_params(&c->v, msg, len)) return 1;
    controller_reset(&c->s);
    c->t0 = t0;
    set_outputs(c);
    return 0;
}

int np_controller_step(void *ptr, double y, double x1d, double dx1d, double t, double h,
                       char *msg, size_t len) {
    NpController *c = ptr;
    c->v.angle_meas = y;
    c->v.angle_ref = x1d;
    c->v.angle_ref_der = dx1d;
    const double t_end = t + h, slack = 1e-9 * c->v.Ts;
    while (c->t0 + (double)c->s.n_samples * c->v.Ts < t_end - slack) {
        if (controller_sample(&c->s, &c->v, y, x1d, dx1d, msg, len) != CONTROLLER_OK) return 1;
    }
    set_outputs(c);
    return 0;
}
