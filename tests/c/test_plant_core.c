/* Standalone checks of the plant core (fmu/plant/hydraulics.c, fmu/common/rosenbrock.c), no FMI:
 *
 *   gcc -std=c11 -Wall -Wextra -Wpedantic -Werror -O2 -I fmu/common -I fmu/plant \
 *       tests/c/test_plant_core.c fmu/plant/model.c fmu/plant/hydraulics.c fmu/plant/encoder.c \
 *       fmu/common/rosenbrock.c \
 *       fmu/common/{vartable,checks,model_api}.c -lm -o build/test_plant_core
 *   build/test_plant_core                 run all checks, print figures; exit 0 if all pass
 *   build/test_plant_core csv TS H T FILE|- [RTOL ATOL]
 *       case-study-1 closed loop with VF-PID sampled every TS, plant stepped every H (TS a
 *       multiple of H) up to T; one row per controller sample: the command u held over
 *       [t, t + TS] and the state at t (for tests/plant_reference.py to replay open loop).
 *   build/test_plant_core replay IN H OUT [RTOL ATOL [name=value ...]]
 *       replays the command column of such a file open loop, plant stepped every H, with
 *       parameters changed as given. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "model_api.h"
#include "hydraulics.h"
#include "rosenbrock.h"

/* The declared ranges (variables.def) and the model's rules between parameters: the
 * model API's check, the one the FMU makes. */
static int check_all(const Vars *v, char *msg, size_t len) {
    return model_validate(v, msg, len);
}

static const double PI = 3.14159265358979323846;

typedef struct Tally { int failed, passed; } Tally;

static void check(Tally *t, int ok, const char *what, double value) {
    printf("%s  %-58s %.3e\n", ok ? "ok  " : "FAIL", what, value);
    if (ok) t->passed++; else t->failed++;
}

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ---- integrator checks ------------------------------------------------------------------ */

/* y1' = -y1^2, y2' = y1*y2, y3' = y1 (a quadrature): y = (1/(1+t), 1+t, ln(1+t)) from (1, 1, 0). */
static int f_smooth(const void *ctx, const double *x, double *f, double *jac) {
    (void)ctx;
    f[0] = -x[0] * x[0];
    f[1] = x[0] * x[1];
    f[2] = x[0];
    if (jac) {
        const double j[9] = {-2.0 * x[0], 0.0, 0.0, x[1], x[0], 0.0, 1.0, 0.0, 0.0};
        memcpy(jac, j, sizeof j);
    }
    return 0;
}

/* Prothero-Robinson y' = -1e8 (y - cos t) - sin t, autonomous with x[1] = t. */
static int f_stiff(const void *ctx, const double *x, double *f, double *jac) {
    const double lam = *(const double *)ctx;
    f[0] = -lam * (x[0] - cos(x[1])) - sin(x[1]);
    f[1] = 1.0;
    if (jac) { jac[0] = -lam; jac[1] = -lam * sin(x[1]) - cos(x[1]); jac[2] = 0.0; jac[3] = 0.0; }
    return 0;
}

/* Fixed steps: each call is one step (h_next = span, tolerances so loose nothing is rejected). */
static void fixed_steps(RosProblem *p, double *x, double h, int n) {
    RosResult r;
    for (int k = 0; k < n; k++) {
        double hn = h;
        ros_integrate(p, x, h, &hn, &r);
    }
}

static void test_order(Tally *t) {
    const double scale[3] = {1.0, 1.0, 1.0};
    RosProblem p = {f_smooth, NULL, 3, 2, 1, scale, 1e30, 1e30, 10, NULL, NULL};
    RosProblem full = {f_smooth, NULL, 3, 2, 0, scale, 1e30, 1e30, 10, NULL, NULL};
    double err[5], quad_vs_full = 0.0;
    for (int j = 0; j < 5; j++) {
        int n = 10 << j;
        double x[3] = {1.0, 1.0, 0.0}, y[3] = {1.0, 1.0, 0.0};
        fixed_steps(&p, x, 1.0 / n, n);
        fixed_steps(&full, y, 1.0 / n, n);
        err[j] = fabs(x[0] - 0.5) + fabs(x[1] - 2.0) + fabs(x[2] - log(2.0));
        for (int i = 0; i < 3; i++) quad_vs_full = fmax(quad_vs_full, fabs(x[i] - y[i]));
    }
    for (int j = 1; j < 5; j++) printf("      smooth ODE, h = 1/%d: error %.3e, observed order %.3f\n",
                                      10 << j, err[j], log2(err[j - 1] / err[j]));
    double order = log2(err[3] / err[4]);
    check(t, fabs(order - 4.0) < 0.15, "RODAS4 observed order on smooth nonlinear ODE ~ 4", order);
    check(t, quad_vs_full < 1e-14, "quadrature rows solved explicitly = full LU solve", quad_vs_full);
}

