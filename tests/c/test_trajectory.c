/* Standalone check of the reference trajectories: the analytic dx1d and d2x1d of every shape
 * against central finite differences of x1d and dx1d, away from the corners each shape
 * documents; continuity where the shape promises it.
 * Build: gcc -std=c11 -O2 -I fmu/common -I fmu/reference tests/c/test_trajectory.c
 *        fmu/reference/trajectory.c fmu/common/vartable.c -lm */
#include <math.h>
#include <stdio.h>

#include "model_api.h"
#include "trajectory.h"
#include "vartable.h"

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

/* Worst relative finite-difference mismatch of dx1d and d2x1d over t in [t0, t1] (n points),
 * skipping points within h of a corner in corners[]. */
static double fd_mismatch(const Vars *v, double t0, double t1, const double *corners, int nc) {
    const double h = 1e-5;
    double worst = 0.0, scale1 = 1e-12, scale2 = 1e-12;
    double o[3], p[3], m[3];
    for (int i = 0; i <= 4000; i++) {
        const double t = t0 + (t1 - t0) * i / 4000.0;
        trajectory_eval(v, t, o);
        scale1 = fmax(scale1, fabs(o[1]));
        scale2 = fmax(scale2, fabs(o[2]));
    }
    for (int i = 0; i <= 4000; i++) {
        const double t = t0 + (t1 - t0) * i / 4000.0;
        int near = 0;
        for (int c = 0; c < nc; c++) near |= fabs(t - corners[c]) <= 2 * h;
        if (near) continue;
        trajectory_eval(v, t, o);
        trajectory_eval(v, t + h, p);
        trajectory_eval(v, t - h, m);
        worst = fmax(worst, fabs((p[0] - m[0]) / (2 * h) - o[1]) / scale1);
        worst = fmax(worst, fabs((p[1] - m[1]) / (2 * h) - o[2]) / scale2);
    }
    return worst;
}

/* Largest jump of out[k] across t (left and right limits at distance eps). */
static double jump(const Vars *v, double t, int k) {
    double l[3], r[3];
    trajectory_eval(v, t - 1e-9, l);
    trajectory_eval(v, t + 1e-9, r);
    return fabs(r[k] - l[k]);
}

int main(void) {
    Vars d;
    vars_set_defaults(&d);
    char msg[256] = "";
    expect(check_all(&d, msg, sizeof msg) == 0, "defaults accepted");

    double o[3];
    trajectory_eval(&d, 10.0, o); /* case 1: 5 + 30*(1 - cos(pi))*(1 - exp(-10)) deg */
    const double deg = 3.14159265358979323846 / 180;
    expect(fabs(o[0] - (5 + 60 * (1 - exp(-10.0))) * deg) < 1e-15, "shape 1 defaults are case 1");

    Vars v = d; /* shape 1, the paper's case 2 in radians */
    v.amplitude = 20 * 3.14159265358979323846 / 180;
    v.omega = 0.4 * 3.14159265358979323846;
    const double c1[] = {0.0};
    double e = fd_mismatch(&v, -1.0, 20.0, c1, 1);
    printf("      shape 1 FD mismatch %.2e\n", e);
    expect(e < 1e-6, "shape 1 derivatives match finite differences");
    expect(jump(&v, 0.0, 0) < 1e-12 && jump(&v, 0.0, 1) < 1e-12 && jump(&v, 0.0, 2) < 1e-8,
           "shape 1 is C2 at t = 0");

    v = d; v.shape = TrajectoryShape_SMOOTH_STEP; v.t_start = 0.5; v.duration = 2.0;
    const double c2[] = {0.5, 2.5};
    e = fd_mismatch(&v, 0.0, 3.0, c2, 2);
    printf("      shape 2 FD mismatch %.2e\n", e);
    expect(e < 1e-6, "shape 2 derivatives match finite differences");
    expect(jump(&v, 0.5, 1) < 1e-8 && jump(&v, 0.5, 2) < 1e-6 && jump(&v, 2.5, 1) < 1e-8
               && jump(&v, 2.5, 2) < 1e-6,
           "shape 2 is C2 at both ends");

    v = d; v.shape = TrajectoryShape_RAMP; v.t_start = 0.5; v.duration = 2.0;
    e = fd_mismatch(&v, 0.0, 3.0, c2, 2);
    printf("      shape 3 FD mismatch %.2e\n", e);
    expect(e < 1e-6, "shape 3 derivatives match finite differences between the corners");
    expect(jump(&v, 0.5, 0) < 1e-8 && jump(&v, 2.5, 0) < 1e-8, "shape 3 is C0");

    v = d; v.shape = TrajectoryShape_SINE; v.t_start = 0.5; v.omega = 3.0;
    e = fd_mismatch(&v, 0.0, 5.0, c2, 1);
    printf("      shape 4 FD mismatch %.2e\n", e);
    expect(e < 1e-6, "shape 4 derivatives match finite differences");

    v = d; v.shape = TrajectoryShape_CHIRP; v.t_start = 0.5; v.duration = 4.0; v.omega = 1.0; v.omega_end = 20.0;
    const double c5[] = {0.5, 4.5};
    e = fd_mismatch(&v, 0.0, 6.0, c5, 2);
    printf("      shape 5 FD mismatch %.2e\n", e);
    expect(e < 1e-6, "shape 5 derivatives match finite differences");
    expect(jump(&v, 4.5, 0) < 1e-7 && jump(&v, 4.5, 1) < 1e-6,
           "shape 5 phase and frequency continuous at the end of the sweep");

    v = d; v.shape = TrajectoryShape_CHIRP + 1;
    expect(check_all(&v, msg, sizeof msg) != 0, msg);
    v = d; v.shape = TrajectoryShape_SMOOTH_STEP; v.duration = 0.0;
    expect(check_all(&v, msg, sizeof msg) != 0, msg);
    v = d; v.t_rise = -1.0;
    expect(check_all(&v, msg, sizeof msg) != 0, msg);
    v = d; v.omega = NAN;
    expect(check_all(&v, msg, sizeof msg) != 0, msg);

    printf("%s (%d failures)\n", failures ? "FAILED" : "PASSED", failures);
    return failures != 0;
}
