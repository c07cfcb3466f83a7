/* Real-time properties of one controller or reference FMU binary, driven sample by sample as a
 * real-time target's master drives it (set inputs, fmiXDoStep of one sample period, get the
 * outputs), with inputs that cover the declared ranges (tests/fmu/test_realtime.py,
 * bench/realtime.py):
 *
 *   realtime alloc FMI LIB TOKEN N H VR_OUT [VR_IN1 VR_IN2 VR_IN3] [-p i|e VR VALUE]...
 *       Counts the heap calls (malloc, calloc, realloc, free, ... of the process, whoever makes
 *       them: this program interposes them) during instantiation and initialization, and during
 *       the N samples after fmiXExitInitializationMode.  Prints
 *       "init allocations A frees F; steps allocations B frees G".
 *   realtime time FMI LIB TOKEN N H VR_OUT [VR_IN1 VR_IN2 VR_IN3] [-p i|e VR VALUE]...
 *       The wall-clock time (CLOCK_MONOTONIC) of each of the N samples; prints the distribution
 *       (median, p99, p99.99, max in ns) and the 5 slowest samples with their inputs, each
 *       re-timed from its own FMU state 200 times (the minimum of those says what the input
 *       costs; the first time, what the machine added).
 *   realtime replay FMI LIB TOKEN N H VR_OUT [VR_IN1 VR_IN2 VR_IN3] [-p i|e VR VALUE]...
 *       N samples, nothing measured, each one's inputs printed ("k in1 in2 in3"): run under
 *       valgrind --tool=callgrind --dump-after=fmi2DoStep (or fmi3DoStep) to count the
 *       instructions of each sample.
 *
 * FMI is 2 or 3.  VR_IN*: the controller's angle_meas, angle_ref, angle_ref_der (none for the
 * reference).  -p sets an Integer (i) or an enumeration (e) parameter before initialization
 * (mode, discretization, observer_substeps, shape).  Exit 0 on success, 1 on an FMI error, 2 on
 * bad usage. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

/* ------------------------------------------------------------ heap-call counting hook */
/* This executable's definitions (exported with -rdynamic) take precedence over libc's for every
 * shared object loaded, the FMU included; they count and forward to glibc's own entry points. */
extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void *__libc_memalign(size_t, size_t);
extern void __libc_free(void *);
static long n_alloc, n_free;

void *malloc(size_t n) { n_alloc++; return __libc_malloc(n); }
void *calloc(size_t k, size_t n) { n_alloc++; return __libc_calloc(k, n); }
void *realloc(void *p, size_t n) { n_alloc++; return __libc_realloc(p, n); }
void free(void *p) { if (p) n_free++; __libc_free(p); }
void *aligned_alloc(size_t a, size_t n) { n_alloc++; return __libc_memalign(a, n); }
void *memalign(size_t a, size_t n) { n_alloc++; return __libc_memalign(a, n); }
int posix_memalign(void **p, size_t a, size_t n) {
    n_alloc++;
    *p = __libc_memalign(a, n);
    return *p ? 0 : 12;
}

/* ------------------------------------------------------------ the FMU */
typedef struct Fmu {
    int fmi3;
    void *lib, *inst;
    fmi2DoStepTYPE *step2;
    fmi2GetRealTYPE *get2;
    fmi2SetRealTYPE *set2;
    fmi2GetFMUstateTYPE *getstate2;
    fmi2SetFMUstateTYPE *setstate2;
    fmi3DoStepTYPE *step3;
    fmi3GetFloat64TYPE *get3;
    fmi3SetFloat64TYPE *set3;
    fmi3GetFMUStateTYPE *getstate3;
    fmi3SetFMUStateTYPE *setstate3;
} Fmu;

static void die(const char *what) {
    fprintf(stderr, "realtime: %s\n", what);
    exit(1);
}

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...) {
    (void)env, (void)name;
    if (status >= fmi2Error) fprintf(stderr, "[%s] %s\n", category, message);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message) {
    (void)env;
    if (status >= fmi3Error) fprintf(stderr, "[%s] %s\n", category, message);
}

