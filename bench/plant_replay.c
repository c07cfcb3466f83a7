/* The plant model alone (bench/native/plant_np.c, no FMI layer) driven by a recorded command
 * profile: the integrator's cost and accuracy at given tolerances.
 *
 *   plant_replay COMMANDS.bin STEP REPEAT OUT.bin [plant.var=value ...]
 *
 * COMMANDS.bin: n doubles, the pump speed command held over each step [t_k, t_(k+1)], on the
 * master's communication points from t0 = 0 (vsphs.engine.execution.communication_points);
 * OUT.bin gets (n + 1) rows of 5 doubles (angle, velocity, p1, p2, pump_energy; row 0 the
 * initial state) from the last run.  Prints one JSON object: the wall and CPU time of each run
 * (initialization and n steps) and the accepted internal steps. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "native/np_models.h"

enum { NCOL = 5 }; /* angle, velocity, p1, p2, pump_energy */

static double clock_s(clockid_t id) {
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double now(void) { return clock_s(CLOCK_MONOTONIC); }
static double cpu_now(void) { return clock_s(CLOCK_PROCESS_CPUTIME_ID); }

static void die(const char *what, const char *msg) {
    fprintf(stderr, "plant_replay: %s: %s\n", what, msg);
    exit(1);
}

static double *read_commands(const char *path, long *n) {
    FILE *f = fopen(path, "rb");
    if (!f) die(path, "cannot open");
    fseek(f, 0, SEEK_END);
    long bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    *n = bytes / (long)sizeof(double);
    double *u = malloc(sizeof(double) * (size_t)(*n > 0 ? *n : 1));
    if (!u || *n < 1 || fread(u, sizeof(double), (size_t)*n, f) != (size_t)*n) die(path, "cannot read");
    fclose(f);
    return u;
}

static void *make_plant(int argc, char **argv) {
    void *p = np_plant_new();
    if (!p) die("plant", "out of memory");
    for (int i = 5; i < argc; i++) {
        const char *eq = strchr(argv[i], '=');
        if (strncmp(argv[i], "plant.", 6) != 0 || !eq) die(argv[i], "expected plant.var=value");
        char var[128];
        size_t len = (size_t)(eq - argv[i] - 6);
        if (len >= sizeof var) die(argv[i], "name too long");
        memcpy(var, argv[i] + 6, len);
        var[len] = '\0';
        if (np_plant_set(p, var, strtod(eq + 1, NULL))) die(argv[i], "no such plant variable");
    }
    return p;
}

int main(int argc, char **argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: %s COMMANDS.bin STEP REPEAT OUT.bin [plant.var=value ...]\n", argv[0]);
        return 2;
    }
    long n;
    double *u = read_commands(argv[1], &n);
    const double h = strtod(argv[2], NULL);
    const int repeat = atoi(argv[3]);
    double *rows = malloc(sizeof(double) * NCOL * (size_t)(n + 1));
    if (!rows || repeat < 1 || !(h > 0.0)) die("arguments", "expected STEP > 0 and REPEAT >= 1");
    char msg[512];
    long steps = 0;
    double *cpu = malloc(sizeof(double) * (size_t)repeat);
    if (!cpu) die("arguments", "out of memory");
    printf("{\"macro_steps\": %ld, \"wall_s\": [", n);
    for (int r = 0; r < repeat; r++) {
        void *p = make_plant(argc, argv);
        const double *x[NCOL] = {np_plant_real(p, "angle"), np_plant_real(p, "velocity"),
                                 np_plant_real(p, "p1"), np_plant_real(p, "p2"),
                                 np_plant_real(p, "pump_energy")};
        double wall0 = now(), cpu0 = cpu_now();
        np_plant_set(p, "pump_speed_cmd", 0.0);
        if (np_plant_init(p, msg, sizeof msg)) die("plant", msg);
        for (int j = 0; j < NCOL; j++) rows[j] = *x[j];
        for (long k = 0; k < n; k++) {
            const double hk = np_point(0.0, h, k + 1) - np_point(0.0, h, k);
            if (np_plant_step(p, u[k], hk, msg, sizeof msg)) die("plant step", msg);
            for (int j = 0; j < NCOL; j++) rows[NCOL * (k + 1) + j] = *x[j];
        }
        cpu[r] = cpu_now() - cpu0;
        double wall = now() - wall0;
        printf("%s%.6f", r ? ", " : "", wall);
        steps = np_plant_internal_steps(p);
        np_plant_free(p);
    }
    printf("], \"cpu_s\": [");
    for (int r = 0; r < repeat; r++) printf("%s%.6f", r ? ", " : "", cpu[r]);
    printf("], \"internal_steps\": %ld}\n", steps);
    free(cpu);
    FILE *f = fopen(argv[4], "wb");
    if (!f || fwrite(rows, sizeof(double), NCOL * (size_t)(n + 1), f) != NCOL * (size_t)(n + 1)) die(argv[4], "cannot write");
    fclose(f);
    free(rows);
    free(u);
    return 0;
}
