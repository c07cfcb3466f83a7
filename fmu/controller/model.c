/* Controller model: a sampled controller.  model_step(t, h) executes every sample due in
 * [t, t + h) and holds the outputs in between, so any communication step may be used.  The
 * model API of fmu/common/model_api.h, without FMI. */
#include <math.h>
#include <stddef.h>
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
    if (v->mode == ControllerMode_VF_PID || DISC_IS_STIFF(v->discretization)) return MODEL_OK;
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

/* The samples taken by the elapsed time ehi + elo: the n >= 0 with n*Ts < elapsed - tol.  tol
 * absorbs how a master's step sizes round (h = t_{k+1} - t_k of times rounded to ulps of t): a
 * millionth of Ts or a few ulps of the elapsed time.  Below CONTROLLER_MAX_SAMPLES the quotient
 * (ehi - tol)/Ts is within one of the count, so a few corrections each way settle it; 0, or 1 if
 * the elapsed time is not a finite number in [0, CONTROLLER_MAX_SAMPLES*Ts). */
static int samples_by(double ehi, double elo, double Ts, double *count) {
    if (!isfinite(ehi) || !isfinite(elo) || !(ehi >= 0.0) || !(ehi / Ts < CONTROLLER_MAX_SAMPLES))
        return 1;
    const double ulp = nextafter(ehi, INFINITY) - ehi;
    const double tol = fmax(1e-6 * Ts, 8.0 * ulp);
    double n = floor((ehi - tol) / Ts) + 1.0;
    if (!(n >= 0.0)) n = 0.0;
    for (int k = 0; k < 4 && n > 0.0 && !(elapsed_minus(ehi, elo, n - 1.0, Ts) > tol); k++) n -= 1.0;
    for (int k = 0; k < 4 && elapsed_minus(ehi, elo, n, Ts) > tol; k++) n += 1.0;
    if ((n > 0.0 && !(elapsed_minus(ehi, elo, n - 1.0, Ts) > tol)) ||
        elapsed_minus(ehi, elo, n, Ts) > tol)
        return 1; /* not settled: cannot happen below CONTROLLER_MAX_SAMPLES */
    *count = n;
    return 0;
}

/* The fields of the state and what a computed one satisfies; the counters below
 * CONTROLLER_MAX_SAMPLES, the estimates, filters and commands finite. */
#define F(field, kind, lo, hi, unit) {#field, offsetof(ModelState, field), kind, lo, hi, unit}
const StateField MODEL_STATE_FIELDS[] = {
    F(c.eso.x1h, SF_REAL, -INFINITY, INFINITY, "rad"),
    F(c.eso.x2h, SF_REAL, -INFINITY, INFINITY, "rad/s"),
    F(c.eso.x3h, SF_REAL, -INFINITY, INFINITY, "rad/s2"),
    F(c.eso.xe1h, SF_REAL, -INFINITY, INFINITY, "rad/s3"),
    F(c.dob.z2, SF_REAL, -INFINITY, INFINITY, "rad/s"),
    F(c.dob.xe2h, SF_REAL, -INFINITY, INFINITY, "rad/s2"),
    F(c.dsc.a1f, SF_REAL, -INFINITY, INFINITY, "rad/s"),
    F(c.dsc.a2f, SF_REAL, -INFINITY, INFINITY, "rad/s2"),
    F(c.pid.I, SF_REAL, -INFINITY, INFINITY, "rad.s"),
    F(c.pid.e_prev, SF_REAL, -INFINITY, INFINITY, "rad"),
    F(c.u_prev, SF_REAL, -INFINITY, INFINITY, "rad/s"),
    F(c.u_pending, SF_REAL, -INFINITY, INFINITY, "rad/s"),
    F(c.n_samples, SF_U64, 0.0, CONTROLLER_MAX_SAMPLES, ""),
    F(c.out.pump_speed_cmd, SF_REAL, -INFINITY, INFINITY, "rad/s"),
    F(c.out.x2_hat, SF_REAL, -INFINITY, INFINITY, "rad/s"),
    F(c.out.x3_hat, SF_REAL, -INFINITY, INFINITY, "rad/s2"),
    F(c.out.xe1_hat, SF_REAL, -INFINITY, INFINITY, "rad/s3"),
    F(c.out.xe2_hat, SF_REAL, -INFINITY, INFINITY, "rad/s2"),
    F(c.out.e1, SF_REAL, -INFINITY, INFINITY, "rad"),
    F(t0, SF_REAL, -INFINITY, INFINITY, "s"),
    F(elapsed_hi, SF_REAL, 0.0, INFINITY, "s"),
    F(elapsed_lo, SF_REAL, -INFINITY, INFINITY, "s"),
};
#undef F
const size_t MODEL_N_STATE_FIELDS = sizeof MODEL_STATE_FIELDS / sizeof MODEL_STATE_FIELDS[0];

