/* RODAS4 Rosenbrock integrator (Hairer, Wanner, Solving Ordinary Differential Equations II,
 * 2nd ed., Springer 1996, Section VI.4, the method of their code RODAS): 6 stages, 5 function
 * evaluations beyond f(x) and one LU per step, order 4, stiffly accurate, L-stable
 * (R(inf) = 0), with an embedded, also stiffly accurate, order-3 solution (the fifth stage)
 * for the error estimate.
 *
 * Why an L-stable linearly implicit method: the plant is stiff only part of the time.  An open
 * relief valve adds an eigenvalue near -beta_e*K_rv/V ~ -1.2e4 1/s, an open check valve one near
 * -beta_e*K_cv/V ~ -1.2e5 1/s, and the smoothed Coulomb friction A_f*tanh(w/v_s) has slope
 * -A_f/(J*v_s) ~ -2.6e4 1/s near w = 0, which the velocity crosses at every reversal.  An
 * explicit method would be held to steps of ~1e-5 s there by stability alone; a Rosenbrock
 * method takes the step that accuracy asks for, and L-stability damps the stiff modes instead
 * of letting them ring (an A-stable method such as the trapezoidal rule keeps |R| -> 1).  With
 * an exact Jacobian, one LU per step and no Newton iteration, there is no convergence failure
 * to handle.
 *
 * Why order 4: between corners the steps are set by accuracy on the hydraulic mode
 * (|lambda| ~ 400 1/s), whose local error per step goes as (|lambda| h)^(p+1).  On the plant
 * matrix of docs/benchmarks.md the order-3 RODAS3 (4 stages, 2 evaluations beyond f(x)) took
 * 8.4 step attempts per 1 ms on case 1 without drain at rtol 1e-6, this method 3.6 at the same
 * tolerance and 2.7 at the 3e-6 the tolerance rule of docs/model.md picks for it (RODAS3 breaks
 * the rule at 3e-6), at about 1.5 times the instructions per step: 1.25 to 2.4 times fewer
 * instructions per 1 ms over the matrix.
 *
 * Form used (with K_i = gamma*h*k_i of the classical form, so no matrix-vector products):
 *   (I/(gamma*h) - J) K_i = f(x + sum_j a_ij K_j) + sum_j (c_ij/h) K_j,
 *   x_new = x + sum_i m_i K_i,  error estimate = K_6 (x_new minus the order-3 solution).
 * Stiffly accurate: the sixth stage's point is x + sum_j a_5j K_j + K_5 (the embedded solution)
 * and x_new = that point + K_6, so m_i = a_5i for i <= 4 and m_5 = m_6 = 1.
 * tests/c/test_plant_core.c checks the observed order 4 on a smooth nonlinear problem and the
 * damping on y' = -1e8 (y - cos t). */
#include "rosenbrock.h"

#include <float.h>
#include <math.h>
#include <stddef.h>

static const double GAMMA = 0.25;
static const double SAFETY = 0.9, FAC_MIN = 0.2, FAC_MAX = 6.0;
/* (SAFETY/FAC_MAX)^4, (SAFETY/FAC_MIN)^4: the error norms beyond which step_factor is bounded */
static const double ERR_FAC_MAX = 5.0625e-4, ERR_FAC_MIN = 410.0625;
/* the coefficients of RODAS (Hairer, Wanner, loc. cit.), in the form above */
static const double A21 = 1.544, A31 = 0.9466785280815826, A32 = 0.2557011698983284,
                    A41 = 3.314825187068521, A42 = 2.896124015972201, A43 = 0.9986419139977817,
                    A51 = 1.221224509226641, A52 = 6.019134481288629, A53 = 12.53708332932087,
                    A54 = -0.6878860361058950;
static const double C21 = -5.6688, C31 = -2.430093356833875, C32 = -0.2063599157091915,
                    C41 = -0.1073529058151375, C42 = -9.594562251023355, C43 = -20.47028614809616,
                    C51 = 7.496443313967647, C52 = -10.24680431464352, C53 = -33.99990352819905,
                    C54 = 11.70890893206160, C61 = 8.083246795921522, C62 = -7.981132988064893,
                    C63 = -31.52159432874371, C64 = 16.31930543123136, C65 = -6.058818238834054;
