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

/* The forward-Euler observer step (discretization 1 or 2) on the steepest part of the nominal
 * friction curve, slope (B + A_f/v_s)/J at x2 = 0: beyond 2 the observer chatters near zero
 * velocity.  The linearly implicit step (3) is stable there: no warning. */
static ModelStatus warn_friction_stiffness(const Vars *v, char *msg, size_t len) {
    if (v->mode == 3 || DISC_IS_STIFF(v->discretization)) return MODEL_OK;
    double dt = v->Ts / controller_substeps(v);
    double slope = (v->nom_B + v->nom_A_f / v->v_s) / v->nom_J_A;
    if (dt * slope < 2.0) return MODEL_OK;
    snprintf(msg, len, "The observers' forward-Euler step is unstable on the nominal friction "
             "near zero velocity: Ts/observer_substeps*(nom_B + nom_A_f/v_s)/nom_J_A = %.3g >= "
             "2; expect chatter of x2_hat, x3_hat and the command while the actuator is slow "
             "(discretization = 3 or 4, or 2 with observer_substeps >= %d, avoids it).", dt * slope,
             (int)ceil(v->Ts * slope / 2.0 + 1e-9));
    return MODEL_WARNING;
}

ModelStatus model_init(ModelState *s, Vars *v, double t0, char *msg, size_t len) {
    ModelStatus st = warn_friction_stiffness(v, msg, len);
    controller_reset(&s->c);
    s->t0 = t0;
    s->elapsed_hi = s->elapsed_lo = 0.0;
    set_outputs(s, v);
    return st;
}

/* hi + lo = a + b exactly (Knuth's two-sum). */
static void two_sum(double a, double b, double *hi, double *lo) {
    const double s = a + b, bb = s - a;
    *hi = s;
    *lo = (a - (s - bb)) + (b - bb);
}

/* (ehi + elo) - n*Ts, accurate to a few ulps of the difference: n*Ts is split exactly with fma. */
static double elapsed_minus(double ehi, double elo, double n, double Ts) {
    const double p = n * Ts, perr = fma(n, Ts, -p);
    return ((ehi - p) + elo) - perr;
}

/* The samples due in a step ending at elapsed time (ehi + elo): those n >= n_samples with
 * n*Ts < elapsed - tol.  tol absorbs how a master's step sizes round (h = t_{k+1} - t_k of
 * times rounded to ulps of t): a millionth of Ts or a few ulps of the elapsed time. */
static double samples_due(const ModelState *s, const Vars *v, double ehi, double elo) {
    const double ulp = nextafter(fabs(ehi), INFINITY) - fabs(ehi);
    const double tol = fmax(1e-6 * v->Ts, 8.0 * ulp);
    double n = (double)s->c.n_samples;
    double due = floor((ehi - tol) / v->Ts) + 1.0 - n; /* a guess, corrected exactly below */
    if (!(due >= 0.0)) due = 0.0;
    while (due > 0.0 && !(elapsed_minus(ehi, elo, n + due - 1.0, v->Ts) > tol)) due -= 1.0;
    while (elapsed_minus(ehi, elo, n + due, v->Ts) > tol) due += 1.0;
    return due;
}

ModelStatus model_step(ModelState *s, Vars *v, double t, double h, char *msg, size_t len) {
    double ehi, elo;
    two_sum(s->elapsed_hi, h, &ehi, &elo);
    elo += s->elapsed_lo;
    two_sum(ehi, elo, &ehi, &elo);
    const double due = samples_due(s, v, ehi, elo);
    const double per_sample = v->mode == 3 ? 1.0 : (double)controller_substeps(v);
    if (due * per_sample > CONTROLLER_MAX_WORK) {
        snprintf(msg, len, "communicationStepSize = %.16g would need %.0f samples of Ts = %.16g "
                 "x %.0f observer sub-steps = %.3g; expected at most %.0f per call (split the "
                 "step).", h, due, v->Ts, per_sample, due * per_sample, CONTROLLER_MAX_WORK);
        return MODEL_ERROR;
    }
    for (double k = 0.0; k < due; k += 1.0) {
        char why[512];
        ControllerStatus st = controller_sample(&s->c, v, v->angle_meas, v->angle_ref,
                                                v->angle_ref_der, why, sizeof why);
        if (st != CONTROLLER_OK) {
            snprintf(msg, len, "sample %llu at t = %.16g: %s",
                     (unsigned long long)s->c.n_samples,
                     s->t0 + (double)s->c.n_samples * v->Ts, why);
            return MODEL_ERROR;
        }
    }
    (void)t; /* the samples follow the elapsed time, see model.h */
    s->elapsed_hi = ehi;
    s->elapsed_lo = elo;
    set_outputs(s, v);
    return MODEL_OK;
}
