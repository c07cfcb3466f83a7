/* Controller FMU: a sampled controller.  fmi2DoStep(t, h) executes every sample due in
 * [t, t + h) and holds the outputs in between, so any communication step may be used. */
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

fmi2Status model_initialize(ModelInstance *m) {
    controller_reset(&m->s.c);
    m->s.t0 = m->time;
    set_outputs(m);
    return fmi2OK;
}

fmi2Status model_do_step(ModelInstance *m, double h) {
    const double t_end = m->time + h, slack = 1e-9 * m->v.Ts;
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
