/* Plant FMU: docs/model.md, integrated over each communication step by hydraulics.c. */
#include <math.h>
#include <string.h>

#include "core.h"

fmi2Status model_check(ModelInstance *m) {
    char msg[512];
    if (plant_check_params(&m->v, msg, sizeof msg)) {
        core_log(m, LOG_ERROR, "%s", msg);
        return fmi2Error;
    }
    return fmi2OK;
}

static void set_outputs(ModelInstance *m) {
    plant_outputs(&m->v, m->s.x);
    m->v.integrator_steps = (int)fmin(m->s.integ.n_steps, 2147483647.0);
}

fmi2Status model_initialize(ModelInstance *m) {
    plant_initial_state(&m->v, m->s.x);
    memset(&m->s.integ, 0, sizeof m->s.integ);
    m->s.clipping = 0;
    set_outputs(m);
    return fmi2OK;
}

/* docs/model.md clips the command to [-w_max, w_max]; the first step of each stretch of
 * clipping says so with a warning. */
static fmi2Status check_clipping(ModelInstance *m) {
    const double u = m->v.pump_speed_cmd;
    const int clipping = fabs(u) > m->v.w_max;
    const int starts = clipping && !m->s.clipping;
    m->s.clipping = clipping;
    if (!starts) return fmi2OK;
    core_log(m, LOG_WARNING, "t = %.16g: pump_speed_cmd = %.16g exceeds w_max = %.16g; the pump "
             "runs at %.16g rad/s while it does (sat(u, w_max), docs/model.md).", m->time, u,
             m->v.w_max, copysign(m->v.w_max, u));
    return fmi2Warning;
}

fmi2Status model_do_step(ModelInstance *m, double h) {
    char msg[512];
    fmi2Status st = check_clipping(m);
    if (plant_advance(&m->v, m->s.x, h, &m->s.integ, msg, sizeof msg)) {
        core_log(m, LOG_ERROR, "fmi2DoStep from t = %.16g over h = %.16g: %s", m->time, h, msg);
        set_outputs(m);
        return fmi2Error;
    }
    set_outputs(m);
    return st;
}
