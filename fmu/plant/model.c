/* Plant FMU: SPEC section 1, integrated over each communication step by hydraulics.c. */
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
    set_outputs(m);
    return fmi2OK;
}

fmi2Status model_do_step(ModelInstance *m, double h) {
    char msg[512];
    if (plant_advance(&m->v, m->s.x, h, &m->s.integ, msg, sizeof msg)) {
        core_log(m, LOG_ERROR, "fmi2DoStep from t = %.16g over h = %.16g: %s", m->time, h, msg);
        set_outputs(m);
        return fmi2Error;
    }
    set_outputs(m);
    return fmi2OK;
}
