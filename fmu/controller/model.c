/* Controller FMU: a sampled controller.  fmi2DoStep(t, h) executes every sample due in
 * [t, t + h) and holds the outputs in between, so any communication step may be used. */
#include <math.h>

#include "core.h"

fmi2Status model_check(ModelInstance *m) {
    char msg[512];
    if (controller_check_params(&m->v, msg, sizeof msg)) {
        core_log(m, LOG_ERROR, "%s", msg);
        return fmi2Error;
    }
    return fmi2OK;
}

static void set_outputs(ModelInstance *m) {
    const ControllerOutputs *o = &m->s.c.out;
    m->v.pump_speed_cmd = o->pump_speed_cmd;
    m->v.x2_hat = o->x2_hat;
    m->v.x3_hat = o->x3_hat;
    m->v.xe1_hat = o->xe1_hat;
    m->v.xe2_hat = o->xe2_hat;
    m->v.e1 = o->e1;
}

/* The forward-Euler observer step (discretization 1 or 2) on the steepest part of the nominal
 * friction curve, slope (B + A_f/v_s)/J at x2 = 0: beyond 2 the observer chatters near zero
 * velocity.  The linearly implicit step (3) is stable there: no warning. */
static fmi2Status warn_friction_stiffness(ModelInstance *m) {
    const Vars *v = &m->v;
    if (v->mode == 3 || v->discretization == DISC_IMPLICIT) return fmi2OK;
    double dt = v->Ts / v->observer_substeps;
    double slope = (v->nom_B + v->nom_A_f / v->v_s) / v->nom_J_A;
    if (dt * slope < 2.0) return fmi2OK;
    core_log(m, LOG_WARNING, "The observers' forward-Euler step is unstable on the nominal "
             "friction near zero velocity: Ts/observer_substeps*(nom_B + nom_A_f/v_s)/nom_J_A "
             "= %.3g >= 2; expect chatter of x2_hat, x3_hat and the command while the "
             "actuator is slow (discretization = 3, or 2 with observer_substeps >= %d, avoids it).", dt * slope,
             (int)ceil(v->Ts * slope / 2.0 + 1e-9));
    return fmi2Warning;
}

fmi2Status model_initialize(ModelInstance *m) {
    fmi2Status st = warn_friction_stiffness(m);
    controller_reset(&m->s.c);
    m->s.t0 = m->time;
    set_outputs(m);
    return st;
}

fmi2Status model_do_step(ModelInstance *m, double h) {
    /* every sample costs ~0.1 us: a step of more than 1e7 samples would hold the importer for
     * seconds to days, so it is refused (a master wanting it can split the step) */
    if (h > 1e7 * m->v.Ts) {
        core_log(m, LOG_ERROR, "fmi2DoStep: communicationStepSize = %.16g would need %.3g samples "
                 "of Ts = %.16g; expected at most 1e7 samples per step.", h, h / m->v.Ts, m->v.Ts);
        return fmi2Error;
    }
    /* A sample within the core's tolerance for a master's rounded time (1e-9*max(1, |t|), see
     * fmi2DoStep) of t_end belongs to the next step; 1e-9*Ts alone is below the rounding of
     * t = t0 + k*h beyond t ~ 1e4 s and of an accumulated t += h after a few seconds. */
    const double t_end = m->time + h;
    const double slack = fmin(1e-9 * fmax(1.0, fabs(t_end)), 1e-3 * m->v.Ts);
    for (;;) {
        double t_sample = m->s.t0 + (double)m->s.c.n_samples * m->v.Ts;
        if (!(t_sample < t_end - slack)) break;
        char msg[512];
        ControllerStatus st = controller_sample(&m->s.c, &m->v, m->v.angle_meas, m->v.angle_ref,
                                                m->v.angle_ref_der, msg, sizeof msg);
        if (st != CONTROLLER_OK) {
            core_log(m, LOG_ERROR, "Sample at t = %.16g: %s", t_sample, msg);
            return fmi2Error;
        }
    }
    set_outputs(m);
    return fmi2OK;
}