/* Breakpoint landing (RosProblem.locate): a step whose first crossing lies before LAND_DONE of
 * it is retried with LAND_PAST of it beyond the crossing, at most LAND_TRIES times in a row
 * (the interpolated crossing can fall short of a curved path); the error of a step over a C1
 * corner falls with the square of its length beyond the corner, which the embedded estimate
 * does not see.  Not critical: on the plant matrix of docs/benchmarks.md, 0.002, 0.01 and 0.05
 * beyond gave the same step attempts within 1.5 % and the same worst angle error within 4 %. */
static const double LAND_DONE = 0.98, LAND_PAST = 0.01;
static const int LAND_TRIES = 2;

/* Benchmark builds only (bench/plant_profile.c defines ROS_PROFILE and the two hooks; the
 * FMUs are built without them, at no cost): each evaluation of f (with or without the
 * Jacobian) and each step attempt, with its start x, its result xnew and its error norm. */
#ifdef ROS_PROFILE
void ros_profile_eval(const RosProblem *p, int with_jacobian);
void ros_profile_attempt(const RosProblem *p, const double *x, const double *xnew, double h,
                         double err, int accepted, int lu_failed);
#define PROFILE_EVAL(p, jac) ros_profile_eval(p, jac)
#define PROFILE_ATTEMPT(p, x, xnew, h, err, ok, luf) ros_profile_attempt(p, x, xnew, h, err, ok, luf)
#else
#define PROFILE_EVAL(p, jac) ((void)0)
#define PROFILE_ATTEMPT(p, x, xnew, h, err, ok, luf) ((void)0)
#endif

typedef struct RosWork {
    double f0[ROS_NMAX], jac[ROS_NMAX * ROS_NMAX], lu[ROS_NMAX * ROS_NMAX];
    double k1[ROS_NMAX], k2[ROS_NMAX], k3[ROS_NMAX], k4[ROS_NMAX], k5[ROS_NMAX], k6[ROS_NMAX];
    double y[ROS_NMAX], fy[ROS_NMAX], xnew[ROS_NMAX];
    int piv[ROS_NMAX];
} RosWork;

static inline int lu_n(const int n, double *a, int *piv) {
    for (int k = 0; k < n; k++) {
        int p = k;
        double amax = fabs(a[k * n + k]);
        for (int i = k + 1; i < n; i++) {
            double ai = fabs(a[i * n + k]);
            if (ai > amax) { amax = ai; p = i; }
        }
        piv[k] = p;
        if (!(amax > 0.0) || !isfinite(amax)) return 1;
        if (p != k) {
            for (int j = 0; j < n; j++) {
                double t = a[k * n + j];
                a[k * n + j] = a[p * n + j];
                a[p * n + j] = t;
            }
        }
        double inv = 1.0 / a[k * n + k];
        a[k * n + k] = inv;
        for (int i = k + 1; i < n; i++) {
            double l = a[i * n + k] * inv;
            a[i * n + k] = l;
            if (l == 0.0) continue;
            for (int j = k + 1; j < n; j++) a[i * n + j] -= l * a[k * n + j];
        }
    }
    return 0;
}

static inline void lu_solve_n(const int n, const double *lu, const int *piv, double *b) {
    for (int k = 0; k < n; k++) {
        int p = piv[k];
        if (p != k) { double t = b[k]; b[k] = b[p]; b[p] = t; }
    }
    for (int i = 1; i < n; i++) {
        double s = b[i];
        for (int j = 0; j < i; j++) s -= lu[i * n + j] * b[j];
        b[i] = s;
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < n; j++) s -= lu[i * n + j] * b[j];
        b[i] = s * lu[i * n + i];
    }
}

/* The kernels instantiated for each small n, so that the compiler unrolls their loops. */
#define ROS_CASES(call) \
    case 1: call(1); case 2: call(2); case 3: call(3); case 4: call(4); \
    case 5: call(5); case 6: call(6); case 7: call(7); case 8: call(8)

int ros_lu(int n, double *a, int *piv) {
#define LU_CALL(k) return lu_n(k, a, piv)
    switch (n) {
        ROS_CASES(LU_CALL);
    default: return lu_n(n, a, piv);
    }
#undef LU_CALL
}