static void *sym(Fmu *f, const char *name) {
    void *p = dlsym(f->lib, name);
    if (!p) die(name);
    return p;
}

typedef struct Param {
    char kind; /* 'i' Integer/Int32, 'e' enumeration */
    unsigned vr;
    int value;
} Param;

static void fmu_open(Fmu *f, int fmi3, const char *path, const char *token, const Param *p, int np) {
    memset(f, 0, sizeof *f);
    f->fmi3 = fmi3;
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) die(dlerror());
    if (fmi3) {
        fmi3InstantiateCoSimulationTYPE *inst = sym(f, "fmi3InstantiateCoSimulation");
        fmi3SetInt32TYPE *set_i32 = sym(f, "fmi3SetInt32");
        fmi3SetInt64TYPE *set_i64 = sym(f, "fmi3SetInt64");
        fmi3EnterInitializationModeTYPE *enter = sym(f, "fmi3EnterInitializationMode");
        fmi3ExitInitializationModeTYPE *exit_ = sym(f, "fmi3ExitInitializationMode");
        f->step3 = sym(f, "fmi3DoStep");
        f->get3 = sym(f, "fmi3GetFloat64");
        f->set3 = sym(f, "fmi3SetFloat64");
        f->getstate3 = sym(f, "fmi3GetFMUState");
        f->setstate3 = sym(f, "fmi3SetFMUState");
        f->inst = inst("rt", token, NULL, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL,
                       logger3, NULL);
        if (!f->inst) die("fmi3InstantiateCoSimulation failed");
        for (int k = 0; k < np; k++) {
            fmi3ValueReference vr = p[k].vr;
            fmi3Int32 v32 = p[k].value;
            fmi3Int64 v64 = p[k].value;
            if ((p[k].kind == 'i' ? set_i32(f->inst, &vr, 1, &v32, 1) : set_i64(f->inst, &vr, 1, &v64, 1)) > fmi3Warning)
                die("setting a parameter failed");
        }
        if (enter(f->inst, fmi3False, 0.0, 0.0, fmi3False, 0.0) > fmi3Warning || exit_(f->inst) > fmi3Warning)
            die("initialization failed");
    } else {
        static const fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
        fmi2InstantiateTYPE *inst = sym(f, "fmi2Instantiate");
        fmi2SetIntegerTYPE *set_int = sym(f, "fmi2SetInteger");
        fmi2SetupExperimentTYPE *setup = sym(f, "fmi2SetupExperiment");
        fmi2EnterInitializationModeTYPE *enter = sym(f, "fmi2EnterInitializationMode");
        fmi2ExitInitializationModeTYPE *exit_ = sym(f, "fmi2ExitInitializationMode");
        f->step2 = sym(f, "fmi2DoStep");
        f->get2 = sym(f, "fmi2GetReal");
        f->set2 = sym(f, "fmi2SetReal");
        f->getstate2 = sym(f, "fmi2GetFMUstate");
        f->setstate2 = sym(f, "fmi2SetFMUstate");
        f->inst = inst("rt", fmi2CoSimulation, token, NULL, &cb, fmi2False, fmi2False);
        if (!f->inst) die("fmi2Instantiate failed");
        for (int k = 0; k < np; k++) {
            fmi2ValueReference vr = p[k].vr;
            fmi2Integer v = p[k].value;
            if (set_int(f->inst, &vr, 1, &v) > fmi2Warning) die("setting a parameter failed");
        }
        if (setup(f->inst, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning ||
            enter(f->inst) > fmi2Warning || exit_(f->inst) > fmi2Warning)
            die("initialization failed");
    }
}

