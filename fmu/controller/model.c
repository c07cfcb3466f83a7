/* Controller model: a sampled controller.  model_step(t, h) executes every sample due in
 * [t, t + h) and holds the outputs in between, so any communication step may be used.  The
 * model API of fmu/common/model_api.h, without FMI. */
#include <math.h>
#include <stdio.h>

#include "model_api.h"

int model_check(const Vars *v, char *msg, size_t len) {
    return controller_check_params(v, msg, len);
}

static void set_outputs(const ModelState *s, Vars *v) {
    const ControllerOutputs *o = &s->c.out;
    v->pump_speed_cmd = o->pump_speed_cmd;
    v->x2_hat = o->x2_hat;
    v->x3_hat = o->x3_hat;
    v->xe1_hat = o->xe1_hat;
    v->xe2_hat = o->xe2_hat;
    v->e1 = o->e1;
}

/* The forward-Euler observer step on the steepest part of the nominal friction curve,
 * slope (B + A_f/v_s)/J at x2 = 0: beyond 2 the observer chatters near zero velocity. */
static ModelStatus warn_friction_stiffness(const Vars *v, char *msg, size_t len) {
    if (v->mode == 3) return MODEL_OK;
    double dt = v->Ts / v->observer_substeps;
    double slope = (v->nom_B + v->nom_A_f / v->v_s) / v->nom_J_A;
    if (dt * slope < 2.0) return MODEL_OK;
    snprintf(msg, len, "The observers' forward-Euler step is unstable on the nominal friction "
             "near zero velocity: Ts/observer_substeps*(nom_B + nom_A_f/v_s)/nom_J_A = %.3g >= "
             "2; expect chatter of x2_hat, x3_hat and the command while the actuator is slow "
             "(observer_substeps >= %d avoids it).", dt * slope,
             (int)ceil(v->Ts * slope / 2.0 + 1e-9));
    return MODEL_WARNING;
}

ModelStatus model_init(ModelState *s, Vars *v, double t0, char *msg, size_t len) {
    ModelStatus st = warn_friction_stiffness(v, msg, len);
    controller_reset(&s->c);
    s->t0 = t0;
    set_outputs(s, v);
    return st;
}

ModelStatus model_step(ModelState *s, Vars *v, double t, double h, char *msg, size_t len) {
    /* every sample costs ~0.1 us: a step of more than 1e7 samples would hold the importer for
     * seconds to days, so it is refused (a master wanting it can split the step) */
    if (h > 1e7 * v->Ts) {
        snprintf(msg, len, "communicationStepSize = %.16g would need %.3g samples of Ts = %.16g; "
                 "expected at most 1e7 samples per step.", h, h / v->Ts, v->Ts);
        return MODEL_ERROR;
    }
    /* A sample within the core's tolerance for a master's rounded time (1e-9*max(1, |t|)) of
     * t_end belongs to the next step; 1e-9*Ts alone is below the rounding of t = t0 + k*h
     * beyond t ~ 1e4 s and of an accumulated t += h after a few seconds. */
    const double t_end = t + h;
    const double slack = fmin(1e-9 * fmax(1.0, fabs(t_end)), 1e-3 * v->Ts);
    for (;;) {
        double t_sample = s->t0 + (double)s->c.n_samples * v->Ts;
        if (!(t_sample < t_end - slack)) break;
        char why[512];
        ControllerStatus st = controller_sample(&s->c, v, v->angle_meas, v->angle_ref,
                                                v->angle_ref_der, why, sizeof why);
        if (st != CONTROLLER_OK) {
            snprintf(msg, len, "Sample at t = %.16g: %s", t_sample, why);
            return MODEL_ERROR;
        }
    }
    set_outputs(s, v);
    return MODEL_OK;
}
