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

/* The local variables of me.def (derivatives, event indicators) at state x, in which w_p is the
 * pump speed acting (x[X_WP] = sat(u) for the ideal motor). */
static void set_locals(ModelInstance *m, const double x[PLANT_NX]) {
    Vars *v = &m->v;
    double dx[PLANT_NX];
    plant_rhs(v, x, dx);
    v->der_angle = dx[X_PHI];
    v->der_velocity = dx[X_W];
    v->der_p1 = dx[X_P1];
    v->der_p2 = dx[X_P2];
    v->der_motor_speed = dx[X_WP];
    v->der_pump_energy = dx[X_E];
    const double p_cv = v->p_tank - v->p_crack;
    v->z_check_1 = x[X_P1] - p_cv;
    v->z_check_2 = x[X_P2] - p_cv;
    v->z_relief_1 = v->p_relief - x[X_P1];
    v->z_relief_2 = v->p_relief - x[X_P2];
    v->z_cav_1 = x[X_P1] - v->p_cav;
    v->z_cav_2 = x[X_P2] - v->p_cav;
    v->z_stop_low = x[X_PHI] - v->phi_min;
    v->z_stop_high = v->phi_max - x[X_PHI];
}

static void set_outputs(ModelInstance *m) {
    plant_outputs(&m->v, m->s.x);
    m->v.integrator_steps = (int)fmin(m->s.integ.n_steps, 2147483647.0);
    m->v.motor_speed = m->s.x[X_WP];
    set_locals(m, m->s.x);
}

fmi2Status model_initialize(ModelInstance *m) {
    plant_initial_state(&m->v, m->s.x);
    memset(&m->s.integ, 0, sizeof m->s.integ);
    m->s.clipping = 0;
    set_outputs(m);
    return fmi2OK;
}

/* SPEC section 1 clips the command to [-w_max, w_max]; the first step of each stretch of
 * clipping says so with a warning. */
static fmi2Status check_clipping(ModelInstance *m) {
    const double u = m->v.pump_speed_cmd;
    const int clipping = fabs(u) > m->v.w_max;
    const int starts = clipping && !m->s.clipping;
    m->s.clipping = clipping;
    if (!starts) return fmi2OK;
    core_log(m, LOG_WARNING, "t = %.16g: pump_speed_cmd = %.16g exceeds w_max = %.16g; the pump "
             "runs at %.16g rad/s while it does (sat(u, w_max), SPEC section 1).", m->time, u,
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

/* ---- Model Exchange: the states of me.def are x[X_PHI..X_E] in order.  With tau_m = 0 the
 * motor state x[X_WP] keeps its value (derivative 0) and the pump runs at sat(u, w_max). */

void model_me_get_states(const ModelInstance *m, double x[]) {
    for (int i = 0; i < PLANT_NX; i++) x[i] = m->s.x[i];
}

void model_me_set_states(ModelInstance *m, const double x[]) {
    for (int i = 0; i < PLANT_NX; i++) m->s.x[i] = x[i];
}

fmi2Status model_me_evaluate(ModelInstance *m) {
    double x[PLANT_NX];
    for (int i = 0; i < PLANT_NX; i++) x[i] = m->s.x[i];
    if (!(m->v.tau_m > 0.0)) x[X_WP] = plant_motor_input(&m->v);
    plant_outputs(&m->v, x);
    m->v.integrator_steps = 0;
    m->v.motor_speed = m->s.x[X_WP];
    set_locals(m, x);
    if (!(m->v.tau_m > 0.0)) m->v.der_motor_speed = 0.0;
    return fmi2OK;
}

/* No discrete states: an event (a valve opening, an end stop) only restarts the host's
 * integrator; the plant has no time events. */
fmi2Status model_me_event(ModelInstance *m, double *next_event_time) {
    (void)m;
    *next_event_time = INFINITY;
    return fmi2OK;
}
