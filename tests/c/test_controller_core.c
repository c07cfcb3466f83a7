/* Standalone check of the controller core (no FMI):
 *   1. parameter checks and the chamber-volume guard;
 *   2. forward-Euler stability of eso.c's and dob.c's error dynamics at w*Ts = 1.99 and 2.01;
 *   3. closed loop with an independent simulation of docs/controller.md's nominal x1, x2, x3 model (RK4,
 *      100 sub-steps per sample, u held) under constant d1, d2: observer errors and tracking;
 *   4. wall time per controller_sample in each mode;
 *   5. the sample count at the ends of the elapsed-time range (no open-ended loop).
 * Build: gcc -std=c11 -O2 -I fmu/common -I fmu/controller tests/c/test_controller_core.c
 *        fmu/controller/{nominal,eso,dob,dsc,pid,controller}.c fmu/common/vartable.c -lm */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "model_api.h"
#include "controller.h"
#include "vartable.h"

#define PI 3.14159265358979323846

/* The declared ranges (variables.def) and the model's rules between parameters: the
 * model API's check, the one the FMU makes. */
static int check_all(const Vars *v, char *msg, size_t len) {
    return model_validate(v, msg, len);
}

static int failures = 0;

static void expect(int ok, const char *what) {
    printf("%s  %s\n", ok ? "ok  " : "FAIL", what);
    if (!ok) failures++;
}

/* ---- 1. parameter checks and guard ---- */

static void expect_rejected(const char *what, Vars v) {
    char msg[256] = "";
    const int bad = check_all(&v, msg, sizeof msg);
    printf("%s  rejects %-22s -> \"%s\"\n", bad ? "ok  " : "FAIL", what, msg);
    if (!bad) failures++;
}

static void test_params(void) {
    Vars d;
    vars_set_defaults(&d);
    char msg[256] = "";
    expect(check_all(&d, msg, sizeof msg) == 0, "defaults accepted");
    Vars v = d; v.mode = ControllerMode_VF_PID + 1; expect_rejected("mode = 4", v);
    v = d; v.Ts = 0.0; expect_rejected("Ts = 0", v);
    v = d; v.discretization = ObserverDiscretization_REFERENCE_EULER; v.tau1 = 5e-4; expect_rejected("tau1 < Ts (forward Euler)", v);
    v = d; v.tau1 = 0.0; expect_rejected("tau1 = 0 (ZOH filter)", v);
    v = d; v.tau1 = 5e-4;
    expect(controller_check_params(&v, msg, sizeof msg) == 0, "tau1 < Ts accepted by the ZOH filter");
    v = d; v.k2 = NAN; expect_rejected("k2 = NaN", v);
    v = d; v.discretization = ObserverDiscretization_REFERENCE_EULER; v.omega1 = 2000.0; expect_rejected("omega1*Ts = 2 (forward Euler)", v);
    v = d; v.discretization = ObserverDiscretization_EULER_SUBSTEPS; v.observer_substeps = 1; v.omega2 = 2500.0; expect_rejected("omega2*Ts = 2.5 (forward Euler)", v);
    v = d; v.discretization = ObserverDiscretization_REFERENCE_EULER - 1; expect_rejected("discretization = 0", v);
    v = d; v.discretization = ObserverDiscretization_REFERENCE_EULER; v.observer_substeps = 2; expect_rejected("substeps with discretization 1", v);
    v = d; v.nom_D_P = 0.0; expect_rejected("nom_D_P = 0", v);
    v = d; v.nom_C_t = -1e-12; expect_rejected("nom_C_t < 0", v);
    v = d; v.omega1 = 1999.0; v.omega2 = 1999.0;
    expect(check_all(&v, msg, sizeof msg) == 0, "omega*Ts = 1.999 accepted");

    ControllerState s, before;
    controller_reset(&s);
    before = s;
    const ControllerStatus st = controller_sample(&s, &d, 10.0, 0.0, 0.0, msg, sizeof msg);
    printf("      guard: \"%s\"\n", msg);
    expect(st == CONTROLLER_OUTSIDE_TRAVEL && memcmp(&s, &before, sizeof s) == 0,
           "y = 10 rad (V2 < 0) flagged, state unchanged");
    expect(controller_sample(&s, &d, NAN, 0.0, 0.0, msg, sizeof msg) == CONTROLLER_BAD_INPUT,
           "y = NaN flagged");
}

