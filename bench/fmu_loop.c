/* Closed loop of the three FMU binaries, driven from C with no master layer in between:
 * reference -> controller -> plant, Gauss-Seidel as docs/cli.md, coupling, fixed macro step.
 * Times every fmi2DoStep of the plant and of the controller separately.
 *
 *   fmu_loop STOP_TIME STEP MODE  PLANT.so PLANT_GUID  CONTROLLER.so CONTROLLER_GUID
 *            REFERENCE.so REFERENCE_GUID
 *
 * Prints one JSON object. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "../tests/c/fmu_binary.h"

typedef struct Fmu {
    void *lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2SetIntegerTYPE *set_integer;
    fmi2FreeInstanceTYPE *free_instance;
} Fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)category;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s %d] ", name, (int)status);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

#define LOAD(field, fn) if (!FMU_BINARY_LOAD(f->lib, f->field, #fn)) exit(1)

static void load(Fmu *f, const char *path, const char *guid, const char *name) {
    static const fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    f->lib = fmu_binary_open(path);
    if (!f->lib) exit(1);
    LOAD(instantiate, fmi2Instantiate);
    LOAD(setup, fmi2SetupExperiment);
    LOAD(enter_init, fmi2EnterInitializationMode);
    LOAD(exit_init, fmi2ExitInitializationMode);
    LOAD(do_step, fmi2DoStep);
    LOAD(get_real, fmi2GetReal);
    LOAD(set_real, fmi2SetReal);
    LOAD(get_integer, fmi2GetInteger);
    LOAD(set_integer, fmi2SetInteger);
    LOAD(free_instance, fmi2FreeInstance);
    f->c = f->instantiate(name, fmi2CoSimulation, guid, "", &cb, fmi2False, fmi2False);
    if (!f->c) exit(1);
}

static void check(fmi2Status st, const char *what, double t) {
    if (st > fmi2Warning) {
        fprintf(stderr, "%s failed at t = %g with status %d\n", what, t, (int)st);
        exit(1);
    }
}

static double clock_s(clockid_t id) {
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double now(void) { return clock_s(CLOCK_MONOTONIC); }

/* value references, as in the variables.def files */
enum { P_CMD = 1, P_ANGLE = 10, P_ANGLE_MEAS = 11, P_STEPS = 19 };
enum { C_ANGLE_MEAS = 1, C_REF = 2, C_REF_DER = 3, C_CMD = 10, C_MODE = 100 };
enum { R_REF = 1, R_REF_DER = 2 };

static const double DEG = 57.295779513082320876798; /* degrees per radian */

int main(int argc, char **argv) {
    if (argc != 10) {
        fprintf(stderr, "usage: %s STOP STEP MODE PLANT.so GUID CONTROLLER.so GUID REFERENCE.so GUID\n", argv[0]);
        return 2;
    }
    double stop = atof(argv[1]), h = atof(argv[2]);
    int mode = atoi(argv[3]);
    Fmu plant, ctl, ref;
    load(&plant, argv[4], argv[5], "plant");
    load(&ctl, argv[6], argv[7], "controller");
    load(&ref, argv[8], argv[9], "reference");
    const fmi2ValueReference vr_mode = C_MODE;
    check(ctl.set_integer(ctl.c, &vr_mode, 1, &mode), "set mode", 0);
    Fmu *all[3] = {&ref, &ctl, &plant};
    for (int i = 0; i < 3; i++) {
        check(all[i]->setup(all[i]->c, fmi2False, 0, 0, fmi2False, 0), "setup", 0);
        check(all[i]->enter_init(all[i]->c), "enter init", 0);
        check(all[i]->exit_init(all[i]->c), "exit init", 0);
    }
    const fmi2ValueReference vr_ref[2] = {R_REF, R_REF_DER}, vr_cin[3] = {C_ANGLE_MEAS, C_REF, C_REF_DER};
    const fmi2ValueReference vr_cmd_out = C_CMD, vr_cmd_in = P_CMD, vr_meas = P_ANGLE_MEAS;
    const fmi2ValueReference vr_angle = P_ANGLE, vr_steps = P_STEPS;
    long n = lround(stop / h);
    double t_plant = 0, t_ctl = 0, sum_sq_err = 0, max_err = 0;
    double wall0 = now(), cpu0 = clock_s(CLOCK_PROCESS_CPUTIME_ID);
    for (long k = 0; k < n; k++) {
        double t = (double)k * h, r[2], in[3], u, phi;
        check(ref.get_real(ref.c, vr_ref, 2, r), "get ref", t);
        check(plant.get_real(plant.c, &vr_meas, 1, &in[0]), "get meas", t);
        check(plant.get_real(plant.c, &vr_angle, 1, &phi), "get angle", t);
        double e = r[0] - phi;
        sum_sq_err += e * e;
        max_err = fmax(max_err, fabs(e));
        in[1] = r[0];
        in[2] = r[1];
        check(ctl.set_real(ctl.c, vr_cin, 3, in), "set controller inputs", t);
        double t0 = now();
        check(ctl.do_step(ctl.c, t, h, fmi2True), "controller doStep", t);
        double t1 = now();
        check(ctl.get_real(ctl.c, &vr_cmd_out, 1, &u), "get cmd", t);
        check(plant.set_real(plant.c, &vr_cmd_in, 1, &u), "set cmd", t);
        double t2 = now();
        check(plant.do_step(plant.c, t, h, fmi2True), "plant doStep", t);
        double t3 = now();
        check(ref.do_step(ref.c, t, h, fmi2True), "reference doStep", t);
        t_ctl += t1 - t0;
        t_plant += t3 - t2;
    }
    double wall = now() - wall0, cpu = clock_s(CLOCK_PROCESS_CPUTIME_ID) - cpu0;
    fmi2Integer steps = 0;
    check(plant.get_integer(plant.c, &vr_steps, 1, &steps), "get steps", stop);
    printf("{\"macro_steps\": %ld, \"wall_s\": %.6f, \"cpu_s\": %.6f, \"plant_us_per_step\": %.4f, "
           "\"controller_us_per_step\": %.4f, \"plant_internal_steps\": %d, "
           "\"internal_steps_per_macro_step\": %.4f, \"rms_error_deg\": %.6f, "
           "\"max_error_deg\": %.6f}\n", n, wall, cpu, 1e6 * t_plant / (double)n,
           1e6 * t_ctl / (double)n, (int)steps, (double)steps / (double)n,
           sqrt(sum_sq_err / (double)n) * DEG, max_err * DEG);
    for (int i = 0; i < 3; i++) all[i]->free_instance(all[i]->c);
    return 0;
}