/* The check hook: x' = 1 from 0, a regime that holds for x <= 1 and is left within 0.9 < x:
 * the integration stops at the first accepted state past 0.9 and never takes one past 1. */
static int f_unit(const void *ctx, const double *x, double *f, double *jac) {
    (void)ctx;
    (void)x;
    f[0] = 1.0;
    if (jac) jac[0] = 0.0;
    return 0;
}

static RosCheckAction check_unit(const void *ctx, const double *x) {
    (void)ctx;
    return x[0] > 1.0 ? ROS_CHECK_REJECT : (x[0] > 0.9 ? ROS_CHECK_STOP : ROS_CHECK_GO);
}

static void test_check_hook(Tally *t) {
    const double scale[1] = {1.0};
    RosProblem p = {f_unit, NULL, 1, 1, 0, scale, 1e-6, 1e-8, 1000, check_unit, NULL};
    double x[1] = {0.0};
    RosStepMemory mem = {0.3, 0.0};
    RosResult r;
    RosStatus st = ros_integrate_from(&p, x, 5.0, &mem, &r);
    /* x = t exactly but for the rounding of the stage sums (coefficients up to 34 in size) */
    check(t, st == ROS_STOPPED && x[0] > 0.9 && x[0] <= 1.0 && fabs(r.t_reached - x[0]) < 1e-13,
          "check hook: stopped in (0.9, 1] at t_reached = x", x[0]);
    check(t, r.rejected >= 1, "check hook: a step past 1 was rejected and halved", (double)r.rejected);
    p.check = NULL;
    x[0] = 0.0;
    mem = (RosStepMemory){0.3, 0.0};
    st = ros_integrate_from(&p, x, 5.0, &mem, &r);
    check(t, st == ROS_OK && fabs(x[0] - 5.0) < 1e-12, "without the hook: the whole span", x[0]);
}

/* Breakpoint landing: y' = 1, z' = ramp(y - B) with the C1 ramp of width W (the plant's valve
 * corner: 0, (y-B)^2/(2W), y - B - W/2), from (0, 0) to t = 1, exact z at s = 1 - B >= W:
 * W^2/6 + (s^2 - s*W)/2.  The contract of the locate hook: no accepted step spans a corner by
 * more than 2 % of its length (a crossing before 98 % of a step is retried to end 1 % past it;
 * without the hook steps span corners far deeper), and the result stays within the tolerance. */
static const double RAMP_B = 0.3, RAMP_W = 0.01;

static int f_ramp(const void *ctx, const double *x, double *f, double *jac) {
    (void)ctx;
    const double g = x[0] - RAMP_B;
    f[0] = 1.0;
    f[1] = g <= 0.0 ? 0.0 : (g < RAMP_W ? 0.5 * g * g / RAMP_W : g - 0.5 * RAMP_W);
    if (jac) {
        jac[0] = jac[1] = jac[3] = 0.0;
        jac[2] = g <= 0.0 ? 0.0 : (g < RAMP_W ? g / RAMP_W : 1.0);
    }
    return 0;
}

static double locate_ramp(const void *ctx, const double *x0, const double *x1) {
    (void)ctx;
    double th = 1.0;
    for (int k = 0; k < 2; k++) {
        const double b = RAMP_B + (k ? RAMP_W : 0.0);
        if ((x0[0] <= b) != (x1[0] <= b) && x0[0] != b) th = fmin(th, (b - x0[0]) / (x1[0] - x0[0]));
    }
    return th;
}

/* The deepest an accepted step went past a corner, as a fraction of its length (recorded by a
 * check hook that always goes on; y = t, so the step's length is its change of y). */
static double ramp_depth, ramp_last;
static RosCheckAction record_ramp(const void *ctx, const double *x) {
    (void)ctx;
    for (int k = 0; k < 2; k++) {
        const double b = RAMP_B + (k ? RAMP_W : 0.0);
        if (ramp_last <= b && x[0] > b) ramp_depth = fmax(ramp_depth, (x[0] - b) / (x[0] - ramp_last));
    }
    ramp_last = x[0];
    return ROS_CHECK_GO;
}

