/* Reference FMU: the outputs are the trajectory and its derivatives at the current time. */
#include <math.h>

#include "core.h"
#include "trajectory.h"

fmi2Status model_check(ModelInstance *m) {
    char msg[512];
    if (trajectory_check_params(&m->v, msg, sizeof msg)) {
        core_log(m, LOG_ERROR, "%s", msg);
        return fmi2Error;
    }
    return fmi2OK;
}

static void set_outputs(ModelInstance *m, double t) {
    double x[3];
    trajectory_eval(&m->v, t, x);
    m->v.angle_ref = x[0];
    m->v.angle_ref_der = x[1];
    m->v.angle_ref_der2 = x[2];
}

fmi2Status model_initialize(ModelInstance *m) {
    set_outputs(m, m->time);
    return fmi2OK;
}

fmi2Status model_do_step(ModelInstance *m, double h) {
    set_outputs(m, m->time + h);
    return fmi2OK;
}

/* ---- Model Exchange: no continuous states; the outputs are functions of time. */

void model_me_get_states(const ModelInstance *m, double x[]) { (void)m, (void)x; }

void model_me_set_states(ModelInstance *m, const double x[]) { (void)m, (void)x; }

fmi2Status model_me_evaluate(ModelInstance *m) {
    set_outputs(m, m->time);
    return fmi2OK;
}

/* Time events at the corners (trajectory.h): the ramp's start and end (shape 3), the sine's
 * start (4), the chirp's start and the end of its sweep (5); shapes 1 and 2 are C2. */
fmi2Status model_me_event(ModelInstance *m, double *next_event_time) {
    const Vars *v = &m->v;
    double corners[2] = {INFINITY, INFINITY};
    if (v->shape == 3 || v->shape == 4 || v->shape == 5) corners[0] = v->t_start;
    if (v->shape == 3 || v->shape == 5) corners[1] = v->t_start + v->duration;
    *next_event_time = INFINITY;
    for (int i = 0; i < 2; i++)
        if (corners[i] > m->time && corners[i] < *next_event_time) *next_event_time = corners[i];
    return fmi2OK;
}