void ros_lu_solve(int n, const double *lu, const int *piv, double *b) {
#define SOLVE_CALL(k) lu_solve_n(k, lu, piv, b); return
    switch (n) {
        ROS_CASES(SOLVE_CALL);
    default: lu_solve_n(n, lu, piv, b);
    }
#undef SOLVE_CALL
}

const char *ros_status_string(RosStatus s) {
    switch (s) {
    case ROS_OK: return "ok";
    case ROS_BAD_ARGS: return "invalid integrator arguments";
    case ROS_MAX_STEPS: return "step limit exceeded";
    case ROS_STEP_TOO_SMALL: return "step size too small";
    case ROS_NONFINITE: return "non-finite state or derivative";
    case ROS_DOMAIN: return "state outside the model's domain";
    case ROS_STOPPED: return "stopped at the end of a model regime";
    default: return "unknown status";
    }
}

static int all_finite(int n, const double *v) {
    for (int i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* Weighted RMS norm of v over the error-controlled components, weights from x and xb. */
static double wrms(const RosProblem *p, const double *v, const double *x, const double *xb) {
    double s = 0.0;
    for (int i = 0; i < p->n_err; i++) {
        double ax = fabs(x[i]), bx = fabs(xb[i]);
        double w = p->atol * p->scale[i] + p->rtol * (ax > bx ? ax : bx);
        double r = v[i] / w;
        s += r * r;
    }
    return sqrt(s / p->n_err);
}

/* Initial step (Hairer, Norsett, Wanner, Solving ODEs I, II.4) for the error estimate's local
 * order 4 (that of the embedded order-3 solution). */
static double initial_step(const RosProblem *p, const double *x, RosWork *w, double span) {
    double d0 = wrms(p, x, x, x), d1 = wrms(p, w->f0, x, x);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 * span : 0.01 * d0 / d1;
    if (h0 > span) h0 = span;
    for (int i = 0; i < p->n; i++) w->y[i] = x[i] + h0 * w->f0[i];
    PROFILE_EVAL(p, 0);
    if (p->fun(p->ctx, w->y, w->fy, NULL) != 0 || !all_finite(p->n, w->fy)) return h0 * 0.01;
    for (int i = 0; i < p->n; i++) w->fy[i] -= w->f0[i];
    double d2 = wrms(p, w->fy, x, x) / h0, dm = d1 > d2 ? d1 : d2;
    double h1 = dm <= 1e-15 ? fmax(1e-6 * span, h0 * 1e-3) : sqrt(sqrt(0.01 / dm));
    double h = 100.0 * h0 < h1 ? 100.0 * h0 : h1;
    return h < span ? h : span;
}

/* M = I/(gamma*h) - J on the leading m = n - n_quad components, factored into w->lu. */
static int factor(const RosProblem *p, RosWork *w, double h) {
    int n = p->n, m = p->n - p->n_quad;
    double d = 1.0 / (GAMMA * h);
    for (int i = 0; i < m; i++) {
        for (int j = 0; j < m; j++) w->lu[i * m + j] = -w->jac[i * n + j];
        w->lu[i * m + i] += d;
    }
    return ros_lu(m, w->lu, w->piv);
}

/* Solves M k = rhs in place: the leading block by LU, then each quadrature row explicitly,
 * (1/(gamma*h)) k_q - sum_j J_qj k_j = rhs_q, because J has no quadrature columns. */
static void solve(const RosProblem *p, const RosWork *w, double gh, double *k) {
    int n = p->n, m = p->n - p->n_quad;
    ros_lu_solve(m, w->lu, w->piv, k);
    for (int q = m; q < n; q++) {
        double s = k[q];
        for (int j = 0; j < m; j++) s += w->jac[q * n + j] * k[j];
        k[q] = gh * s;
    }
}

/* f at w->y into w->fy; nonzero if f refused it. */
static int stage_f(const RosProblem *p, RosWork *w) {
    PROFILE_EVAL(p, 0);
    return p->fun(p->ctx, w->y, w->fy, NULL);
}

/* One RODAS4 step of size h from x (f0, jac at x already in w).  Leaves x_new in w->xnew and
 * the error estimate in w->k6.  Returns nonzero if f refused a stage. */
static int step(const RosProblem *p, const double *x, RosWork *w, double h) {
    const int n = p->n;
    const double ih = 1.0 / h, gh = GAMMA * h;
    double *k1 = w->k1, *k2 = w->k2, *k3 = w->k3, *k4 = w->k4, *k5 = w->k5, *k6 = w->k6;
    for (int i = 0; i < n; i++) k1[i] = w->f0[i];
    solve(p, w, gh, k1);
    for (int i = 0; i < n; i++) w->y[i] = x[i] + A21 * k1[i];
    if (stage_f(p, w) != 0) return 1;
    for (int i = 0; i < n; i++) k2[i] = w->fy[i] + ih * C21 * k1[i];
    solve(p, w, gh, k2);
    for (int i = 0; i < n; i++) w->y[i] = x[i] + A31 * k1[i] + A32 * k2[i];
    if (stage_f(p, w) != 0) return 1;
    for (int i = 0; i < n; i++) k3[i] = w->fy[i] + ih * (C31 * k1[i] + C32 * k2[i]);
    solve(p, w, gh, k3);
    for (int i = 0; i < n; i++) w->y[i] = x[i] + A41 * k1[i] + A42 * k2[i] + A43 * k3[i];
    if (stage_f(p, w) != 0) return 1;
    for (int i = 0; i < n; i++) k4[i] = w->fy[i] + ih * (C41 * k1[i] + C42 * k2[i] + C43 * k3[i]);
    solve(p, w, gh, k4);
    for (int i = 0; i < n; i++)
        w->y[i] = x[i] + A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i];
    if (stage_f(p, w) != 0) return 1;
    for (int i = 0; i < n; i++)
        k5[i] = w->fy[i] + ih * (C51 * k1[i] + C52 * k2[i] + C53 * k3[i] + C54 * k4[i]);
    solve(p, w, gh, k5);
    for (int i = 0; i < n; i++) w->y[i] += k5[i]; /* the embedded order-3 solution */
    if (stage_f(p, w) != 0) return 1;
    for (int i = 0; i < n; i++)
        k6[i] = w->fy[i] + ih * (C61 * k1[i] + C62 * k2[i] + C63 * k3[i] + C64 * k4[i] + C65 * k5[i]);
    solve(p, w, gh, k6);
    for (int i = 0; i < n; i++) w->xnew[i] = w->y[i] + k6[i];
    return 0;
}

/* New step size / old from the error norm: SAFETY*err^(-1/4), bounded to [FAC_MIN, FAC_MAX]. */
static double step_factor(double err) {
    if (!(err > ERR_FAC_MAX)) return FAC_MAX; /* also err = 0 */
    if (!(err < ERR_FAC_MIN)) return FAC_MIN; /* also NaN, inf */
    return SAFETY / sqrt(sqrt(err));
}

static int bad_args(const RosProblem *p, double span) {
    if (p->n < 1 || p->n > ROS_NMAX || p->n_err < 1 || p->n_err > p->n) return 1;
    if (p->n_quad < 0 || p->n_quad >= p->n) return 1;
    if (!(p->rtol > 0.0) || !(p->atol > 0.0) || !isfinite(p->rtol) || !isfinite(p->atol)) return 1;
    if (!(span > 0.0) || !isfinite(span) || p->max_steps < 1) return 1;
    for (int i = 0; i < p->n_err; i++)
        if (!(p->scale[i] > 0.0) || !isfinite(p->scale[i])) return 1;
    return 0;
}

/* Evaluates f and J at the accepted state x. */
static RosStatus eval_at(const RosProblem *p, const double *x, RosWork *w) {
    if (!all_finite(p->n, x)) return ROS_NONFINITE;
    PROFILE_EVAL(p, 1);
    if (p->fun(p->ctx, x, w->f0, w->jac) != 0) return ROS_DOMAIN;
    if (!all_finite(p->n, w->f0) || !all_finite(p->n * p->n, w->jac)) return ROS_NONFINITE;
    return ROS_OK;
}

/* Tries a step of size hs from x; returns its error norm, inf if it failed (a failed attempt
 * is profiled here, every other one where the loop decides it). */
static double attempt(const RosProblem *p, const double *x, RosWork *w, double hs) {
    if (factor(p, w, hs) != 0) {
        PROFILE_ATTEMPT(p, x, x, hs, INFINITY, 0, 1);
        return INFINITY;
    }
    if (step(p, x, w, hs) != 0 || !all_finite(p->n, w->xnew)) {
        PROFILE_ATTEMPT(p, x, x, hs, INFINITY, 0, 0);
        return INFINITY;
    }
    return wrms(p, w->k6, x, w->xnew);
}

/* Step size to try after an accepted step hs, cut from the proposal h if it was the last. */
static double next_step(double h, double hs, double err, int last, int after_reject) {
    double fac = step_factor(err);
    if (after_reject && fac > 1.0) fac = 1.0;
    double h_new = hs * fac;
    /* a final step shortened to end on the span says little about the step the solution
     * allows: keep the proposal it was cut from unless its error ran close to the limit */
    if (last && hs < h && fac >= 1.0 && h_new < h) h_new = h;
    return h_new;
}

RosStatus ros_integrate_from(const RosProblem *p, double *x, double span, RosStepMemory *mem,
                             RosResult *res) {
    RosWork w;
    res->steps = res->rejected = 0;
    res->t_reached = 0.0;
    if (bad_args(p, span)) return ROS_BAD_ARGS;
    RosStatus st = eval_at(p, x, &w);
    if (st != ROS_OK) return st;
    const double h_min = 10.0 * DBL_EPSILON * span;
    double t = 0.0, h = mem->h_first;
    if (!(h >= h_min) || !isfinite(h)) h = mem->h_next;
    /* a proposal below this span's floor comes from a much shorter earlier span (the step
     * after fmi2DoStep(t, 1e-19)): it says nothing about this one, so estimate afresh */
    if (!(h >= h_min) || !isfinite(h)) h = initial_step(p, x, &w, span);
    int after_reject = 0, landing = 0;
    double h_first = 0.0;
    for (long n_try = 0; n_try < p->max_steps && st == ROS_OK && t < span; n_try++) {
        if (h < h_min) { st = ROS_STEP_TOO_SMALL; break; }
        int last = t + 1.0001 * h >= span;
        double hs = last ? span - t : h;
        double err = attempt(p, x, &w, hs);
        /* a step across a corner is retried to end just past it whatever its error estimate,
         * which across a corner says little */
        if (p->locate && landing < LAND_TRIES && err < INFINITY) {
            const double th = p->locate(p->ctx, x, w.xnew);
            if (th < LAND_DONE) {
                PROFILE_ATTEMPT(p, x, w.xnew, hs, err, 0, 0);
                res->rejected++;
                landing++;
                if (!(err <= 1.0)) after_reject = 1;
                h = hs * (th + LAND_PAST);
                continue;
            }
        }
        if (!(err <= 1.0)) {
            if (err < INFINITY) PROFILE_ATTEMPT(p, x, w.xnew, hs, err, 0, 0);
            res->rejected++;
            after_reject = 1;
            h = hs * step_factor(err);
            continue;
        }
        const RosCheckAction act = p->check ? p->check(p->ctx, w.xnew) : ROS_CHECK_GO;
        PROFILE_ATTEMPT(p, x, w.xnew, hs, err, act != ROS_CHECK_REJECT, 0);
        if (act == ROS_CHECK_REJECT) {
            res->rejected++;
            after_reject = 1;
            h = 0.5 * hs;
            continue;
        }
        for (int i = 0; i < p->n; i++) x[i] = w.xnew[i];
        t = last ? span : t + hs;
        res->steps++;
        res->t_reached = t;
        h = next_step(h, hs, err, last, after_reject);
        /* the first step of the next call starts where this one's first step ended up: the
         * proposal after it (no growth if it needed rejections) */
        if (res->steps == 1) h_first = last ? fmin(h, hs * step_factor(err)) : h;
        after_reject = 0;
        landing = 0;
        if (act == ROS_CHECK_STOP && !last) {
            st = ROS_STOPPED;
            break;
        }
        if (!last) st = eval_at(p, x, &w);
    }
    mem->h_next = h;
    mem->h_first = h_first;
    if (st == ROS_OK && t < span) st = ROS_MAX_STEPS;
    return st;
}

RosStatus ros_integrate(const RosProblem *p, double *x, double span, double *h_next, RosResult *res) {
    RosStepMemory mem = {*h_next, 0.0};
    RosStatus st = ros_integrate_from(p, x, span, &mem, res);
    *h_next = mem.h_next;
    return st;
}