static double ramp_error(RosLocate locate, double *z) {
    const double scale[2] = {1.0, 1.0}, s = 1.0 - RAMP_B;
    RosProblem p = {f_ramp, NULL, 2, 2, 0, scale, 1e-6, 1e-7, 10000, record_ramp, locate};
    double x[2] = {0.0, 0.0};
    RosStepMemory mem = {0.05, 0.0};
    RosResult r;
    ramp_last = ramp_depth = 0.0;
    RosStatus st = ros_integrate_from(&p, x, 1.0, &mem, &r);
    *z = x[1];
    if (st != ROS_OK) return INFINITY;
    return fabs(x[1] - (RAMP_W * RAMP_W / 6.0 + 0.5 * (s * s - s * RAMP_W)));
}

static void test_locate_hook(Tally *t) {
    double z;
    const double plain = ramp_error(NULL, &z), plain_depth = ramp_depth;
    const double land = ramp_error(locate_ramp, &z), depth = ramp_depth;
    printf("      corner: error %.3e without locate (deepest past a corner %.3f of a step), %.3e"
           " with (%.4f)\n", plain, plain_depth, land, depth);
    check(t, plain_depth > 0.1, "without locate: a step spans a corner by > 10 % of it", plain_depth);
    check(t, depth <= 0.0201, "locate: no accepted step past a corner by > 2 % of it", depth);
    check(t, land <= 1e-7 + 1e-6 * fabs(z), "locate: the result within the tolerance", land);
}

static void test_stiff(Tally *t) {
    const double lam = 1e8, scale[2] = {1.0, 1.0};
    RosProblem p = {f_stiff, &lam, 2, 1, 0, scale, 1e30, 1e30, 10, NULL, NULL};
    double x[2] = {0.0, 0.0}, worst = 0.0; /* y(0) = 0, far from the slow manifold y = cos t */
    fixed_steps(&p, x, 0.1, 1);
    double first = fabs(x[0] - cos(x[1]));
    for (int k = 0; k < 99; k++) {
        fixed_steps(&p, x, 0.1, 1);
        worst = fmax(worst, fabs(x[0] - cos(x[1])));
    }
    check(t, first < 1e-6, "y'=-1e8(y-cos t): |y-cos t| after one step h=0.1 from y=0", first);
    check(t, worst < 1e-8, "y'=-1e8(y-cos t): max |y-cos t| over 99 more steps", worst);
    p.rtol = 1e-6;
    p.atol = 1e-8;
    p.max_steps = 100000;
    double y[2] = {0.0, 0.0}, hn = 0.0;
    RosResult r;
    RosStatus st = ros_integrate(&p, y, 10.0, &hn, &r);
    check(t, st == ROS_OK && fabs(y[0] - cos(10.0)) < 1e-6 && r.steps < 200,
          "y'=-1e8(y-cos t) adaptive on [0,10], steps (rtol 1e-6)", (double)r.steps);
}

static void test_lu(Tally *t) {
    enum { N = 7 };
    double a[N * N], lu[N * N], b[N], x[N];
    int piv[N];
    unsigned s = 12345u;
    for (int i = 0; i < N * N; i++) { s = s * 1103515245u + 12345u; a[i] = (double)(s >> 16) / 32768.0 - 1.0; }
    a[0] = 0.0; /* forces a row exchange */
    for (int i = 0; i < N; i++) b[i] = x[i] = (double)(i + 1);
    memcpy(lu, a, sizeof a);
    int rc = ros_lu(N, lu, piv);
    ros_lu_solve(N, lu, piv, x);
    double res = 0.0;
    for (int i = 0; i < N; i++) {
        double s2 = -b[i];
        for (int j = 0; j < N; j++) s2 += a[i * N + j] * x[j];
        res = fmax(res, fabs(s2));
    }
    check(t, rc == 0 && res < 1e-12, "LU with partial pivoting, 7x7 residual", res);
    double sing[4] = {1.0, 2.0, 2.0, 4.0};
    check(t, ros_lu(2, sing, piv) != 0, "LU reports a singular matrix", 0.0);
}

/* ---- plant checks ----------------------------------------------------------------------- */

/* The checks below reason about docs/model.md without external leakage (C_e = 0, its first
 * revision) unless they set it; the Jacobian check covers C_e > 0 too. */
static void defaults(Vars *v) {
    vars_set_defaults(v);
    v->C_e = 0.0;
}