/* One sample: the inputs set, one step of h, the output read. */
static double sample(Fmu *f, int nin, const unsigned *vr_in, const double *in, unsigned vr_out,
                     double t, double h) {
    double y = 0.0;
    if (f->fmi3) {
        fmi3ValueReference r[3] = {vr_in[0], vr_in[1], vr_in[2]}, ro = vr_out;
        fmi3Boolean ev, term, early;
        fmi3Float64 last;
        if ((nin && f->set3(f->inst, r, (size_t)nin, in, (size_t)nin) > fmi3Warning) ||
            f->step3(f->inst, t, h, fmi3True, &ev, &term, &early, &last) > fmi3Warning ||
            f->get3(f->inst, &ro, 1, &y, 1) > fmi3Warning)
            die("a sample failed");
    } else {
        fmi2ValueReference r[3] = {vr_in[0], vr_in[1], vr_in[2]}, ro = vr_out;
        if ((nin && f->set2(f->inst, r, (size_t)nin, in) > fmi2Warning) ||
            f->step2(f->inst, t, h, fmi2True) > fmi2Warning || f->get2(f->inst, &ro, 1, &y) > fmi2Warning)
            die("a sample failed");
    }
    return y;
}

static void *get_state(Fmu *f) {
    void *s = NULL;
    if (f->fmi3 ? f->getstate3(f->inst, &s) > fmi3Warning : f->getstate2(f->inst, &s) > fmi2Warning)
        die("getting the FMU state failed");
    return s;
}

static void set_state(Fmu *f, void *s) {
    if (f->fmi3 ? f->setstate3(f->inst, s) > fmi3Warning : f->setstate2(f->inst, s) > fmi2Warning)
        die("setting the FMU state failed");
}

