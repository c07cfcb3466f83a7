/* Reference model: the outputs are the trajectory and its derivatives at the current time.  The
 * model API of fmu/common/model_api.h, without FMI. */
#include "model_api.h"
#include "trajectory.h"

int model_check(const Vars *v, char *msg, size_t len) {
    (void)v, (void)msg, (void)len; /* no rules between parameters beyond their declared ranges */
    return 0;
}

static void set_outputs(Vars *v, double t) {
    double x[3];
    trajectory_eval(v, t, x);
    v->angle_ref = x[0];
    v->angle_ref_der = x[1];
    v->angle_ref_der2 = x[2];
}

ModelStatus model_init(ModelState *s, Vars *v, double t0, char *msg, size_t len) {
    (void)s, (void)msg, (void)len;
    set_outputs(v, t0);
    return MODEL_OK;
}

ModelStatus model_step(ModelState *s, Vars *v, double t, double h, char *msg, size_t len) {
    (void)s, (void)msg, (void)len;
    set_outputs(v, t + h);
    return MODEL_OK;
}
