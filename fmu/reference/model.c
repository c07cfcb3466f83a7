/* Reference model: the outputs are the trajectory and its derivatives at the current time.  The
 * model API of fmu/common/model_api.h, without FMI. */
#include <math.h>
#include <stddef.h>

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

const StateField MODEL_STATE_FIELDS[] = {
    {"unused", offsetof(ModelState, unused), SF_REAL, -INFINITY, INFINITY, ""},
};
const size_t MODEL_N_STATE_FIELDS = 1;

int model_check_state(const ModelState *s, const Vars *v, double time, double start_time,
                      char *msg, size_t len) {
    (void)s, (void)v, (void)time, (void)start_time, (void)msg, (void)len;
    return 0; /* no state: the outputs follow the time, which the core checks finite */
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

/* ---- Model Exchange: no continuous states; the outputs are functions of time. */

void model_me_get_states(const ModelState *s, double x[]) { (void)s, (void)x; }

void model_me_set_states(ModelState *s, const double x[]) { (void)s, (void)x; }

ModelStatus model_me_evaluate(const ModelState *s, Vars *v, double t, char *msg, size_t len) {
    (void)s, (void)msg, (void)len;
    set_outputs(v, t);
    return MODEL_OK;
}

/* Time events at the corners (trajectory.h): the ramp's start and end (shape 3), the sine's
 * start (4), the chirp's start and the end of its sweep (5); shapes 1 and 2 are C2. */
ModelStatus model_me_event(ModelState *s, Vars *v, double t, double *next_event_time, char *msg,
                           size_t len) {
    (void)s, (void)msg, (void)len;
    double corners[2] = {INFINITY, INFINITY};
    if (v->shape == TrajectoryShape_RAMP || v->shape == TrajectoryShape_SINE
        || v->shape == TrajectoryShape_CHIRP)
        corners[0] = v->t_start;
    if (v->shape == TrajectoryShape_RAMP || v->shape == TrajectoryShape_CHIRP)
        corners[1] = v->t_start + v->duration;
    *next_event_time = INFINITY;
    for (int i = 0; i < 2; i++)
        if (corners[i] > t && corners[i] < *next_event_time) *next_event_time = corners[i];
    return MODEL_OK;
}