int model_check_state(const ModelState *s, const Vars *v, double time, double start_time,
                      char *msg, size_t len) {
    if (s->t0 != start_time)
        return check_report(msg, len, "t0 = %.16g s: expected the start time %.16g s", s->t0,
                            start_time);
    const double ehi = s->elapsed_hi, elo = s->elapsed_lo;
    if (!(fabs(elo) <= nextafter(ehi, INFINITY) - ehi))
        return check_report(msg, len, "elapsed_lo = %.16g s: expected at most one ulp of "
                            "elapsed_hi = %.16g s", elo, ehi);
    /* the time is the master's sum of steps, each within max(4 ulps, 1e-6 h) of the FMU's and
     * rounded once more: together below 1e-5 of the elapsed time for up to 1e10 steps */
    const double drift = fabs(ehi - (time - start_time));
    if (!(drift <= 1e-5 * ehi + 1e-6 * v->Ts))
        return check_report(msg, len, "elapsed_hi = %.16g s: expected the time elapsed since the "
                            "start, %.16g s, within %.3g s", ehi, time - start_time,
                            1e-5 * ehi + 1e-6 * v->Ts);
    double count = NAN;
    if (samples_by(ehi, elo, v->Ts, &count) || (double)s->c.n_samples != count)
        return check_report(msg, len, "c.n_samples = %llu: expected the samples of Ts = %.16g s by "
                            "the elapsed time %.16g s, %.0f", (unsigned long long)s->c.n_samples,
                            v->Ts, ehi, count);
    const ControllerOutputs *o = &s->c.out;
    const double held[] = {o->pump_speed_cmd, o->x2_hat, o->x3_hat, o->xe1_hat, o->xe2_hat, o->e1};
    const double outs[] = {v->pump_speed_cmd, v->x2_hat, v->x3_hat, v->xe1_hat, v->xe2_hat, v->e1};
    static const char *const names[] = {"c.out.pump_speed_cmd", "c.out.x2_hat", "c.out.x3_hat",
                                        "c.out.xe1_hat", "c.out.xe2_hat", "c.out.e1"};
    for (int i = 0; i < 6; i++)
        if (held[i] != outs[i])
            return check_report(msg, len, "%s = %.16g: expected the output variable it "
                                "holds, %.16g", names[i], held[i], outs[i]);
    return 0;
}

ModelStatus model_step(ModelState *s, Vars *v, double t, double h, char *msg, size_t len) {
    double ehi, elo;
    two_sum(s->elapsed_hi, h, &ehi, &elo);
    elo += s->elapsed_lo;
    two_sum(ehi, elo, &ehi, &elo);
    double count = NAN;
    if (samples_by(ehi, elo, v->Ts, &count)) {
        snprintf(msg, len, "communicationStepSize = %.16g: the elapsed time since the start "
                 "would be %.16g s; expected a finite time of fewer than %.0f samples of Ts = "
                 "%.16g s.", h, ehi, CONTROLLER_MAX_SAMPLES, v->Ts);
        return MODEL_ERROR;
    }
    if (count < (double)s->c.n_samples) {
        snprintf(msg, len, "n_samples = %llu at an elapsed time of %.16g s: expected no more "
                 "than the %.0f samples of Ts = %.16g s due by then.",
                 (unsigned long long)s->c.n_samples, ehi, count, v->Ts);
        return MODEL_ERROR;
    }
    const double due = count - (double)s->c.n_samples;
    const double per_sample = v->mode == ControllerMode_VF_PID ? 1.0 : (double)controller_substeps(v);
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
