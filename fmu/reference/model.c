/* Reference FMU: the outputs are the trajectory and its derivatives at the current time. */
#include "core.h"
#include "trajectory.h"

fmi2Status model_check(ModelInstance *m) {
    (void)m; /* no rules between parameters beyond their declared ranges */
    return fmi2OK;
}

static void set_outputs(ModelInstance *m, double t) {
    double x[3];
    trajectory_eval(&m->v, t, x);
    m->v.angle_ref = x[0];
    m->v.angle_ref_der = x[1];
    m->v.angle_ref_der2 = x[2];
}

fmi2Status model_initialize(ModelInstance *m) {
    set_outputs(m, m->time);
    return fmi2OK;
}

fmi2Status model_do_step(ModelInstance *m, double h) {
    set_outputs(m, m->time + h);
    return fmi2OK;
}
