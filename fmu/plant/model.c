/* Plant model: docs/model.md, integrated over each communication step by hydraulics.c.  The
 * model API of fmu/common/model_api.h, without FMI. */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>


#include "model_api.h"

int model_check(const Vars *v, char *msg, size_t len) {
    return plant_check_params(v, msg, len);
}

/* The local variables of me.def (derivatives, event indicators) at state x, in which w_p is the
 * pump speed acting (x[X_WP] = sat(u) for the ideal motor). */
static void set_locals(Vars *v, const double x[PLANT_NX]) {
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

static void set_outputs(const ModelState *s, Vars *v, double t) {
    plant_outputs(v, s->x);
    encoder_apply_noise(v, s->x[X_PHI], t - s->t0);
    v->integrator_steps = (int)fmin(s->integ.n_steps, 2147483647.0);
    v->motor_speed = s->x[X_WP];
    set_locals(v, s->x);
}

/* The fields of the state and what a computed one satisfies: the states finite (the chamber
 * volumes positive, below), the integrator's step proposals finite and >= 0, its counters whole
 * and exact, the clipping flag 0 or 1. */
#define F(field, kind, lo, hi, unit) {#field, offsetof(ModelState, field), kind, lo, hi, unit}
const StateField MODEL_STATE_FIELDS[] = {
    F(x[X_PHI], SF_REAL, -INFINITY, INFINITY, "rad"),
    F(x[X_W], SF_REAL, -INFINITY, INFINITY, "rad/s"),
    F(x[X_P1], SF_REAL, -INFINITY, INFINITY, "Pa"),
    F(x[X_P2], SF_REAL, -INFINITY, INFINITY, "Pa"),
    F(x[X_WP], SF_REAL, -INFINITY, INFINITY, "rad/s"),
    F(x[X_E], SF_REAL, -INFINITY, INFINITY, "J"),
    F(integ.h_next, SF_REAL, 0.0, INFINITY, "s"),
    F(integ.h_first, SF_REAL, 0.0, INFINITY, "s"),
    F(integ.n_steps, SF_COUNT, 0.0, CHECK_EXACT_COUNT_MAX, ""),
    F(integ.n_rejected, SF_COUNT, 0.0, CHECK_EXACT_COUNT_MAX, ""),
    F(integ.last_steps, SF_COUNT, 0.0, CHECK_EXACT_COUNT_MAX, ""),
    F(clipping, SF_FLAG, 0.0, 1.0, ""),
    F(t0, SF_REAL, -INFINITY, INFINITY, "s"),
};
#undef F
const size_t MODEL_N_STATE_FIELDS = sizeof MODEL_STATE_FIELDS / sizeof MODEL_STATE_FIELDS[0];

int model_check_state(const ModelState *s, const Vars *v, double time, double start_time,
                      char *msg, size_t len) {
    (void)time; /* autonomous but for the encoder noise grid, which counts from t0 */
    if (s->t0 != start_time)
        return check_report(msg, len, "t0 = %.16g s: expected the start time %.16g s", s->t0,
                            start_time);
    const double V1 = v->V01 + v->D_A * s->x[X_PHI], V2 = v->V02 - v->D_A * s->x[X_PHI];
    if (!(V1 > 0.0) || !(V2 > 0.0))
        return check_report(msg, len, "x[X_PHI] = %.16g rad: expected an angle at which both "
                            "chamber volumes are positive (V1 = %.6g m3, V2 = %.6g m3)",
                            s->x[X_PHI], V1, V2);
    if (s->integ.last_steps > s->integ.n_steps)
        return check_report(msg, len, "integ.last_steps = %.16g: expected at most integ.n_steps "
                            "= %.16g", s->integ.last_steps, s->integ.n_steps);
    return 0;
}

ModelStatus model_init(ModelState *s, Vars *v, double t0, char *msg, size_t len) {
    (void)msg, (void)len;
    plant_initial_state(v, s->x);
    memset(&s->integ, 0, sizeof s->integ);
    s->clipping = 0;
    s->t0 = t0;
    set_outputs(s, v, t0);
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
        set_outputs(s, v, t);
        return MODEL_ERROR;
    }
    set_outputs(s, v, t + h);
    return st;
}

/* ---- Model Exchange: the states of me.def are x[X_PHI..X_E] in order.  With tau_m = 0 the
 * motor state x[X_WP] keeps its value (derivative 0) and the pump runs at sat(u, w_max). */

void model_me_get_states(const ModelState *s, double x[]) {
    for (int i = 0; i < PLANT_NX; i++) x[i] = s->x[i];
}

void model_me_set_states(ModelState *s, const double x[]) {
    for (int i = 0; i < PLANT_NX; i++) s->x[i] = x[i];
}

ModelStatus model_me_evaluate(const ModelState *s, Vars *v, double t, char *msg, size_t len) {
    (void)msg, (void)len; /* autonomous but for the encoder noise grid */
    double x[PLANT_NX];
    for (int i = 0; i < PLANT_NX; i++) x[i] = s->x[i];
    if (!(v->tau_m > 0.0)) x[X_WP] = plant_motor_input(v);
    plant_outputs(v, x);
    encoder_apply_noise(v, x[X_PHI], t - s->t0);
    v->integrator_steps = 0;
    v->motor_speed = s->x[X_WP];
    set_locals(v, x);
    if (!(v->tau_m > 0.0)) v->der_motor_speed = 0.0;
    return MODEL_OK;
}

/* No discrete states: an event (a valve opening, an end stop) only restarts the host's
 * integrator; the plant has no time events. */
ModelStatus model_me_event(ModelState *s, Vars *v, double t, double *next_event_time, char *msg,
                           size_t len) {
    (void)s, (void)v, (void)t, (void)msg, (void)len;
    *next_event_time = INFINITY;
    return MODEL_OK;
}