static double jac_fd_error(const Vars *v, const double *x0) {
    double jac[PLANT_NX * PLANT_NX], worst = 0.0;
    plant_jacobian(v, x0, jac);
    const double sc[PLANT_NX] = {1e-2, 1.0, 1e5, 1e5, 1e2, 1.0};
    for (int j = 0; j < PLANT_NX; j++) {
        double xp[PLANT_NX], xm[PLANT_NX], fp[PLANT_NX], fm[PLANT_NX];
        memcpy(xp, x0, sizeof xp);
        memcpy(xm, x0, sizeof xm);
        double d = 1e-7 * (fabs(x0[j]) + sc[j]);
        xp[j] += d;
        xm[j] -= d;
        plant_rhs(v, xp, fp);
        plant_rhs(v, xm, fm);
        for (int i = 0; i < PLANT_NX; i++) {
            double fd = (fp[i] - fm[i]) / (2.0 * d), an = jac[i * PLANT_NX + j];
            double e = fabs(fd - an) / (fabs(an) + fabs(fd) + 1e-6 * (1.0 + fabs(jac[i * PLANT_NX + i])));
            worst = fmax(worst, e);
        }
    }
    return worst;
}

static void test_jacobian(Tally *t) {
    Vars v;
    defaults(&v);
    v.pump_speed_cmd = 2600.0;
    const double states[][PLANT_NX] = {
        {0.3, 0.2, 8e6, 1e5, 2600.0, 1.0},          /* normal operation, w >> v_s */
        {0.3, 0.003, 8e6, 1e5, 2600.0, 1.0},        /* friction near w = 0 */
        {-0.5, -1.0, 1.7e7, 1e5, 2600.0, 1.0},      /* relief V3 fully open */
        {0.1, 0.5, 16.0004e6, 3e5, 2600.0, 1.0},    /* relief V3 in its smoothed corner */
        {1.0, 2.0, 3e6, -2.5e4, -2600.0, 1.0},      /* check valve V6 open */
        {1.0, 2.0, 3e6, -2.0006e4, -2600.0, 1.0},   /* check valve V6 in its corner */
        {0.2, -0.1, -3e4, 1.65e7, 100.0, 1.0},      /* V5 and V4 open */
        {0.5, 0.3, 2e6, -1.2e5, -2600.0, 1.0},      /* chamber 2 below p_cav: vapour release */
        {0.5, 0.3, -1.0004e5, 2e6, 2600.0, 1.0},    /* chamber 1 in the p_cav corner */
        {-1.6004, -0.5, 3e6, 1e5, 0.0, 1.0},        /* lower stop, in its onset, moving in */
        {-1.6004, 0.004, 3e6, 1e5, 0.0, 1.0},       /* lower stop, onset, leaving (damper ramp) */
        {-1.605, -2.0, 1.7e7, -2.5e4, 0.0, 1.0},    /* lower stop beyond the onset, moving in */
        {2.9003, 0.2, 1e5, 1.7e7, 2600.0, 1.0},     /* upper stop, onset, moving in */
        {2.903, -0.003, 1e5, 1.7e7, 2600.0, 1.0},   /* upper stop, leaving slowly */
    };
    double worst = 0.0;
    for (size_t k = 0; k < sizeof states / sizeof states[0]; k++) worst = fmax(worst, jac_fd_error(&v, states[k]));
    v.tau_m = 0.02;
    worst = fmax(worst, jac_fd_error(&v, states[0]));
    v.tau_m = 0.0;
    v.C_e = 4.267e-12; /* external leakage (docs/model.md): its entries -beta_e/V_i*C_e */
    for (size_t k = 0; k < sizeof states / sizeof states[0]; k++) worst = fmax(worst, jac_fd_error(&v, states[k]));
    check(t, worst < 1e-6, "analytic Jacobian vs central differences (14 states, lag on/off, C_e on/off)", worst);
}

static void test_params(Tally *t) {
    Vars v;
    char msg[200];
    defaults(&v);
    int ok = check_all(&v, msg, sizeof msg) == 0;
    v.D_A = -1.0;
    ok = ok && check_all(&v, msg, sizeof msg) != 0 && strstr(msg, "D_A = -1") != NULL;
    printf("      message: %s\n", msg);
    defaults(&v);
    v.phi0 = 4.0;
    ok = ok && check_all(&v, msg, sizeof msg) != 0;
    printf("      message: %s\n", msg);
    defaults(&v);
    v.beta_e = NAN;
    ok = ok && check_all(&v, msg, sizeof msg) != 0;
    defaults(&v);
    v.p_relief = -1.0;
    ok = ok && check_all(&v, msg, sizeof msg) != 0;
    printf("      message: %s\n", msg);
    defaults(&v);
    v.rtol = 1e-16;
    ok = ok && check_all(&v, msg, sizeof msg) != 0;
    check(t, ok, "plant_check_params accepts defaults, rejects bad values", 0.0);
}