/* ---- 2. Euler stability of the observers' error dynamics, on the real eso.c and dob.c ---- */

/* A nominal model whose f2, f3 and (with u = 0) g3*u vanish: the observers' estimation errors
 * then follow exactly their error polynomials (s + w1)^4 and (s + w2)^2, stepped by forward
 * Euler, so these checks see the gains written in eso.c and dob.c. */
static NominalModel linear_nominal(void) {
    NominalModel nom = {0};
    nom.v_s = 1.0;
    nom.beta_e = 1.0;
    nom.V01 = nom.V02 = 1.0;
    nom.D_A = 1e-6;
    return nom;
}

/* max of the scaled estimation errors after n steps of eso_advance at w1*Ts = w_Ts, for a
 * measured angle that sits at y = 1 (x2 = x3 = xe1 = 0) and an observer started at 0. */
static double eso_error_after(double w_Ts, int n) {
    const NominalModel nom = linear_nominal();
    const double Ts = 1e-3, w1 = w_Ts / Ts;
    Eso o = {0};
    for (int k = 0; k < n; k++) eso_advance(&o, &nom, w1, Ts, 1.0, 0.0);
    return fmax(fmax(fabs(1.0 - o.x1h), fabs(o.x2h) * Ts),
                fmax(fabs(o.x3h) * Ts * Ts, fabs(o.xe1h) * Ts * Ts * Ts));
}

/* the same for dob_advance at w2*Ts = w_Ts with x2h = 1, x3h = 0 held (z2 -> 1, xe2h -> 0) */
static double dob_error_after(double w_Ts, int n) {
    const NominalModel nom = linear_nominal();
    const double Ts = 1e-3, w2 = w_Ts / Ts;
    Dob d = {0};
    for (int k = 0; k < n; k++) dob_advance(&d, &nom, w2, Ts, 1.0, 0.0);
    return fmax(fabs(1.0 - d.z2), fabs(d.xe2h) * Ts);
}

static void test_euler_bounds(void) {
    const int n = 20000;
    const double e_lo = eso_error_after(1.99, n), e_hi = eso_error_after(2.01, n);
    const double d_lo = dob_error_after(1.99, n), d_hi = dob_error_after(2.01, n);
    const double d_mid = dob_error_after(1.0, 50);
    printf("      eso.c |e| after %d steps: w1*Ts=1.99 -> %.3g, 2.01 -> %.3g\n", n, e_lo, e_hi);
    printf("      dob.c |e| after %d steps: w2*Ts=1.99 -> %.3g, 2.01 -> %.3g; w2*Ts = 1: %.3g "
           "after 50\n", n, d_lo, d_hi, d_mid);
    expect(e_lo < 1e-6 && e_hi > 1e6, "ESO Euler stable below w1*Ts = 2, unstable above (eso.c)");
    expect(d_lo < 1e-6 && d_hi > 1e6, "DOB Euler stable below w2*Ts = 2, unstable above (dob.c)");
    /* at w2*Ts = 1 forward Euler of (s + w2)^2 is deadbeat: exact after 2 steps */
    expect(d_mid < 1e-12, "DOB error polynomial is (s + w2)^2: deadbeat at w2*Ts = 1 (dob.c)");
}

/* ---- 3. closed loop on the nominal model ---- */

typedef struct Plant { double x1, x2, x3; } Plant;
typedef struct Nom { double J, D_A, B, A_f, beta_e, C_t, V01, V02, D_P, v_s, d1, d2; } Nom;

static Nom nom_from(const Vars *v, double d1, double d2) {
    return (Nom){v->nom_J_A, v->nom_D_A, v->nom_B, v->nom_A_f, v->nom_beta_e, v->nom_C_t,
                 v->nom_V01, v->nom_V02, v->nom_D_P, v->v_s, d1, d2};
}

