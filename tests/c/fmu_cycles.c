/* Life-cycle stress driver for one FMU binary, written to run under valgrind memcheck
 * (tests/fmu/test_valgrind.py):
 *
 *   fmu_cycles LIBRARY.so GUID CYCLES INPUT_VRS OUTPUT_VRS
 *
 * INPUT_VRS and OUTPUT_VRS are comma-separated value references ("" for none).  Each cycle
 * instantiates, sets up, initializes (reading the outputs in initialization mode), steps ten
 * times with changing inputs, saves, serializes, deserializes and restores the FMU state, makes
 * an illegal call and a refused call, resets, initializes again, steps, terminates and frees;
 * every tenth cycle also tries a wrong GUID and missing callbacks.  Every status is checked
 * against what the FMU must answer.  Exit status 0 if all were as expected.  The library is
 * opened once and closed at the end, so that valgrind sees every allocation freed. */
#define _POSIX_C_SOURCE 200809L
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_binary.h"

typedef struct Api {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2SetRealTYPE *SetReal;
    fmi2DoStepTYPE *DoStep;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
} Api;

static long n_errors_logged = 0, n_failed = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)name, (void)category;
    char buf[2048];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    if (status >= fmi2Error) n_errors_logged++;
    if (getenv("FMU_CYCLES_VERBOSE")) fprintf(stderr, "[%d] %s\n", (int)status, buf);
}

static void *allocate(size_t n, size_t size) { return calloc(n, size); }

static void expect(int ok, const char *what, long cycle) {
    if (ok) return;
    n_failed++;
    if (n_failed <= 20) fprintf(stderr, "cycle %ld: unexpected result of %s\n", cycle, what);
}

static size_t parse_vrs(const char *s, fmi2ValueReference *vr, size_t max) {
    size_t n = 0;
    while (*s && n < max) {
        char *end;
        vr[n++] = (fmi2ValueReference)strtoul(s, &end, 10);
        s = *end == ',' ? end + 1 : end;
        if (end == s && *s) break;
    }
    return n;
}

static int load(void *lib, Api *a) {
#define SYM(f) if (!FMU_BINARY_LOAD(lib, a->f, "fmi2" #f)) return 1
    SYM(Instantiate); SYM(FreeInstance); SYM(SetupExperiment); SYM(EnterInitializationMode);
    SYM(ExitInitializationMode); SYM(Terminate); SYM(Reset); SYM(GetReal); SYM(SetReal);
    SYM(DoStep); SYM(GetFMUstate); SYM(SetFMUstate); SYM(FreeFMUstate);
    SYM(SerializedFMUstateSize); SYM(SerializeFMUstate); SYM(DeSerializeFMUstate);
#undef SYM
    return 0;
}

static void initialize(const Api *a, fmi2Component c, const fmi2ValueReference *out, size_t n_out,
                       double *values, long k) {
    expect(a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, "setup", k);
    expect(a->EnterInitializationMode(c) == fmi2OK, "enter", k);
    expect(a->GetReal(c, out, n_out, values) <= fmi2Warning, "get in init mode", k);
    expect(a->ExitInitializationMode(c) <= fmi2Warning, "exit", k);
}

static void step(const Api *a, fmi2Component c, const fmi2ValueReference *in, size_t n_in,
                 const fmi2ValueReference *out, size_t n_out, double *values, int i, long k) {
    for (size_t j = 0; j < n_in; j++) {
        double u = 0.08 + 0.001 * i; /* a command of 0.08 rad/s, or angles near 5 deg */
        expect(a->SetReal(c, &in[j], 1, &u) == fmi2OK, "set input", k);
    }
    expect(a->DoStep(c, 1e-3 * i, 1e-3, fmi2True) <= fmi2Warning, "doStep", k);
    expect(a->GetReal(c, out, n_out, values) == fmi2OK, "get outputs", k);
}

static void fmu_state_round_trip(const Api *a, fmi2Component c, long k) {
    fmi2FMUstate s = NULL, t = NULL;
    size_t size = 0;
    expect(a->GetFMUstate(c, &s) == fmi2OK, "getFMUstate", k);
    expect(a->GetFMUstate(c, &s) == fmi2OK, "getFMUstate into the same state", k);
    expect(a->SerializedFMUstateSize(c, s, &size) == fmi2OK && size > 0, "size", k);
    char *buf = malloc(size);
    expect(a->SerializeFMUstate(c, s, buf, size) == fmi2OK, "serialize", k);
    expect(a->DeSerializeFMUstate(c, buf, size, &t) == fmi2OK, "deserialize", k);
    expect(a->DeSerializeFMUstate(c, buf, size / 2, &t) == fmi2Error, "short buffer refused", k);
    free(buf);
    /* the refusal moved the instance to Error; a stored state brings it back */
    expect(a->SetFMUstate(c, t) == fmi2OK, "setFMUstate", k);
    expect(a->FreeFMUstate(c, &s) == fmi2OK && s == NULL, "free state", k);
    expect(a->FreeFMUstate(c, &t) == fmi2OK && t == NULL, "free state", k);
}

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: %s LIBRARY.so GUID CYCLES INPUT_VRS OUTPUT_VRS\n", argv[0]);
        return 2;
    }
    void *lib = fmu_binary_open(argv[1]);
    if (!lib) return 2;
    Api a;
    if (load(lib, &a)) return 2;
    const char *guid = argv[2];
    long cycles = atol(argv[3]);
    fmi2ValueReference in[16], out[64];
    size_t n_in = parse_vrs(argv[4], in, 16), n_out = parse_vrs(argv[5], out, 64);
    double values[64];
    fmi2CallbackFunctions cb = {logger, allocate, free, NULL, NULL};
    for (long k = 0; k < cycles; k++) {
        fmi2Component c = a.Instantiate("cycle", fmi2CoSimulation, guid, "file:///nowhere", &cb,
                                        fmi2False, k % 2 ? fmi2True : fmi2False);
        expect(c != NULL, "instantiate", k);
        if (!c) continue;
        initialize(&a, c, out, n_out, values, k);
        for (int i = 0; i < 10; i++) step(&a, c, in, n_in, out, n_out, values, i, k);
        fmu_state_round_trip(&a, c, k);
        long before = n_errors_logged;
        expect(a.EnterInitializationMode(c) == fmi2Error, "illegal call", k);
        expect(a.DoStep(c, 99.0, 1e-3, fmi2True) == fmi2Error, "wrong time refused", k);
        expect(n_errors_logged == before + 2, "errors logged", k);
        expect(a.Reset(c) == fmi2OK, "reset", k);
        initialize(&a, c, out, n_out, values, k);
        step(&a, c, in, n_in, out, n_out, values, 0, k);
        expect(a.Terminate(c) == fmi2OK, "terminate", k);
        a.FreeInstance(c);
        if (k % 10 == 0) {
            fmi2CallbackFunctions no_logger = {NULL, allocate, free, NULL, NULL};
            expect(a.Instantiate("x", fmi2CoSimulation, "{wrong}", NULL, &cb, 0, 0) == NULL,
                   "wrong GUID refused", k);
            expect(a.Instantiate("x", fmi2CoSimulation, guid, NULL, NULL, 0, 0) == NULL,
                   "NULL callbacks refused", k);
            expect(a.Instantiate("x", fmi2CoSimulation, guid, NULL, &no_logger, 0, 0) == NULL,
                   "NULL logger refused", k);
        }
    }
    dlclose(lib);
    printf("%ld cycles, %ld errors logged, %ld unexpected results\n", cycles, n_errors_logged,
           n_failed);
    return n_failed != 0;
}