static void test_initial_and_outputs(Tally *t) {
    Vars v;
    double x[PLANT_NX], dx[PLANT_NX];
    defaults(&v);
    v.pump_speed_cmd = 0.0;
    v.C_t = 0.0;
    plant_initial_state(&v, x);
    plant_rhs(&v, x, dx);
    double r = fabs(dx[X_W]) + fabs(dx[X_P1]) + fabs(dx[X_P2]);
    check(t, r == 0.0 && x[X_P1] > x[X_P2], "equilibrium initial state holds the load (C_t = 0)", r);
    plant_outputs(&v, x);
    double q = 2.0 * PI / 20000.0;
    double e = fabs(v.angle_meas - q * floor(v.phi0 / q + 0.5));
    check(t, e == 0.0 && fabs(v.angle_meas - v.phi0) <= 0.5 * q, "encoder quantization", fabs(v.angle_meas - v.phi0));
}

/* ---- closed loop of case study 1 with VF-PID -------------------------------------------- */

typedef struct Pid { double I, e_prev; int first; } Pid;

static void case1_ref(double t, double *x1d, double *dx1d) {
    const double d2r = PI / 180.0, w = 0.1 * PI;
    double c = 1.0 - cos(w * t), ex = exp(-t);
    *x1d = d2r * (5.0 + 30.0 * c * (1.0 - ex));
    *dx1d = d2r * 30.0 * (w * sin(w * t) * (1.0 - ex) + c * ex);
}

static double pid_step(Pid *c, double y, double t, double Ts) {
    double x1d, dx1d;
    case1_ref(t, &x1d, &dx1d);
    double e = x1d - y;
    c->I += Ts * e;
    double D = c->first ? 0.0 : (e - c->e_prev) / Ts;
    c->first = 0;
    c->e_prev = e;
    double u = 3.5e4 * e + 3.5e3 * c->I + 5e2 * D + 2e3 * dx1d;
    return u > 1e4 ? 1e4 : (u < -1e4 ? -1e4 : u);
}

typedef struct RunStats { double wall, steps, calls, rejected, max_steps_call; int rc; } RunStats;

/* Closed loop over [0, T]: controller every Ts, plant every h.  Writes rows to out if given.
 * forget_first: drop the integrator's memory of its first step before every call (what a
 * plant without it would do: start each call from the last call's final proposal). */
static RunStats run_case1_with(Vars *v, double Ts, double h, double T, FILE *out, int forget_first) {
    double x[PLANT_NX];
    PlantIntegrator in = {0.0, 0.0, 0.0, 0.0, 0.0};
    Pid c = {0.0, 0.0, 1};
    char msg[400];
    RunStats s = {0.0, 0.0, 0.0, 0.0, 0.0, 0};
    long n_samples = lround(T / Ts), sub = lround(Ts / h);
    plant_initial_state(v, x);
    plant_outputs(v, x);
    double t0 = now_s();
    for (long k = 0; k < n_samples && s.rc == 0; k++) {
        double t = (double)k * Ts;
        v->pump_speed_cmd = pid_step(&c, v->angle_meas, t, Ts);
        if (k == 0) plant_initial_state(v, x); /* w_p(0) = sat(first command) */
        if (out) fprintf(out, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", t, v->pump_speed_cmd,
                         x[X_PHI], x[X_W], x[X_P1], x[X_P2], x[X_WP], x[X_E]);
        for (long j = 0; j < sub && s.rc == 0; j++) {
            if (forget_first) in.h_first = 0.0;
            s.rc = plant_advance(v, x, h, &in, msg, sizeof msg);
            s.calls++;
            s.max_steps_call = fmax(s.max_steps_call, in.last_steps);
        }
        plant_outputs(v, x);
    }
    s.wall = now_s() - t0;
    if (out) fprintf(out, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", (double)n_samples * Ts,
                     v->pump_speed_cmd, x[X_PHI], x[X_W], x[X_P1], x[X_P2], x[X_WP], x[X_E]);
    if (s.rc) printf("      plant error: %s\n", msg);
    s.steps = in.n_steps;
    s.rejected = in.n_rejected;
    return s;
}

static RunStats run_case1(Vars *v, double Ts, double h, double T, FILE *out) {
    return run_case1_with(v, Ts, h, T, out, 0);
}

/* The step-size memory across calls (PlantIntegrator.h_first): each 1 ms call starts after a
 * jump of the command, which starts a fast pressure transient in a chamber held at the check
 * valve's opening (eigenvalue about -beta_e*K_cv/V).  Starting from the step that the last
 * call's first step allowed, instead of the last call's final proposal, avoids most rejected
 * steps; the accepted steps and the result stay as accurate (same error control).  Measured
 * with the full valve law (valve_regimes = 0), in which that transient is integrated. */