static double G_of(const Nom *p, double x1) {
    return p->beta_e / (p->V01 + p->D_A * x1) + p->beta_e / (p->V02 - p->D_A * x1);
}

static Plant deriv(const Nom *p, Plant x, double u) {
    const double G = G_of(p, x.x1);
    return (Plant){x.x2,
                   x.x3 - p->B / p->J * x.x2 - p->A_f / p->J * tanh(x.x2 / p->v_s) + p->d1,
                   G * p->D_A * p->D_P / p->J * u - G * (p->C_t * x.x3 + p->D_A * p->D_A / p->J * x.x2)
                       + p->d2};
}

static Plant axpy(Plant x, double h, Plant k) {
    return (Plant){x.x1 + h * k.x1, x.x2 + h * k.x2, x.x3 + h * k.x3};
}

static void rk4(const Nom *p, Plant *x, double u, double h) {
    const Plant k1 = deriv(p, *x, u), k2 = deriv(p, axpy(*x, h / 2, k1), u);
    const Plant k3 = deriv(p, axpy(*x, h / 2, k2), u), k4 = deriv(p, axpy(*x, h, k3), u);
    x->x1 += h / 6 * (k1.x1 + 2 * k2.x1 + 2 * k3.x1 + k4.x1);
    x->x2 += h / 6 * (k1.x2 + 2 * k2.x2 + 2 * k3.x2 + k4.x2);
    x->x3 += h / 6 * (k1.x3 + 2 * k2.x3 + 2 * k3.x3 + k4.x3);
}

/* Reference: the paper's family (shape 1) or a smooth step held afterwards (shape 2). */
static void reference(int shape, double t, double *x1d, double *dx1d) {
    const double deg = PI / 180.0;
    if (shape == 1) {
        const double w = 0.1 * PI, A = 30 * deg, c = 1 - cos(w * t), r = 1 - exp(-t);
        *x1d = 5 * deg + A * c * r;
        *dx1d = A * (w * sin(w * t) * r + c * exp(-t));
    } else {
        const double s = t < 1 ? t : 1, D = 1.0, A = 30 * deg;
        *x1d = 5 * deg + A * s * s * s * (10 - 15 * s + 6 * s * s);
        *dx1d = A * 30 * s * s * (1 - s) * (1 - s) / D;
    }
}

typedef struct LoopStats {
    double e1, x2, x3, xe1, xe2;  /* max errors in the window */
    double x2_end, x3_end, xe1_end, xe2_end, xe1_target;  /* errors at t_end */
} LoopStats;

/* Closed loop with controller and nominal plant sharing v_s.  Errors against what docs/controller.md
 * converge to under constant d1, d2: x2_hat -> x2, x3_hat -> x3 + d1 (the ESO's x2 channel has
 * no d1 term, so x3h absorbs it), xe1_hat -> d2 + G(x1)*C_t*d1, xe2_hat -> 0. */
static LoopStats closed_loop(int mode, int shape, double v_s, double d1, double d2, double t_end,
                             double t_from) {
    Vars v;
    vars_set_defaults(&v);
    v.mode = mode;
    v.v_s = v_s;
    const Nom p = nom_from(&v, d1, d2);
    ControllerState s;
    controller_reset(&s);
    double x1d, dx1d;
    reference(shape, 0.0, &x1d, &dx1d);
    Plant x = {x1d, 0.0, -d1};
    LoopStats m = {0};
    char msg[256];
    const long n = (long)(t_end / v.Ts + 0.5);
    for (long k = 0; k <= n; k++) {
        const double t = k * v.Ts;
        reference(shape, t, &x1d, &dx1d);
        if (controller_sample(&s, &v, x.x1, x1d, dx1d, msg, sizeof msg) != CONTROLLER_OK) {
            printf("      sample %ld: %s\n", k, msg);
            m.e1 = INFINITY;
            return m;
        }
        const ControllerOutputs *o = &s.out;
        m.xe1_target = d2 + G_of(&p, x.x1) * p.C_t * d1;
        m.x2_end = fabs(o->x2_hat - x.x2);
        m.x3_end = fabs(o->x3_hat - (x.x3 + d1));
        m.xe1_end = fabs(o->xe1_hat - m.xe1_target);
        m.xe2_end = fabs(o->xe2_hat);
        if (t >= t_from) {
            m.e1 = fmax(m.e1, fabs(o->e1));
            m.x2 = fmax(m.x2, m.x2_end);
            m.x3 = fmax(m.x3, m.x3_end);
            m.xe1 = fmax(m.xe1, m.xe1_end);
            m.xe2 = fmax(m.xe2, m.xe2_end);
        }
        for (int j = 0; j < 100; j++) rk4(&p, &x, s.out.pump_speed_cmd, v.Ts / 100);
    }
    return m;
}

