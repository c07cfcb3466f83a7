/* A master that keeps its time as t += h (the way many hand-written masters do), driving the
 * controller FMU binary through fmi2DoStep (tests/fmu/test_state_and_time_base.py):
 *
 *   accumulated_master LIBRARY.so GUID T0 STEPS
 *
 * h = Ts = 1e-3 s, starting at T0.  The controller runs VF-PID with only the derivative term
 * (KD = 1, KP = KI = KV = 0) on an error that alternates between +0.1 and -0.1 rad from one
 * step to the next, so each sample's command is KD*(e - e_prev)/Ts = +-200 rad/s with the sign
 * of the step's error: a step that executes two samples ends with u = 0 (the second sample
 * sees e = e_prev), a step that executes none keeps the previous sign.  Every step's command
 * is checked; the program prints the count of wrong steps and the drift of the accumulated t
 * from T0 + k*h, and exits 0 only if no step was wrong and every call returned fmi2OK. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_binary.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)name, (void)category;
    if (status < fmi2Warning) return;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[status %d] ", (int)status);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

#define FN(type, name) type *name; if (!FMU_BINARY_LOAD(lib, name, #name)) return 2;

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: %s LIBRARY.so GUID T0 STEPS\n", argv[0]);
        return 2;
    }
    void *lib = fmu_binary_open(argv[1]);
    if (!lib) return 2;
    FN(fmi2InstantiateTYPE, fmi2Instantiate)
    FN(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    FN(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    FN(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    FN(fmi2SetIntegerTYPE, fmi2SetInteger)
    FN(fmi2SetRealTYPE, fmi2SetReal)
    FN(fmi2GetRealTYPE, fmi2GetReal)
    FN(fmi2DoStepTYPE, fmi2DoStep)
    FN(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    const double t0 = strtod(argv[3], NULL), h = 1e-3;
    const long steps = strtol(argv[4], NULL, 10);
    /* value references of fmu/controller/variables.def */
    const fmi2ValueReference vr_mode = 100, vr_in[3] = {1, 2, 3}, vr_u = 10;
    const fmi2ValueReference vr_gains[4] = {110, 111, 112, 113}; /* KP, KI, KD, KV */
    const fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("accumulated", fmi2CoSimulation, argv[2], NULL, &cb,
                                      fmi2False, fmi2False);
    if (!c) return 2;
    const fmi2Integer pid = 3;
    const fmi2Real gains[4] = {0.0, 0.0, 1.0, 0.0};
    int ok = fmi2SetInteger(c, &vr_mode, 1, &pid) == fmi2OK &&
             fmi2SetReal(c, vr_gains, 4, gains) == fmi2OK &&
             fmi2SetupExperiment(c, fmi2False, 0.0, t0, fmi2False, 0.0) == fmi2OK &&
             fmi2EnterInitializationMode(c) == fmi2OK && fmi2ExitInitializationMode(c) == fmi2OK;
    if (!ok) {
        fprintf(stderr, "initialization failed\n");
        return 1;
    }
    long wrong = 0, first_wrong = -1;
    double t = t0, max_drift = 0.0;
    for (long k = 0; k < steps && ok; k++) {
        const double e = (k % 2 == 0) ? 0.1 : -0.1; /* e = x1d - y with y = 0 */
        const fmi2Real in[3] = {0.0, e, 0.0};
        ok = fmi2SetReal(c, vr_in, 3, in) == fmi2OK && fmi2DoStep(c, t, h, fmi2True) == fmi2OK;
        fmi2Real u = 0.0;
        ok = ok && fmi2GetReal(c, &vr_u, 1, &u) == fmi2OK;
        /* the first sample has no e_prev (D = 0): u = 0 there */
        const double expected = k == 0 ? 0.0 : (e > 0 ? 200.0 : -200.0);
        if (!(fabs(u - expected) <= 1e-6 * 200.0)) {
            if (wrong++ == 0) first_wrong = k;
            if (wrong <= 5)
                fprintf(stderr, "step %ld at t = %.17g: u = %.17g, expected %g\n", k, t, u,
                        expected);
        }
        t += h; /* the accumulated time */
        max_drift = fmax(max_drift, fabs(t - (t0 + (double)(k + 1) * h)));
    }
    printf("steps %ld from t0 = %.17g to t = %.17g: %ld wrong (first at step %ld), max drift of "
           "the accumulated time %.3g s, calls %s\n", steps, t0, t, wrong, first_wrong, max_drift,
           ok ? "ok" : "FAILED");
    fmi2FreeInstance(c);
    dlclose(lib);
    return ok && wrong == 0 ? 0 : 1;
}