static void test_step_memory(Tally *t) {
    Vars v;
    RunStats with, without;
    defaults(&v);
    v.valve_regimes = 0; /* the full valve law: the held regime has no such transient */
    with = run_case1_with(&v, 1e-3, 1e-3, 10.0, NULL, 0);
    const double phi_with = v.angle;
    defaults(&v);
    v.valve_regimes = 0;
    without = run_case1_with(&v, 1e-3, 1e-3, 10.0, NULL, 1);
    const double phi_without = v.angle;
    printf("      case 1 / VF-PID, 10 s at h = 1 ms: rejected per call %.3f with the memory, %.3f "
           "without; accepted %.3f and %.3f\n", with.rejected / with.calls,
           without.rejected / without.calls, with.steps / with.calls, without.steps / without.calls);
    check(t, with.rc == 0 && without.rc == 0 && with.rejected < 0.6 * without.rejected,
          "first-step memory: rejected steps with / without (< 0.6)", with.rejected / without.rejected);
    check(t, with.steps + with.rejected < without.steps + without.rejected,
          "first-step memory: step attempts with / without",
          (with.steps + with.rejected) / (without.steps + without.rejected));
    /* both runs meet the same tolerance: they agree to the angle's error weight (atol x 1 rad
     * plus rtol x |phi|) times 10, the spread of the global error over 10 s */
    check(t, fabs(phi_with - phi_without) < 10.0 * (v.atol + v.rtol * fabs(phi_with)),
          "first-step memory: angle at 10 s with minus without [rad]", fabs(phi_with - phi_without));
}

/* Best of three 40 s closed-loop runs at the given tolerances; returns us per 1 ms call. */
static double time_case1(double rtol, double atol, RunStats *best) {
    Vars v;
    best->wall = 1e30;
    for (int rep = 0; rep < 3; rep++) {
        defaults(&v);
        v.rtol = rtol;
        v.atol = atol;
        RunStats s = run_case1(&v, 1e-3, 1e-3, 40.0, NULL);
        if (s.wall < best->wall) *best = s;
    }
    printf("      case 1 / VF-PID, 40 s at h = 1 ms, rtol %g atol %g: %.2f steps/call (max %.0f), "
           "%.2f rejected/call, %.2f us/call\n", rtol, atol, best->steps / best->calls, best->max_steps_call,
           best->rejected / best->calls, 1e6 * best->wall / best->calls);
    return 1e6 * best->wall / best->calls;
}

/* For information (performance figures are make bench's, docs/benchmarks.md): the defaults
 * and a tolerance 3 times tighter; both runs must succeed. */
static void test_timing(Tally *t) {
    RunStats s;
    Vars v;
    defaults(&v);
    time_case1(v.rtol, v.atol, &s);
    check(t, s.rc == 0, "case 1 closed loop at the default tolerances runs", (double)s.rc);
    time_case1(v.rtol / 3.0, v.atol / 3.0, &s);
    check(t, s.rc == 0, "case 1 closed loop at a third of them runs", (double)s.rc);
}

typedef struct Profile { int rc; double pmin, pmax, steps_per_ms, phi; } Profile;

/* Constant (or, alternate, sign-flipping every step) command u0 for T s in steps of h. */
static Profile run_profile(Vars *v, double u0, int alternate, double h, double T, const char *what) {
    double x[PLANT_NX];
    PlantIntegrator in = {0.0, 0.0, 0.0, 0.0, 0.0};
    char msg[400] = "";
    long n = lround(T / h);
    Profile r = {0, 1e300, -1e300, 0.0, 0.0};
    double t0 = now_s(), t_end = 0.0;
    v->pump_speed_cmd = u0;
    plant_initial_state(v, x);
    for (long k = 0; k < n && r.rc == 0; k++) {
        v->pump_speed_cmd = alternate && (k & 1) ? -u0 : u0;
        r.rc = plant_advance(v, x, h, &in, msg, sizeof msg);
        if (r.rc == 0) t_end = (double)(k + 1) * h;
        r.pmax = fmax(r.pmax, fmax(x[X_P1], x[X_P2]));
        r.pmin = fmin(r.pmin, fmin(x[X_P1], x[X_P2]));
    }
    double wall = now_s() - t0;
    r.steps_per_ms = in.n_steps / (t_end > 0 ? t_end * 1e3 : 1);
    r.phi = x[X_PHI];
    printf("      %s, rtol %g: rc %d, reached %.4g s, %.1f steps/ms, %.0f rejected, %.2f us per call, "
           "phi %.5g rad, p in [%.4g, %.4g] Pa%s%s\n", what, v->rtol, r.rc, t_end, r.steps_per_ms,
           in.n_rejected, 1e6 * wall / (double)n, x[X_PHI], r.pmin, r.pmax, r.rc ? "\n        " : "",
           r.rc ? msg : "");
    return r;
}