static void print_stats(const char *label, LoopStats m, int observers) {
    printf("      %-40s max|e1| %.2e rad", label, m.e1);
    if (observers)
        printf("  max|x2h-x2| %.2e rad/s  |x3h-(x3+d1)| %.2e rad/s2  |xe1h-(d2+G*Ct*d1)| %.2e "
               "rad/s3 (target %.3g)  |xe2h| %.2e rad/s2",
               m.x2, m.x3, m.xe1, m.xe1_target, m.xe2);
    printf("\n");
}

static void test_closed_loop(void) {
    const double d1 = -30.0, d2 = 1e4; /* rad/s^2, rad/s^3 */
    const char *names[4] = {"", "DESO", "SESO", "VF-PID"};
    char label[96];
    for (int mode = ControllerMode_DESO_OFRBC; mode <= ControllerMode_VF_PID; mode++) {
        snprintf(label, sizeof label, "%s, v_s=0.01, case 1, 10..40 s:", names[mode]);
        const LoopStats m = closed_loop(mode, 1, 0.01, d1, d2, 40.0, 10.0);
        print_stats(label, m, mode != ControllerMode_VF_PID);
        expect(m.e1 < (mode == ControllerMode_VF_PID ? 0.1 : 0.035), "tracks the case-1 trajectory (defaults)");
    }
    for (int mode = ControllerMode_DESO_OFRBC; mode <= ControllerMode_SESO_OFRBC; mode++) {
        snprintf(label, sizeof label, "%s, v_s=0.01, step, hold 4..5 s:", names[mode]);
        print_stats(label, closed_loop(mode, 2, 0.01, d1, d2, 5.0, 4.0), 1);
    }
    for (int mode = ControllerMode_DESO_OFRBC; mode <= ControllerMode_SESO_OFRBC; mode++) {
        snprintf(label, sizeof label, "%s, v_s=0.5, case 1, 10..40 s:", names[mode]);
        const LoopStats m = closed_loop(mode, 1, 0.5, d1, d2, 40.0, 10.0);
        print_stats(label, m, 1);
        expect(m.x2 < 0.02 && m.x3 < 20.0, "x2_hat, x3_hat track x2, x3 + d1");
    }
    for (int mode = ControllerMode_DESO_OFRBC; mode <= ControllerMode_SESO_OFRBC; mode++) {
        const LoopStats m = closed_loop(mode, 2, 0.5, d1, d2, 150.0, 1e9);
        printf("      %s, v_s=0.5, step, at t = 150 s: |x2h-x2| %.2e  |x3h-(x3+d1)| %.2e  "
               "|xe1h-(d2+G*Ct*d1)| %.2e (target %.4g)  |xe2h| %.2e\n",
               names[mode], m.x2_end, m.x3_end, m.xe1_end, m.xe1_target, m.xe2_end);
        expect(m.x2_end < 1e-4 && m.x3_end < 0.1 && m.xe1_end < 1e-2 * fabs(m.xe1_target)
                   && m.xe2_end < 1e-2,
               "observers converge at rest under constant d1, d2");
    }
}

