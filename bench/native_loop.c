/* The native limit: the closed loop of the three models (reference -> controller -> plant) with
 * no FMI layer and no master, the model sources linked straight in (bench/native/<model>_np.c
 * wraps each model; bench/native.py builds this program).  The same semantics as the master
 * (vsphs/engine/execution.py, docs/cli.md, coupling): communication points t_k as communication_points
 * (whole nanoseconds: (t0_ns + k*h_ns)/1e9), each step t_{k+1} - t_k long; Gauss-Seidel with
 * the controller first (its command drives the plant over [t_k, t_k + h]) or Jacobi (every
 * model steps on the values of t_k); initialization as the master's: initialize, feed every
 * connected input from its producer's initial output, initialize again.
 *
 *   native_loop START STOP STEP gauss-seidel|jacobi REPEAT [--out FILE] [fmu.var=value ...]
 *
 * fmu is plant, controller or reference; value a number (Booleans 0 or 1).  Runs the loop
 * REPEAT times (fresh models each time) and prints one JSON object with the wall time of each
 * run (initialization + loop).  --out writes, for the last run, (n + 1) rows of 3 doubles
 * (plant.angle, controller.pump_speed_cmd, reference.angle_ref; row 0 after initialization,
 * row k after the step ending at t_k) in the machine's byte order. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "native/np_models.h"

typedef struct Loop {
    void *plant, *ctl, *ref;
    const double *angle, *angle_meas, *cmd, *x1d, *dx1d;
} Loop;

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void die(const char *what, const char *msg) {
    fprintf(stderr, "native_loop: %s: %s\n", what, msg);
    exit(1);
}

static const double *real_or_die(const double *p, const char *name) {
    if (!p) die(name, "no such Real variable");
    return p;
}

static void setup(Loop *L, int argc, char **argv, int first_assignment) {
    L->plant = np_plant_new();
    L->ctl = np_controller_new();
    L->ref = np_reference_new();
    if (!L->plant || !L->ctl || !L->ref) die("setup", "out of memory");
    for (int i = first_assignment; i < argc; i++) {
        char fmu[64];
        const char *dot = strchr(argv[i], '.'), *eq = strchr(argv[i], '=');
        if (!dot || !eq || dot > eq || (size_t)(dot - argv[i]) >= sizeof fmu) die(argv[i], "expected fmu.var=value");
        memcpy(fmu, argv[i], (size_t)(dot - argv[i]));
        fmu[dot - argv[i]] = '\0';
        char var[128];
        size_t n = (size_t)(eq - dot - 1);
        if (n >= sizeof var) die(argv[i], "name too long");
        memcpy(var, dot + 1, n);
        var[n] = '\0';
        double value = strtod(eq + 1, NULL);
        int rc = !strcmp(fmu, "plant")        ? np_plant_set(L->plant, var, value)
                 : !strcmp(fmu, "controller") ? np_controller_set(L->ctl, var, value)
                 : !strcmp(fmu, "reference")  ? np_reference_set(L->ref, var, value)
                                              : 1;
        if (rc) die(argv[i], "unknown FMU or variable");
    }
    L->angle = real_or_die(np_plant_real(L->plant, "angle"), "plant.angle");
    L->angle_meas = real_or_die(np_plant_real(L->plant, "angle_meas"), "plant.angle_meas");
    L->cmd = real_or_die(np_controller_real(L->ctl, "pump_speed_cmd"), "controller.pump_speed_cmd");
    L->x1d = real_or_die(np_reference_real(L->ref, "angle_ref"), "reference.angle_ref");
    L->dx1d = real_or_die(np_reference_real(L->ref, "angle_ref_der"), "reference.angle_ref_der");
}

static void initialize(Loop *L, double t0) {
    char msg[512];
    for (int pass = 0; pass < 2; pass++) {
        if (np_reference_init(L->ref, t0, msg, sizeof msg)) die("reference", msg);
        if (np_controller_init(L->ctl, t0, msg, sizeof msg)) die("controller", msg);
        if (np_plant_init(L->plant, msg, sizeof msg)) die("plant", msg);
        if (pass == 0) { /* the connected inputs from the initial outputs */
            np_plant_set(L->plant, "pump_speed_cmd", *L->cmd);
            np_controller_set(L->ctl, "angle_meas", *L->angle_meas);
            np_controller_set(L->ctl, "angle_ref", *L->x1d);
            np_controller_set(L->ctl, "angle_ref_der", *L->dx1d);
        }
    }
}