static void robustness_at(Tally *t, double rtol, double atol) {
    Vars v;
#define RESET() (defaults(&v), v.rtol = rtol, v.atol = atol)
    RESET();
    v.load_mass = 200.0; /* 98 N*m: held by the relief pressure (about 16.8 MPa) within the friction band */
    Profile r = run_profile(&v, 5000.0, 0, 1e-3, 3.0, "relief V3 open 3 s (m = 200 kg, u = 5000)");
    check(t, r.rc == 0 && r.pmax > v.p_relief, "relief open for seconds: runs, p1 > p_relief", r.pmax);
    RESET();
    v.load_mass = 2000.0; /* 981 N*m needs 168 MPa: the load falls onto the lower end stop */
    r = run_profile(&v, 5000.0, 0, 1e-3, 3.0, "heavy load falling (m = 2000 kg, u = 5000)");
    check(t, r.rc == 0 && fabs(r.phi - v.phi_min) < 0.05 && r.pmin >= v.p_cav - 1e4,
          "heavy load: sinks onto the end stop, runs, p >= p_cav - 10 kPa [steps/ms]", r.steps_per_ms);
    RESET();
    r = run_profile(&v, 1e4, 1, 1e-3, 2.0, "command +-1e4 reversing every ms (tau_m = 0)");
    check(t, r.rc == 0 && r.pmin < v.p_tank - v.p_crack && r.pmax > v.p_relief,
          "reversing command, ideal motor: runs, all valves open [steps/ms]", r.steps_per_ms);
    RESET();
    v.tau_m = 0.005;
    r = run_profile(&v, 1e4, 1, 1e-3, 2.0, "command +-1e4 reversing every ms (tau_m = 5 ms)");
    check(t, r.rc == 0, "reversing command, motor lag: runs [steps/ms]", r.steps_per_ms);
    RESET();
    r = run_profile(&v, 5000.0, 0, 1e-3, 0.1, "start at u = 5000");
    check(t, r.rc == 0 && r.pmin < v.p_tank - v.p_crack, "pump start sucks chamber 2: V6 opens, runs", r.pmin);
    RESET();
    v.init_equilibrium = 0;
    v.load_mass = 0.0;
    r = run_profile(&v, -5000.0, 0, 1e-2, 0.2, "u = -5000 from p = p_base, h = 10 ms");
    check(t, r.rc == 0 && r.pmin < v.p_tank - v.p_crack, "reverse start sucks chamber 1: V5 opens, runs", r.pmin);
#undef RESET
}

static void test_robustness(Tally *t) {
    Vars v;
    defaults(&v);
    robustness_at(t, v.rtol, v.atol);
    robustness_at(t, 1e-6, 1e-7);
}

/* Angle at 2 s of the closed loop must not depend on the plant step (same controller Ts). */
static void test_step_independence(Tally *t) {
    Vars v;
    double ang[3];
    const double hs[3] = {1e-3, 5e-4, 1e-4};
    for (int k = 0; k < 3; k++) {
        defaults(&v);
        run_case1(&v, 1e-3, hs[k], 2.0, NULL);
        ang[k] = v.angle;
    }
    double d = fmax(fabs(ang[0] - ang[1]), fabs(ang[0] - ang[2]));
    check(t, d < 1e-8, "closed loop angle at 2 s independent of plant step (1, 0.5, 0.1 ms)", d);
}

static int write_csv(int argc, char **argv) {
    if (argc < 6) { fprintf(stderr, "usage: %s csv TS H T FILE [RTOL ATOL]\n", argv[0]); return 2; }
    Vars v;
    defaults(&v);
    double Ts = atof(argv[2]), h = atof(argv[3]), T = atof(argv[4]);
    if (argc >= 8) { v.rtol = atof(argv[6]); v.atol = atof(argv[7]); }
    int to_file = strcmp(argv[5], "-") != 0; /* "-": no file, for timing */
    FILE *f = to_file ? fopen(argv[5], "w") : NULL;
    if (to_file && !f) { perror(argv[5]); return 2; }
    if (f) fprintf(f, "time,u,phi,w,p1,p2,wp,E\n");
    RunStats s = run_case1(&v, Ts, h, T, f);
    if (f) fclose(f);
    printf("%.0f calls, %.3f steps/call, %.0f rejected, %.3f us/call, rc %d, angle(T) %.12f\n", s.calls,
           s.steps / s.calls, s.rejected, 1e6 * s.wall / s.calls, s.rc, v.angle);
    return s.rc != 0;
}

