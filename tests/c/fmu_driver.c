/* A minimal FMI 2.0 / 3.0 co-simulation driver in C, compiled natively (dlopen) and with mingw-w64
 * (LoadLibrary, run under wine) from this one file, so that the FMUs' linux64 and win64 binaries
 * are driven by the same code and their results can be compared (tests/fmu/test_wine.py).
 *
 *   fmu_driver loop  FMI T H REF.lib REF_GUID CTRL.lib CTRL_GUID PLANT.lib PLANT_GUID VR*12
 *       The Gauss-Seidel closed loop (docs/engine.md) with every FMU at its defaults, steps of H
 *       up to T; prints every 100th step.  VR: the 12 value references, in this order:
 *       reference angle_ref angle_ref_der, controller angle_meas angle_ref angle_ref_der
 *       pump_speed_cmd, plant pump_speed_cmd angle_meas angle velocity p1 p2.
 *   fmu_driver plant FMI T0 T1 H PLANT.lib PLANT_GUID VR_U VR_ANGLE VR_VELOCITY VR_P1 VR_P2 IN OUT
 *       The plant alone under a triangle wave u(t) = 800 + 3000*tri(t/2.5 s) rad/s (ZOH over H;
 *       arithmetic only, so that the driver's own libm plays no part) from T0 to T1; IN (or -)
 *       a serialized FMU state to restore after initialization (its time must be T0), OUT (or
 *       -) where to write the serialized state at T1.  Prints every step.
 *
 * FMI is 2 or 3.  Rows are "t u angle velocity p1 p2" as C99 hexadecimal floats (exact bits).
 * Exit 0 on success, 1 on an FMI error (message on stderr), 2 on bad usage. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#include "fmu_binary.h"

typedef struct Fmu {
    int fmi3;
    const char *name;
    void *lib;
    void *inst;
    /* FMI 2.0 */
    fmi2InstantiateTYPE *instantiate2;
    fmi2SetupExperimentTYPE *setup2;
    fmi2EnterInitializationModeTYPE *enter2;
    fmi2ExitInitializationModeTYPE *exit2;
    fmi2DoStepTYPE *step2;
    fmi2GetRealTYPE *get2;
    fmi2SetRealTYPE *set2;
    fmi2GetFMUstateTYPE *getstate2;
    fmi2SetFMUstateTYPE *setstate2;
    fmi2FreeFMUstateTYPE *freestate2;
    fmi2SerializedFMUstateSizeTYPE *size2;
    fmi2SerializeFMUstateTYPE *ser2;
    fmi2DeSerializeFMUstateTYPE *deser2;
    fmi2FreeInstanceTYPE *free2;
    /* FMI 3.0 */
    fmi3InstantiateCoSimulationTYPE *instantiate3;
    fmi3EnterInitializationModeTYPE *enter3;
    fmi3ExitInitializationModeTYPE *exit3;
    fmi3DoStepTYPE *step3;
    fmi3GetFloat64TYPE *get3;
    fmi3SetFloat64TYPE *set3;
    fmi3GetFMUStateTYPE *getstate3;
    fmi3SetFMUStateTYPE *setstate3;
    fmi3FreeFMUStateTYPE *freestate3;
    fmi3SerializedFMUStateSizeTYPE *size3;
    fmi3SerializeFMUStateTYPE *ser3;
    fmi3DeserializeFMUStateTYPE *deser3;
    fmi3FreeInstanceTYPE *free3;
} Fmu;

static void die(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "fmu_driver: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(1);
}

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...) {
    (void)env;
    if (status < fmi2Error) return; /* the controller's friction warning is expected */
    char text[1024];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    fprintf(stderr, "[%s %s] %s\n", name, category, text);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message) {
    (void)env;
    if (status >= fmi3Error) fprintf(stderr, "[%s] %s\n", category, message);
}

#define LOAD(field, fn) if (!FMU_BINARY_LOAD(f->lib, f->field, #fn)) die("%s: %s", f->name, #fn)

