/* The plant's FMI 2.0 Model Exchange interface integrated by CVODE from the system's SUNDIALS
 * (Debian: libsundials-dev), a second CVode build beside fmpy's, configured as fmusim and fmpy
 * configure theirs: BDF, dense Newton, relative tolerance RTOL, absolute tolerance
 * RTOL * fmi2GetNominalsOfContinuousStates, root finding on the event indicators, at most
 * MXSTEP internal steps per output interval (CVODE's and both tools' default: 500), output
 * every H.  The pump command is held over each interval (as a co-simulation master holds it):
 * a constant, or the values of a file (one per interval, the integrator restarted at each);
 * or, with "lazy PATH", the file's values interpolated linearly in time (value k at t = k*H)
 * and set only where the root function is evaluated and at the output points, never in the
 * right-hand side and without restarts: how fmusim's CVode loop applies a continuous input
 * (its FMICVode.c sets inputs in the root function only); with "hold PATH" held as with "file"
 * but without the restarts (a host that does not restart its solver at an input event).
 *
 *   me_cvode PLANT.so GUID T_END H RTOL MXSTEP (const U | file PATH | hold PATH | lazy PATH)
 *
 * Value references are the plant's (fmu/plant/variables.def): pump_speed_cmd and the
 * parameters of the event indicators' formulas.  At every root found, and where CVODE fails,
 * the event indicators the FMU returns are compared with their formulas (docs/platforms.md)
 * evaluated here from the FMU's states and parameters: "event t max|z - formula| z...".
 * Rows: "t angle velocity p1 p2" as C99 hexadecimal floats, every H.  Exit 0 at T_END, 3 when
 * CVODE fails (its flag and time on stderr and in a "fail" row), 1 on an FMI error. */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_config.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "fmi2Functions.h"

#define NX 6
#define NZ 8

typedef struct Plant {
    const double *u; /* lazy input: value k at t = k*h, n values */
    long n;
    double h;
    void *lib;
    fmi2Component c;
    fmi2SetTimeTYPE *set_time;
    fmi2SetContinuousStatesTYPE *set_x;
    fmi2GetContinuousStatesTYPE *get_x;
    fmi2GetDerivativesTYPE *get_dx;
    fmi2GetEventIndicatorsTYPE *get_z;
    fmi2GetNominalsOfContinuousStatesTYPE *get_nominals;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2EnterEventModeTYPE *enter_event;
    fmi2NewDiscreteStatesTYPE *new_discrete;
    fmi2EnterContinuousTimeModeTYPE *enter_ct;
    fmi2CompletedIntegratorStepTYPE *completed;
} Plant;

static int fmi_failed;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                 fmi2String category, fmi2String message, ...) {
    (void)env, (void)name;
    if (status >= fmi2Warning) fprintf(stderr, "[%s] %s\n", category, message);
}

static void *sym(Plant *p, const char *name) {
    void *f = dlsym(p->lib, name);
    if (!f) {
        fprintf(stderr, "me_cvode: %s not exported\n", name);
        exit(1);
    }
    return f;
}