/* ------------------------------------------------------------ the inputs */
static double uniform(uint64_t *s) { /* splitmix64 */
    uint64_t z = (*s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return (double)(z >> 11) * 0x1p-53;
}

/* The controller's inputs for sample k: a tracking run (the reference a 5..65 deg sine, the
 * measurement following it on the 2^-14 rad encoder grid with a lag) interrupted at random by
 * jumps anywhere in the nominal travel (-2.1 .. 3.8 rad) and by reference speeds up to
 * +-100 rad/s, so that observers, filters, saturation and the friction's steep and flat parts
 * are all visited. */
static void inputs(uint64_t *s, long k, double h, double in[3], double *y) {
    const double t = (double)k * h, q = 0x1p-14;
    double ref = 0.61 - 0.52 * cos(2.0 * t), dref = 1.04 * sin(2.0 * t);
    double r = uniform(s);
    if (r < 0.02) *y = -2.0 + 5.7 * uniform(s);                 /* a jump of the measurement */
    else *y += 0.05 * (ref - *y) + 1e-3 * (uniform(s) - 0.5);   /* following, with noise */
    if (r > 0.98) dref = 200.0 * (uniform(s) - 0.5);            /* a violent reference */
    if (*y < -2.0) *y = -2.0;
    if (*y > 3.7) *y = 3.7;
    in[0] = q * floor(*y / q);
    in[1] = ref;
    in[2] = dref;
}

static int cmp(const void *a, const void *b) {
    const double x = *(const double *)a, z = *(const double *)b;
    return (x > z) - (x < z);
}

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc < 9) {
        fprintf(stderr, "usage: see the comment at the top of tests/c/realtime.c\n");
        return 2;
    }
    const char *what = argv[1];
    const int fmi3 = atoi(argv[2]) == 3;
    const char *lib = argv[3], *token = argv[4];
    const long n = atol(argv[5]);
    const double h = atof(argv[6]);
    const unsigned vr_out = (unsigned)strtoul(argv[7], NULL, 10);
    unsigned vr_in[3] = {0, 0, 0};
    int nin = 0, a = 8;
    while (a < argc && strcmp(argv[a], "-p") && nin < 3) vr_in[nin++] = (unsigned)strtoul(argv[a++], NULL, 10);
    Param p[8];
    int np = 0;
    while (a + 3 < argc + 0 && !strcmp(argv[a], "-p") && np < 8) {
        p[np].kind = argv[a + 1][0];
        p[np].vr = (unsigned)strtoul(argv[a + 2], NULL, 10);
        p[np].value = atoi(argv[a + 3]);
        np++;
        a += 4;
    }
    if (a != argc || n < 1 || !(h > 0.0)) {
        fprintf(stderr, "realtime: bad arguments (see tests/c/realtime.c)\n");
        return 2;
    }
    uint64_t seed = 0x7e57;
    double in[3] = {0, 0, 0}, y = 0.1;
    Fmu f;
    const long a0 = n_alloc, f0 = n_free;
    fmu_open(&f, fmi3, lib, token, p, np);
    if (!strcmp(what, "alloc")) {
        const long a1 = n_alloc, f1 = n_free;
        double sum = 0.0;
        for (long k = 0; k < n; k++) {
            if (nin) inputs(&seed, k, h, in, &y);
            sum += sample(&f, nin, vr_in, in, vr_out, (double)k * h, h);
        }
        printf("init allocations %ld frees %ld; steps allocations %ld frees %ld; output sum %.17g\n",
               a1 - a0, f1 - f0, n_alloc - a1, n_free - f1, sum);
    } else if (!strcmp(what, "replay")) {
        for (long k = 0; k < n; k++) {
            if (nin) inputs(&seed, k, h, in, &y);
            sample(&f, nin, vr_in, in, vr_out, (double)k * h, h);
            printf("%ld %.17g %.17g %.17g\n", k, in[0], in[1], in[2]);
        }
    } else if (!strcmp(what, "time")) {
        double *dt = malloc((size_t)n * sizeof *dt), *sorted = malloc((size_t)n * sizeof *dt);
        double (*ins)[3] = malloc((size_t)n * sizeof *ins);
        enum { SLOW = 5, REPEAT = 200 };
        long slow[SLOW];
        void *state[SLOW] = {NULL};
        if (!dt || !sorted || !ins) die("out of memory");
        for (int i = 0; i < SLOW; i++) slow[i] = -1;
        for (long k = 0; k < n; k++) {
            if (nin) inputs(&seed, k, h, in, &y);
            memcpy(ins[k], in, sizeof in);
            const double t0 = now_ns();
            sample(&f, nin, vr_in, in, vr_out, (double)k * h, h);
            dt[k] = now_ns() - t0;
        }
        memcpy(sorted, dt, (size_t)n * sizeof *dt);
        qsort(sorted, (size_t)n, sizeof *sorted, cmp);
        printf("samples %ld median_ns %.0f p99_ns %.0f p9999_ns %.0f max_ns %.0f\n", n,
               sorted[n / 2], sorted[(long)(0.99 * (double)(n - 1))],
               sorted[(long)(0.9999 * (double)(n - 1))], sorted[n - 1]);
        /* the slowest samples, then each replayed from the state before it */
        for (int i = 0; i < SLOW; i++) {
            long best = -1;
            for (long k = 0; k < n; k++) {
                int taken = 0;
                for (int j = 0; j < i; j++) taken |= slow[j] == k;
                if (!taken && (best < 0 || dt[k] > dt[best])) best = k;
            }
            slow[i] = best;
        }
        /* rerun from the start to the state before each slow sample (same seed: same inputs) */
        fmu_open(&f, fmi3, lib, token, p, np);
        for (long k = 0; k < n; k++) {
            for (int i = 0; i < SLOW; i++)
                if (slow[i] == k) state[i] = get_state(&f);
            sample(&f, nin, vr_in, ins[k], vr_out, (double)k * h, h);
        }
        for (int i = 0; i < SLOW; i++) {
            double best = INFINITY;
            const long k = slow[i];
            for (int r = 0; r < REPEAT; r++) {
                set_state(&f, state[i]);
                const double t0 = now_ns();
                sample(&f, nin, vr_in, ins[k], vr_out, (double)k * h, h);
                const double d = now_ns() - t0;
                if (d < best) best = d;
            }
            printf("slow sample %ld t %.3f s first_ns %.0f replay_min_ns %.0f inputs %.17g %.17g %.17g\n",
                   k, (double)k * h, dt[k], best, ins[k][0], ins[k][1], ins[k][2]);
        }
    } else {
        fprintf(stderr, "realtime: unknown command %s\n", what);
        return 2;
    }
    return 0;
}
