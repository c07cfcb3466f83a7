/* CPU time of one controller sample (controller_sample, the FMI-free core) per observer
 * discretization and number of sub-steps, on a moving reference with a velocity reversal and a
 * hold, for docs/controller.md's convergence table.  Run by bench/observer_cost.py.
 *
 *   observer_cost DISCRETIZATION SUBSTEPS MODE SAMPLES   ->  prints "ns_per_sample <x>" */
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include <time.h>

#include "controller.h"

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: observer_cost DISCRETIZATION SUBSTEPS MODE SAMPLES\n");
        return 2;
    }
    Vars v;
    vars_set_defaults(&v);
    v.discretization = atoi(argv[1]);
    v.observer_substeps = atoi(argv[2]);
    v.mode = atoi(argv[3]);
    const long n = atol(argv[4]);
    char msg[256];
    if (controller_check_params(&v, msg, sizeof msg)) {
        fprintf(stderr, "%s\n", msg);
        return 2;
    }
    enum { N_IN = 4096 };
    static double y[N_IN], x1d[N_IN], dx1d[N_IN];
    for (int i = 0; i < N_IN; i++) { /* 4.096 s: a sine through two reversals, 1 mrad of noise */
        const double t = i * 1e-3;
        x1d[i] = 0.5 + 0.3 * sin(1.5 * t);
        dx1d[i] = 0.45 * cos(1.5 * t);
        y[i] = x1d[i] + 1e-3 * sin(37.0 * t);
    }
    ControllerState s;
    controller_reset(&s);
    double sink = 0.0;
    const clock_t c0 = clock();
    for (long k = 0; k < n; k++) {
        const int i = (int)(k % N_IN);
        if (controller_sample(&s, &v, y[i], x1d[i], dx1d[i], msg, sizeof msg) != CONTROLLER_OK) {
            fprintf(stderr, "sample %ld: %s\n", k, msg);
            return 1;
        }
        sink += s.out.pump_speed_cmd;
    }
    const double cpu = (double)(clock() - c0) / CLOCKS_PER_SEC;
    printf("ns_per_sample %.1f checksum %.17g\n", 1e9 * cpu / (double)n, sink);
    return 0;
}
