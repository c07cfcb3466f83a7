/* Plant model: docs/model.md, integrated over each communication step by hydraulics.c.  The
 * model API of fmu/common/model_api.h, without FMI. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_api.h"

int model_check(const Vars *v, char *msg, size_t len) {
    return plant_check_params(v, msg, len);
}

static void set_outputs(const ModelState *s, Vars *v) {
    plant_outputs(v, s->x);
    v->integrator_steps = (int)fmin(s->integ.n_steps, 2147483647.0);
}

ModelStatus model_init(ModelState *s, Vars *v, double t0, char *msg, size_t len) {
    (void)t0; /* autonomous */
    (void)msg, (void)len;
    plant_initial_state(v, s->x);
    memset(&s->integ, 0, sizeof s->integ);
    s->clipping = 0;
    set_outputs(s, v);
    return MODEL_OK;
}

/* docs/model.md clips the command to [-w_max, w_max]; the first step of each stretch of
 * clipping says so with a warning. */
static ModelStatus check_clipping(ModelState *s, const Vars *v, double t, char *msg, size_t len) {
    const double u = v->pump_speed_cmd;
    const int clipping = fabs(u) > v->w_max;
    const int starts = clipping && !s->clipping;
    s->clipping = clipping;
    if (!starts) return MODEL_OK;
    snprintf(msg, len, "t = %.16g: pump_speed_cmd = %.16g exceeds w_max = %.16g; the pump runs at "
             "%.16g rad/s while it does (sat(u, w_max), docs/model.md).", t, u, v->w_max,
             copysign(v->w_max, u));
    return MODEL_WARNING;
}

ModelStatus model_step(ModelState *s, Vars *v, double t, double h, char *msg, size_t len) {
    char why[768];
    ModelStatus st = check_clipping(s, v, t, msg, len);
    if (plant_advance(v, s->x, h, &s->integ, why, sizeof why)) {
        snprintf(msg, len, "step from t = %.16g over h = %.16g: %s", t, h, why);
        set_outputs(s, v);
        return MODEL_ERROR;
    }
    set_outputs(s, v);
    return st;
}