/* ---- 4. timing ---- */

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static void test_timing(void) {
    enum { N_IN = 4096 };
    double y[N_IN], x1d[N_IN], dx1d[N_IN];
    for (int i = 0; i < N_IN; i++) { /* 4.096 s of a moving reference, 1 mrad of noise */
        const double t = i * 1e-3;
        x1d[i] = 0.5 + 0.3 * sin(1.5 * t);
        dx1d[i] = 0.45 * cos(1.5 * t);
        y[i] = x1d[i] + 1e-3 * sin(37.0 * t);
    }
    const long n = 200000;
    for (int mode = ControllerMode_DESO_OFRBC; mode <= ControllerMode_VF_PID; mode++) {
        Vars v;
        vars_set_defaults(&v);
        v.mode = mode;
        ControllerState s;
        controller_reset(&s);
        char msg[256];
        double sink = 0.0;
        const double t0 = now();
        for (long k = 0; k < n; k++) {
            const int i = (int)(k % N_IN);
            controller_sample(&s, &v, y[i], x1d[i], dx1d[i], msg, sizeof msg);
            sink += s.out.pump_speed_cmd;
        }
        const double dt = (now() - t0) / (double)n;
        printf("      mode %d: %.1f ns per controller_sample (mean of %ld; checksum %.6g)\n", mode,
               1e9 * dt, n, sink);
        /* a sample must fit well inside Ts = 1 ms on one core: 5 % of it for the observers'
         * 32 ROS2 sub-steps (measured about 13 us), 1 us for VF-PID */
        expect(dt < (mode == ControllerMode_VF_PID ? 1e-6 : 5e-5), "controller_sample well inside its sample period");
    }
}

/* ---- 5. the sample count at the ends of the elapsed-time range ---- */

/* A state at elapsed time e with the sample count it implies, built by a one-sample step from
 * a state just before it (so each count comes from the model, not from this test). */
static void test_sample_count_bounds(void) {
    Vars v;
    vars_set_defaults(&v);
    ModelState s;
    char msg[512];
    expect(model_start(&s, &v, 0.0, msg, sizeof msg) != MODEL_ERROR, "controller starts");
    /* far along: elapsed time 2^45 Ts (1100 years at 1 ms), n_samples as the model counts */
    s.elapsed_hi = 35184372088832.0 * v.Ts;
    s.elapsed_lo = 0.0;
    s.c.n_samples = 35184372088832ull;
    ModelStatus st = model_advance(&s, &v, s.elapsed_hi, v.Ts, msg, sizeof msg);
    printf("      %s\n", msg);
    expect(st == MODEL_OK && s.c.n_samples == 35184372088833ull,
           "at 2^45 samples a step of Ts takes exactly one sample");
    /* beyond the bound, or not a number: refused at once, no loop */
    const double bad[] = {1e300, 70368744177664.0 * v.Ts, INFINITY, NAN, -1.0};
    for (int i = 0; i < 5; i++) {
        ModelState f = s;
        f.elapsed_hi = bad[i];
        msg[0] = '\0';
        st = model_advance(&f, &v, 0.0, v.Ts, msg, sizeof msg);
        printf("      elapsed_hi = %g: \"%s\"\n", bad[i], msg);
        expect(st == MODEL_ERROR && strstr(msg, "expected a finite time of fewer than") != NULL,
               "an elapsed time beyond 2^46 samples or not finite is refused");
    }
    /* a count ahead of the elapsed time is refused, not wrapped round */
    ModelState f = s;
    f.c.n_samples += 10;
    st = model_advance(&f, &v, 0.0, v.Ts, msg, sizeof msg);
    expect(st == MODEL_ERROR && strstr(msg, "expected no more than the") != NULL,
           "a sample count ahead of the elapsed time is refused");
}

int main(void) {
    test_sample_count_bounds();
    test_params();
    test_euler_bounds();
    test_closed_loop();
    if (!getenv("VSPHS_NO_TIMING")) test_timing(); /* set by tests/fmu/test_c_cores.py */
    printf("%s (%d failures)\n", failures ? "FAILED" : "PASSED", failures);
    return failures != 0;
}