/* "name=value" for a Real, Integer or Boolean variable of the table. */
static int set_by_name(Vars *v, const char *assignment) {
    const char *eq = strchr(assignment, '=');
    if (!eq) return 1;
    for (int i = 0; i < N_VARS; i++) {
        const VarInfo *vi = &VAR_TABLE[i];
        if (strlen(vi->name) != (size_t)(eq - assignment) || strncmp(vi->name, assignment, (size_t)(eq - assignment)) != 0) continue;
        char *field = (char *)v + vi->offset;
        if (vi->type == VT_Real) *(double *)field = atof(eq + 1);
        else *(int *)field = atoi(eq + 1);
        return 0;
    }
    return 1;
}

/* Open-loop replay of the command column of a csv written above, plant stepped every H. */
static int replay(int argc, char **argv) {
    if (argc < 5) { fprintf(stderr, "usage: %s replay IN H OUT [RTOL ATOL [name=value...]]\n", argv[0]); return 2; }
    FILE *in = fopen(argv[2], "r"), *out = fopen(argv[4], "w");
    if (!in || !out) { perror("replay"); return 2; }
    enum { MAXN = 500000 };
    static double tk[MAXN], uk[MAXN]; /* test program only */
    char line[1024];
    long n = 0;
    if (!fgets(line, sizeof line, in)) return 2;
    while (n < MAXN && fgets(line, sizeof line, in) && sscanf(line, "%lf,%lf", &tk[n], &uk[n]) == 2) n++;
    fclose(in);
    Vars v;
    defaults(&v);
    double h = atof(argv[3]), x[PLANT_NX];
    if (argc >= 7) { v.rtol = atof(argv[5]); v.atol = atof(argv[6]); }
    for (int i = 7; i < argc; i++)
        if (set_by_name(&v, argv[i]) != 0) { fprintf(stderr, "bad assignment %s\n", argv[i]); return 2; }
    PlantIntegrator integ = {0.0, 0.0, 0.0, 0.0, 0.0};
    char msg[400];
    int rc = 0;
    v.pump_speed_cmd = uk[0];
    plant_initial_state(&v, x);
    fprintf(out, "time,u,phi,w,p1,p2,wp,E\n");
    double t0 = now_s(), calls = 0;
    for (long k = 0; k < n && rc == 0; k++) {
        fprintf(out, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", tk[k], uk[k], x[X_PHI], x[X_W],
                x[X_P1], x[X_P2], x[X_WP], x[X_E]);
        if (k == n - 1) break;
        v.pump_speed_cmd = uk[k];
        long sub = lround((tk[k + 1] - tk[k]) / h);
        double hs = (tk[k + 1] - tk[k]) / (double)(sub > 0 ? sub : 1);
        for (long j = 0; j < (sub > 0 ? sub : 1) && rc == 0; j++, calls++) rc = plant_advance(&v, x, hs, &integ, msg, sizeof msg);
    }
    double wall = now_s() - t0;
    fclose(out);
    if (rc) fprintf(stderr, "%s\n", msg);
    printf("%.0f calls, %.3f steps/call, %.0f rejected, %.3f us/call, rc %d\n", calls, integ.n_steps / calls,
           integ.n_rejected, 1e6 * wall / calls, rc);
    return rc != 0;
}

int main(int argc, char **argv) {
    if (argc > 1 && strcmp(argv[1], "csv") == 0) return write_csv(argc, argv);
    if (argc > 1 && strcmp(argv[1], "replay") == 0) return replay(argc, argv);
    Tally t = {0, 0};
    test_lu(&t);
    test_order(&t);
    test_stiff(&t);
    test_check_hook(&t);
    test_locate_hook(&t);
    test_jacobian(&t);
    test_params(&t);
    test_initial_and_outputs(&t);
    test_robustness(&t);
    test_step_independence(&t);
    test_step_memory(&t);
    if (!getenv("VSPHS_NO_TIMING")) test_timing(&t); /* set by tests/fmu/test_c_cores.py */
    printf("%d passed, %d failed\n", t.passed, t.failed);
    return t.failed != 0;
}
