/* Prints the math-library functions the FMUs call (cbrt, tanh, expm1, exp, sin, cos) at the
 * same pseudo-random arguments, as C99 hexadecimal floats, so that the results of two
 * platforms' math libraries can be compared bit for bit (tests/fmu/test_aarch64.py).
 *
 *   libm_values N     N arguments per function, over the ranges the FMUs use them in
 *
 * Rows: "function argument result". */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* splitmix64: the same arguments on every platform, without the C library's rand() */
static double uniform(uint64_t *s) {
    uint64_t z = (*s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return (double)(z >> 11) * 0x1p-53;
}

typedef struct Fn {
    const char *name;
    double (*f)(double);
    double lo, hi;
} Fn;

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: libm_values N\n");
        return 2;
    }
    long n = atol(argv[1]);
    /* cbrt: the integrator's error-ratio step control; tanh: friction w/v_s; expm1: the
     * controller's ZOH filters (-Ts/tau); exp, sin, cos: the reference trajectories */
    const Fn fns[] = {{"cbrt", cbrt, 1e-6, 1e3}, {"tanh", tanh, -20.0, 20.0},
                      {"expm1", expm1, -5.0, 0.0}, {"exp", exp, -20.0, 5.0},
                      {"sin", sin, -100.0, 100.0}, {"cos", cos, -100.0, 100.0}};
    for (size_t k = 0; k < sizeof fns / sizeof fns[0]; k++) {
        uint64_t s = 0x5eed + k;
        for (long i = 0; i < n; i++) {
            double x = fns[k].lo + (fns[k].hi - fns[k].lo) * uniform(&s);
            printf("%s %a %a\n", fns[k].name, x, fns[k].f(x));
        }
    }
    return 0;
}