static void record(const Loop *L, double *row) {
    row[0] = *L->angle;
    row[1] = *L->cmd;
    row[2] = *L->x1d;
}

/* Communication point k, as vsphs.engine.execution.communication_points. */
/* One run; returns its wall time.  rows: (n + 1)*3 doubles. */
static double run(Loop *L, double t0, double h, long n, int jacobi, double *rows) {
    char msg[512];
    double wall0 = now();
    initialize(L, t0);
    record(L, rows);
    for (long k = 0; k < n; k++) {
        const double t = np_point(t0, h, k), hk = np_point(t0, h, k + 1) - t;
        const double u_held = *L->cmd; /* Jacobi: the plant steps on the command of t_k */
        if (np_controller_step(L->ctl, *L->angle_meas, *L->x1d, *L->dx1d, t, hk, msg, sizeof msg)) {
            fprintf(stderr, "native_loop: controller at t = %.17g: %s\n", t, msg);
            exit(1);
        }
        np_reference_step(L->ref, t, hk);
        if (np_plant_step(L->plant, jacobi ? u_held : *L->cmd, hk, msg, sizeof msg)) {
            fprintf(stderr, "native_loop: plant at t = %.17g: %s\n", t, msg);
            exit(1);
        }
        record(L, rows + 3 * (k + 1));
    }
    return now() - wall0;
}

int main(int argc, char **argv) {
    int first = 6;
    const char *out = NULL;
    if (argc >= 8 && !strcmp(argv[6], "--out")) {
        out = argv[7];
        first = 8;
    }
    if (argc < 6) {
        fprintf(stderr, "usage: %s START STOP STEP gauss-seidel|jacobi REPEAT [--out FILE] [fmu.var=value ...]\n", argv[0]);
        return 2;
    }
    const double t0 = strtod(argv[1], NULL), stop = strtod(argv[2], NULL), h = strtod(argv[3], NULL);
    const int jacobi = !strcmp(argv[4], "jacobi");
    if (!jacobi && strcmp(argv[4], "gauss-seidel")) die(argv[4], "expected gauss-seidel or jacobi");
    const int repeat = atoi(argv[5]);
    const long n = lround((stop - t0) / h);
    if (!(h > 0.0) || n < 1 || repeat < 1) die("arguments", "expected STEP > 0, STOP > START, REPEAT >= 1");
    double *rows = malloc(sizeof(double) * 3 * (size_t)(n + 1));
    if (!rows) die("rows", "out of memory");
    printf("{\"macro_steps\": %ld, \"coupling\": \"%s\", \"wall_s\": [", n, argv[4]);
    for (int r = 0; r < repeat; r++) {
        Loop L;
        setup(&L, argc, argv, first);
        double wall = run(&L, t0, h, n, jacobi, rows);
        printf("%s%.6f", r ? ", " : "", wall);
        np_plant_free(L.plant);
        np_controller_free(L.ctl);
        np_reference_free(L.ref);
    }
    printf("], \"final_angle\": %.17g}\n", rows[3 * n]);
    if (out) {
        FILE *f = fopen(out, "wb");
        if (!f || fwrite(rows, sizeof(double), 3 * (size_t)(n + 1), f) != 3 * (size_t)(n + 1)) die(out, "cannot write");
        fclose(f);
    }
    free(rows);
    return 0;
}