static void fmu_open(Fmu *f, int fmi3, const char *path, const char *guid) {
    memset(f, 0, sizeof *f);
    f->fmi3 = fmi3;
    f->name = path;
    f->lib = fmu_binary_open(path);
    if (!f->lib) die("cannot load %s", path);
    if (fmi3) {
        LOAD(instantiate3, fmi3InstantiateCoSimulation);
        LOAD(enter3, fmi3EnterInitializationMode);
        LOAD(exit3, fmi3ExitInitializationMode);
        LOAD(step3, fmi3DoStep);
        LOAD(get3, fmi3GetFloat64);
        LOAD(set3, fmi3SetFloat64);
        LOAD(getstate3, fmi3GetFMUState);
        LOAD(setstate3, fmi3SetFMUState);
        LOAD(freestate3, fmi3FreeFMUState);
        LOAD(size3, fmi3SerializedFMUStateSize);
        LOAD(ser3, fmi3SerializeFMUState);
        LOAD(deser3, fmi3DeserializeFMUState);
        LOAD(free3, fmi3FreeInstance);
        f->inst = f->instantiate3("driver", guid, NULL, fmi3False, fmi3False, fmi3False,
                                  fmi3False, NULL, 0, NULL, logger3, NULL);
        if (!f->inst) die("%s: fmi3InstantiateCoSimulation failed", path);
        if (f->enter3(f->inst, fmi3False, 0.0, 0.0, fmi3False, 0.0) > fmi3Warning)
            die("%s: fmi3EnterInitializationMode failed", path);
        if (f->exit3(f->inst) > fmi3Warning) die("%s: fmi3ExitInitializationMode failed", path);
    } else {
        static const fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
        LOAD(instantiate2, fmi2Instantiate);
        LOAD(setup2, fmi2SetupExperiment);
        LOAD(enter2, fmi2EnterInitializationMode);
        LOAD(exit2, fmi2ExitInitializationMode);
        LOAD(step2, fmi2DoStep);
        LOAD(get2, fmi2GetReal);
        LOAD(set2, fmi2SetReal);
        LOAD(getstate2, fmi2GetFMUstate);
        LOAD(setstate2, fmi2SetFMUstate);
        LOAD(freestate2, fmi2FreeFMUstate);
        LOAD(size2, fmi2SerializedFMUstateSize);
        LOAD(ser2, fmi2SerializeFMUstate);
        LOAD(deser2, fmi2DeSerializeFMUstate);
        LOAD(free2, fmi2FreeInstance);
        f->inst = f->instantiate2("driver", fmi2CoSimulation, guid, NULL, &cb, fmi2False, fmi2False);
        if (!f->inst) die("%s: fmi2Instantiate failed", path);
        if (f->setup2(f->inst, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning ||
            f->enter2(f->inst) > fmi2Warning)
            die("%s: initialization failed", path);
        if (f->exit2(f->inst) > fmi2Warning) die("%s: fmi2ExitInitializationMode failed", path);
    }
}

static double get(Fmu *f, unsigned vr) {
    double x = 0.0;
    fmi3ValueReference r3 = vr;
    fmi2ValueReference r2 = vr;
    int bad = f->fmi3 ? f->get3(f->inst, &r3, 1, &x, 1) > fmi3Warning
                      : f->get2(f->inst, &r2, 1, &x) > fmi2Warning;
    if (bad) die("%s: get of vr %u failed", f->name, vr);
    return x;
}

static void set(Fmu *f, unsigned vr, double x) {
    fmi3ValueReference r3 = vr;
    fmi2ValueReference r2 = vr;
    int bad = f->fmi3 ? f->set3(f->inst, &r3, 1, &x, 1) > fmi3Warning
                      : f->set2(f->inst, &r2, 1, &x) > fmi2Warning;
    if (bad) die("%s: set of vr %u failed", f->name, vr);
}

static void step(Fmu *f, double t, double h) {
    int bad;
    if (f->fmi3) {
        fmi3Boolean event, terminate, early;
        fmi3Float64 last;
        bad = f->step3(f->inst, t, h, fmi3True, &event, &terminate, &early, &last) > fmi3Warning;
    } else {
        bad = f->step2(f->inst, t, h, fmi2True) > fmi2Warning;
    }
    if (bad) die("%s: doStep at t = %.17g failed", f->name, t);
}

static void save_state(Fmu *f, const char *file) {
    void *state = NULL;
    size_t n = 0;
    unsigned char *buf;
    if (f->fmi3) {
        if (f->getstate3(f->inst, &state) > fmi3Warning || f->size3(f->inst, state, &n) > fmi3Warning)
            die("%s: getting the FMU state failed", f->name);
        buf = malloc(n);
        if (!buf || f->ser3(f->inst, state, buf, n) > fmi3Warning) die("%s: serialize failed", f->name);
        f->freestate3(f->inst, &state);
    } else {
        if (f->getstate2(f->inst, &state) > fmi2Warning || f->size2(f->inst, state, &n) > fmi2Warning)
            die("%s: getting the FMU state failed", f->name);
        buf = malloc(n);
        if (!buf || f->ser2(f->inst, state, (fmi2Byte *)buf, n) > fmi2Warning)
            die("%s: serialize failed", f->name);
        f->freestate2(f->inst, &state);
    }
    FILE *out = fopen(file, "wb");
    if (!out || fwrite(buf, 1, n, out) != n || fclose(out)) die("cannot write %s", file);
    free(buf);
}

static void load_state(Fmu *f, const char *file) {
    FILE *in = fopen(file, "rb");
    if (!in) die("cannot read %s", file);
    static unsigned char buf[1 << 16];
    size_t n = fread(buf, 1, sizeof buf, in);
    fclose(in);
    void *state = NULL;
    if (f->fmi3) {
        if (f->deser3(f->inst, buf, n, &state) > fmi3Warning || f->setstate3(f->inst, state) > fmi3Warning)
            die("%s: restoring the state from %s failed", f->name, file);
        f->freestate3(f->inst, &state);
    } else {
        if (f->deser2(f->inst, (const fmi2Byte *)buf, n, &state) > fmi2Warning ||
            f->setstate2(f->inst, state) > fmi2Warning)
            die("%s: restoring the state from %s failed", f->name, file);
        f->freestate2(f->inst, &state);
    }
}

static void fmu_close(Fmu *f) {
    if (f->fmi3) f->free3(f->inst);
    else f->free2(f->inst);
    fmu_binary_close(f->lib);
}

/* vr: angle, velocity, p1, p2 */
static void row(double t, double u, Fmu *plant, const unsigned vr[4]) {
    printf("%a %a %a %a %a %a\n", t, u, get(plant, vr[0]), get(plant, vr[1]), get(plant, vr[2]),
           get(plant, vr[3]));
}

static int loop(int argc, char **argv) {
    if (argc != 23) return 2;
    int fmi3 = atoi(argv[2]) == 3;
    double t_end = atof(argv[3]), h = atof(argv[4]);
    unsigned vr[12];
    for (int i = 0; i < 12; i++) vr[i] = (unsigned)strtoul(argv[11 + i], NULL, 10);
    Fmu ref, ctrl, plant;
    fmu_open(&ref, fmi3, argv[5], argv[6]);
    fmu_open(&ctrl, fmi3, argv[7], argv[8]);
    fmu_open(&plant, fmi3, argv[9], argv[10]);
    long n = lround(t_end / h);
    for (long k = 0; k < n; k++) {
        double t = (double)k * h;
        double x1d = get(&ref, vr[0]), dx1d = get(&ref, vr[1]);
        set(&ctrl, vr[2], get(&plant, vr[7]));
        set(&ctrl, vr[3], x1d);
        set(&ctrl, vr[4], dx1d);
        step(&ctrl, t, h);
        double u = get(&ctrl, vr[5]);
        set(&plant, vr[6], u);
        step(&plant, t, h);
        step(&ref, t, h);
        if ((k + 1) % 100 == 0) row((double)(k + 1) * h, u, &plant, vr + 8);
    }
    fmu_close(&ref);
    fmu_close(&ctrl);
    fmu_close(&plant);
    return 0;
}

static int plant_only(int argc, char **argv) {
    if (argc != 15) return 2;
    int fmi3 = atoi(argv[2]) == 3;
    double t0 = atof(argv[3]), t1 = atof(argv[4]), h = atof(argv[5]);
    unsigned vr_u = (unsigned)strtoul(argv[8], NULL, 10), vr[4];
    for (int i = 0; i < 4; i++) vr[i] = (unsigned)strtoul(argv[9 + i], NULL, 10);
    Fmu plant;
    fmu_open(&plant, fmi3, argv[6], argv[7]);
    if (strcmp(argv[13], "-")) load_state(&plant, argv[13]);
    long k0 = lround(t0 / h), k1 = lround(t1 / h);
    for (long k = k0; k < k1; k++) {
        double t = (double)k * h;
        double s = t / 2.5 - floor(t / 2.5);
        double u = 800.0 + 3000.0 * (1.0 - 4.0 * fabs(s - 0.5));
        set(&plant, vr_u, u);
        step(&plant, t, h);
        row((double)(k + 1) * h, u, &plant, vr);
    }
    if (strcmp(argv[14], "-")) save_state(&plant, argv[14]);
    fmu_close(&plant);
    return 0;
}

int main(int argc, char **argv) {
    int rc = 2;
    if (argc > 1 && !strcmp(argv[1], "loop")) rc = loop(argc, argv);
    else if (argc > 1 && !strcmp(argv[1], "plant")) rc = plant_only(argc, argv);
    if (rc == 2) fprintf(stderr, "usage: see the comment at the top of tests/c/fmu_driver.c\n");
    return rc;
}