#define CHECK(call)                                                          \
    do {                                                                     \
        if ((call) > fmi2Warning) {                                          \
            fprintf(stderr, "me_cvode: %s failed\n", #call);                 \
            fmi_failed = 1;                                                  \
        }                                                                    \
    } while (0)

static int rhs(double t, N_Vector x, N_Vector dx, void *user) {
    Plant *p = user;
    CHECK(p->set_time(p->c, t));
    CHECK(p->set_x(p->c, NV_DATA_S(x), NX));
    CHECK(p->get_dx(p->c, NV_DATA_S(dx), NX));
    return fmi_failed ? -1 : 0;
}

static double interpolated(const Plant *p, double t) {
    double pos = t / p->h;
    long k = (long)floor(pos);
    if (k < 0) return p->u[0];
    if (k >= p->n - 1) return p->u[p->n - 1];
    return p->u[k] + (pos - (double)k) * (p->u[k + 1] - p->u[k]);
}

static int roots(double t, N_Vector x, double *z, void *user) {
    Plant *p = user;
    CHECK(p->set_time(p->c, t));
    if (p->u) {
        const fmi2ValueReference vr_u = 1;
        const double u = interpolated(p, t);
        CHECK(p->set_real(p->c, &vr_u, 1, &u));
    }
    CHECK(p->set_x(p->c, NV_DATA_S(x), NX));
    CHECK(p->get_z(p->c, z, NZ));
    return fmi_failed ? -1 : 0;
}

/* The FMU's indicators against their formulas (variables.def, fmu/plant/model.c). */
static void check_indicators(Plant *p, double t, const char *why) {
    const fmi2ValueReference vr[6] = {113, 114, 115, 132, 127, 128};
    double par[6], x[NX], z[NZ], f[NZ];
    CHECK(p->get_real(p->c, vr, 6, par));
    CHECK(p->get_x(p->c, x, NX));
    CHECK(p->get_z(p->c, z, NZ));
    const double p_tank = par[0], p_crack = par[1], p_relief = par[2], p_cav = par[3];
    const double phi_min = par[4], phi_max = par[5];
    f[0] = x[2] - (p_tank - p_crack);
    f[1] = x[3] - (p_tank - p_crack);
    f[2] = p_relief - x[2];
    f[3] = p_relief - x[3];
    f[4] = x[2] - p_cav;
    f[5] = x[3] - p_cav;
    f[6] = x[0] - phi_min;
    f[7] = phi_max - x[0];
    double worst = 0.0;
    for (int i = 0; i < NZ; i++) worst = fmax(worst, fabs(z[i] - f[i]));
    printf("%s %.17g %.3g", why, t, worst);
    for (int i = 0; i < NZ; i++) printf(" %.6g", z[i]);
    printf(" states");
    for (int i = 0; i < NX; i++) printf(" %.9g", x[i]);
    printf("\n");
}

static void event_iteration(Plant *p) {
    fmi2EventInfo info;
    CHECK(p->enter_event(p->c));
    do {
        CHECK(p->new_discrete(p->c, &info));
    } while (info.newDiscreteStatesNeeded && !fmi_failed);
    CHECK(p->enter_ct(p->c));
}

int main(int argc, char **argv) {
    if (argc != 9) {
        fprintf(stderr, "usage: me_cvode PLANT.so GUID T_END H RTOL MXSTEP (const U | file PATH | hold PATH | lazy PATH)\n");
        return 2;
    }
    const double t_end = atof(argv[3]), h = atof(argv[4]), rtol = atof(argv[5]);
    const long mxstep = atol(argv[6]);
    const long n = lround(t_end / h);
    double *u = malloc((size_t)n * sizeof *u);
    if (!u) return 1;
    if (strcmp(argv[7], "const") && strcmp(argv[7], "file") && strcmp(argv[7], "lazy") && strcmp(argv[7], "hold")) {
        fprintf(stderr, "me_cvode: input mode %s: expected const, file, hold or lazy\n", argv[7]);
        return 2;
    }
    if (!strcmp(argv[7], "const")) {
        for (long k = 0; k < n; k++) u[k] = atof(argv[8]);
    } else {
        FILE *in = fopen(argv[8], "r");
        if (!in) {
            fprintf(stderr, "me_cvode: cannot read %s\n", argv[8]);
            return 2;
        }
        for (long k = 0; k < n; k++)
            if (fscanf(in, "%lf", &u[k]) != 1) {
                fprintf(stderr, "me_cvode: %s has %ld values, expected %ld (one per H)\n", argv[8], k, n);
                return 2;
            }
        fclose(in);
    }

    const int lazy = !strcmp(argv[7], "lazy"), hold = !strcmp(argv[7], "hold");
    Plant p = {0};
    if (lazy) {
        p.u = u;
        p.n = n;
        p.h = h;
    }
    p.lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!p.lib) {
        fprintf(stderr, "me_cvode: %s\n", dlerror());
        return 1;
    }
    fmi2InstantiateTYPE *instantiate = sym(&p, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = sym(&p, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter_init = sym(&p, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init = sym(&p, "fmi2ExitInitializationMode");
    p.set_time = sym(&p, "fmi2SetTime");
    p.set_x = sym(&p, "fmi2SetContinuousStates");
    p.get_x = sym(&p, "fmi2GetContinuousStates");
    p.get_dx = sym(&p, "fmi2GetDerivatives");
    p.get_z = sym(&p, "fmi2GetEventIndicators");
    p.get_nominals = sym(&p, "fmi2GetNominalsOfContinuousStates");
    p.get_real = sym(&p, "fmi2GetReal");
    p.set_real = sym(&p, "fmi2SetReal");
    p.enter_event = sym(&p, "fmi2EnterEventMode");
    p.new_discrete = sym(&p, "fmi2NewDiscreteStates");
    p.enter_ct = sym(&p, "fmi2EnterContinuousTimeMode");
    p.completed = sym(&p, "fmi2CompletedIntegratorStep");
    static const fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    p.c = instantiate("plant", fmi2ModelExchange, argv[2], NULL, &cb, fmi2False, fmi2False);
    if (!p.c) return 1;
    const fmi2ValueReference vr_u = 1; /* pump_speed_cmd */
    CHECK(setup(p.c, fmi2True, rtol, 0.0, fmi2False, 0.0));
    CHECK(enter_init(p.c));
    CHECK(p.set_real(p.c, &vr_u, 1, &u[0]));
    CHECK(exit_init(p.c));
    fmi2EventInfo info;
    do {
        CHECK(p.new_discrete(p.c, &info));
    } while (info.newDiscreteStatesNeeded && !fmi_failed);
    CHECK(p.enter_ct(p.c));
    if (fmi_failed) return 1;

#if SUNDIALS_VERSION_MAJOR >= 7
    SUNContext ctx;
    if (SUNContext_Create(SUN_COMM_NULL, &ctx)) return 1;
#else
    SUNContext ctx;
    if (SUNContext_Create(NULL, &ctx)) return 1;
#endif
    N_Vector x = N_VNew_Serial(NX, ctx), atol_v = N_VNew_Serial(NX, ctx);
    CHECK(p.get_x(p.c, NV_DATA_S(x), NX));
    CHECK(p.get_nominals(p.c, NV_DATA_S(atol_v), NX));
    for (int i = 0; i < NX; i++) NV_Ith_S(atol_v, i) *= rtol;
    void *cv = CVodeCreate(CV_BDF, ctx);
    SUNMatrix A = SUNDenseMatrix(NX, NX, ctx);
    SUNLinearSolver LS = SUNLinSol_Dense(x, A, ctx);
    if (CVodeInit(cv, rhs, 0.0, x) || CVodeSVtolerances(cv, rtol, atol_v) ||
        CVodeSetUserData(cv, &p) || CVodeSetLinearSolver(cv, LS, A) || CVodeRootInit(cv, NZ, roots) ||
        CVodeSetMaxNumSteps(cv, mxstep) || CVodeSetNoInactiveRootWarn(cv)) {
        fprintf(stderr, "me_cvode: CVODE setup failed\n");
        return 1;
    }
    long events = 0;
    double t = 0.0;
    for (long k = 0; k < n; k++) {
        const double t_out = (double)(k + 1) * h;
        if (!lazy && k > 0 && u[k] != u[k - 1]) { /* the command changes: a restart, as after an event */
            CHECK(p.set_real(p.c, &vr_u, 1, &u[k]));
            CHECK(p.get_x(p.c, NV_DATA_S(x), NX));
            if (!hold) CVodeReInit(cv, t, x);
        }
        while (t < t_out) {
            const int flag = CVode(cv, t_out, x, &t, CV_NORMAL);
            CHECK(p.set_time(p.c, t));
            CHECK(p.set_x(p.c, NV_DATA_S(x), NX));
            if (fmi_failed) return 1;
            if (flag < 0) {
                long steps = 0;
                CVodeGetNumSteps(cv, &steps);
                fprintf(stderr, "me_cvode: CVode flag %d at t = %.17g (%ld steps, %ld events)\n", flag,
                        t, steps, events);
                check_indicators(&p, t, "fail");
                return 3;
            }
            fmi2Boolean enter = fmi2False, terminate = fmi2False;
            CHECK(p.completed(p.c, fmi2True, &enter, &terminate));
            if (flag == CV_ROOT_RETURN || enter) {
                events++;
                check_indicators(&p, t, "event");
                event_iteration(&p);
                CHECK(p.get_x(p.c, NV_DATA_S(x), NX));
                CVodeReInit(cv, t, x);
            }
        }
        if (lazy) { /* fmusim sets the input at each output point too */
            const double uk = interpolated(&p, t);
            CHECK(p.set_real(p.c, &vr_u, 1, &uk));
        }
        const fmi2ValueReference vr_out[4] = {10, 12, 13, 14}; /* angle velocity p1 p2 */
        double y[4];
        CHECK(p.get_real(p.c, vr_out, 4, y));
        printf("%a %a %a %a %a\n", t, y[0], y[1], y[2], y[3]);
    }
    long steps = 0;
    CVodeGetNumSteps(cv, &steps);
    fprintf(stderr, "me_cvode: reached t = %.17g, %ld steps, %ld events\n", t, steps, events);
    return 0;
}
