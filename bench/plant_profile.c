/* Where the plant integrator's work goes: the plant alone (as bench/plant_replay.c) driven by a
 * recorded command profile, with the model sources compiled with -DROS_PROFILE so that
 * fmu/common/rosenbrock.c reports every evaluation of f (and of f with the Jacobian) and every
 * step attempt to the two hooks below.  The FMUs are built without them.
 *
 *   plant_profile COMMANDS.bin STEP [plant.var=value ...]
 *
 * Prints one JSON object: macro steps, evaluations of f alone and of f with the Jacobian, LU
 * factorizations, accepted and rejected steps, and per regime (below) the accepted and rejected
 * attempts and the time they covered.  An attempt from x to xnew belongs to the first regime
 * that applies to x, xnew or the segment between them:
 *   end_stop        phi beyond phi_min or phi_max
 *   valve_corner    a check valve (V5, V6) inside its rounded corner, p_cv - dp_smooth < p <
 *                   p_cv, or the pressure crossing p_cv or p_cv - dp_smooth: opening/closing
 *   valve_open      a check valve open beyond its corner (p <= p_cv - dp_smooth)
 *   relief          a relief valve open (p > p_relief)
 *   friction_zero   |w| < 4 v_s (where tanh(w/v_s) bends; 1 - tanh(4) = 7e-4) or w changing sign
 *   smooth          none of these
 * and, with valve_regimes = true (the default), before all of them
 *   valve_held      a step of the reduced system, a chamber's pressure held quasi-steady
 *                   (docs/model.md; its vector is one shorter than the full one) */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "native/np_models.h"
#include "rosenbrock.h"

enum { R_HELD, R_STOP, R_CORNER, R_OPEN, R_RELIEF, R_FRICTION, R_SMOOTH, N_REGIMES };
static const char *const REGIME[N_REGIMES] = {"valve_held", "end_stop", "valve_corner",
                                               "valve_open", "relief", "friction_zero", "smooth"};

typedef struct Profile {
    double p_cv, dp_smooth, p_relief, phi_min, phi_max, v_s; /* the plant's parameters */
    int n_full;             /* length of the full integrated vector (5, or 6 with the motor lag) */
    long f_evals, fj_evals, lu, accepted, rejected;
    long n[N_REGIMES][2];   /* [regime][accepted] attempts */
    double h[N_REGIMES][2]; /* time covered by them [s] */
} Profile;

/* the hooks cannot take a context argument: the one profile of this program */
static Profile prof;

static int crosses(double a, double b, double level) { return (a - level) * (b - level) < 0.0; }

static int regime(const double *x, const double *xn) {
    const Profile *q = &prof;
    if (x[0] < q->phi_min || x[0] > q->phi_max || xn[0] < q->phi_min || xn[0] > q->phi_max)
        return R_STOP;
    int corner = 0, open = 0;
    for (int c = 2; c <= 3; c++) {
        const double lo = q->p_cv - q->dp_smooth;
        if ((x[c] < q->p_cv && x[c] > lo) || (xn[c] < q->p_cv && xn[c] > lo)
            || crosses(x[c], xn[c], q->p_cv) || crosses(x[c], xn[c], lo))
            corner = 1;
        if (x[c] <= lo || xn[c] <= lo) open = 1;
    }
    if (corner) return R_CORNER;
    if (open) return R_OPEN;
    if (x[2] > q->p_relief || x[3] > q->p_relief || xn[2] > q->p_relief || xn[3] > q->p_relief)
        return R_RELIEF;
    if (fabs(x[1]) < 4.0 * q->v_s || fabs(xn[1]) < 4.0 * q->v_s || x[1] * xn[1] < 0.0)
        return R_FRICTION;
    return R_SMOOTH;
}

void ros_profile_eval(const RosProblem *p, int with_jacobian) {
    (void)p;
    if (with_jacobian) prof.fj_evals++;
    else prof.f_evals++;
}

void ros_profile_attempt(const RosProblem *p, const double *x, const double *xnew, double h,
                         double err, int accepted, int lu_failed) {
    (void)p, (void)err;
    prof.lu++;
    (void)lu_failed;
    if (accepted) prof.accepted++;
    else prof.rejected++;
    const int r = p->n < prof.n_full ? R_HELD : regime(x, xnew);
    prof.n[r][accepted != 0]++;
    prof.h[r][accepted != 0] += h;
}

static void die(const char *what, const char *msg) {
    fprintf(stderr, "plant_profile: %s: %s\n", what, msg);
    exit(1);
}

static double param(void *p, const char *name) {
    const double *v = np_plant_real(p, name);
    if (!v) die(name, "no such plant variable");
    return *v;
}

int main(int argc, char **argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: %s COMMANDS.bin STEP [plant.var=value ...]\n", argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[1], "rb");
    if (!f) die(argv[1], "cannot open");
    fseek(f, 0, SEEK_END);
    long n = ftell(f) / (long)sizeof(double);
    fseek(f, 0, SEEK_SET);
    double *u = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
    if (!u || n < 1 || fread(u, sizeof(double), (size_t)n, f) != (size_t)n) die(argv[1], "cannot read");
    fclose(f);
    const double h = strtod(argv[2], NULL);
    if (!(h > 0.0)) die("STEP", "expected > 0");
    void *p = np_plant_new();
    if (!p) die("plant", "out of memory");
    for (int i = 3; i < argc; i++) {
        const char *eq = strchr(argv[i], '=');
        char var[128];
        size_t len = eq ? (size_t)(eq - argv[i] - 6) : 0;
        if (strncmp(argv[i], "plant.", 6) != 0 || !eq || len >= sizeof var) die(argv[i], "expected plant.var=value");
        memcpy(var, argv[i] + 6, len);
        var[len] = '\0';
        if (np_plant_set(p, var, strtod(eq + 1, NULL))) die(argv[i], "no such plant variable");
    }
    prof.p_cv = param(p, "p_tank") - param(p, "p_crack");
    prof.dp_smooth = param(p, "dp_smooth");
    prof.p_relief = param(p, "p_relief");
    prof.phi_min = param(p, "phi_min");
    prof.phi_max = param(p, "phi_max");
    prof.v_s = param(p, "v_s");
    prof.n_full = param(p, "tau_m") > 0.0 ? 6 : 5;
    char msg[512];
    np_plant_set(p, "pump_speed_cmd", 0.0);
    if (np_plant_init(p, msg, sizeof msg)) die("plant", msg);
    for (long k = 0; k < n; k++) {
        const double hk = np_point(0.0, h, k + 1) - np_point(0.0, h, k);
        if (np_plant_step(p, u[k], hk, msg, sizeof msg)) die("plant step", msg);
    }
    np_plant_free(p);
    printf("{\"macro_steps\": %ld, \"f_evals\": %ld, \"fj_evals\": %ld, \"lu\": %ld, "
           "\"accepted\": %ld, \"rejected\": %ld, \"regimes\": {", n, prof.f_evals, prof.fj_evals,
           prof.lu, prof.accepted, prof.rejected);
    for (int r = 0; r < N_REGIMES; r++)
        printf("%s\"%s\": {\"accepted\": %ld, \"rejected\": %ld, \"time_s\": %.9g}", r ? ", " : "",
               REGIME[r], prof.n[r][1], prof.n[r][0], prof.h[r][1]);
    printf("}}\n");
    free(u);
    return 0;
}
