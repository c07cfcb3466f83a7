/* A small FMI 2.0 co-simulation FMU for the engine's tests (not part of the study): one input
 * and one output of each type, and parameters that make a step fail or an output go NaN at a
 * chosen time, so that a failure can be placed inside a chunk of the compiled kernel.
 *
 *   x  = 0.5 * x_in + i_in + b_in + t_end    (t_end: end of the step just done)
 *   i  = i_in + 1 + steps % 3
 *   b  = !b_in
 *   fmi2DoStep(t, h) with fail_time >= 0 and t >= fail_time: logs and returns fail_status;
 *   with nan_time >= 0 and t >= nan_time: x = NaN.
 *
 * Built by tests/probe.py with the FMI 2.0 headers of the installed fmpy. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

enum { VR_X_IN = 1, VR_I_IN = 2, VR_B_IN = 3, VR_X = 10, VR_I = 11, VR_B = 12,
       VR_FAIL_TIME = 20, VR_FAIL_STATUS = 21, VR_NAN_TIME = 22, VR_GAIN = 23 };

typedef struct Probe {
    fmi2CallbackFunctions cb;
    char name[64];
    double time, x_in, x, fail_time, nan_time, gain;
    int i_in, i, b_in, b, fail_status;
    long steps;
    int initialized;
} Probe;

static void say(Probe *p, fmi2Status st, const char *msg, double t) {
    char text[200];
    snprintf(text, sizeof text, "%s at t = %.9g", msg, t);
    if (p->cb.logger) p->cb.logger(p->cb.componentEnvironment, p->name, st, "logAll", "%s", text);
}

static void outputs(Probe *p) {
    p->x = p->gain * p->x_in + p->i_in + p->b_in + p->time;
    if (p->nan_time >= 0 && p->time > p->nan_time) p->x = NAN;
    p->i = p->i_in + 1 + (int)(p->steps % 3);
    p->b = !p->b_in;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)location, (void)visible, (void)logging;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, "{6b1f3a52-probe-0001}") != 0) return NULL;
    Probe *p = calloc(1, sizeof *p);
    if (!p) return NULL;
    p->cb = *cb;
    snprintf(p->name, sizeof p->name, "%s", name ? name : "probe");
    p->fail_time = -1, p->nan_time = -1, p->fail_status = fmi2Error, p->gain = 0.5;
    return p;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c, (void)on, (void)n, (void)cat;
    return fmi2OK;
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    (void)tol_defined, (void)tol, (void)stop_defined, (void)stop;
    ((Probe *)c)->time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { outputs(c); return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Probe *p = c;
    p->initialized = 1;
    outputs(p);
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Probe *p = c;
    fmi2CallbackFunctions cb = p->cb;
    char name[64];
    memcpy(name, p->name, sizeof name);
    memset(p, 0, sizeof *p);
    p->cb = cb;
    memcpy(p->name, name, sizeof name);
    p->fail_time = -1, p->nan_time = -1, p->fail_status = fmi2Error, p->gain = 0.5;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Probe *p = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case VR_X_IN: v[k] = p->x_in; break;
        case VR_X: v[k] = p->x; break;
        case VR_FAIL_TIME: v[k] = p->fail_time; break;
        case VR_NAN_TIME: v[k] = p->nan_time; break;
        case VR_GAIN: v[k] = p->gain; break;
        default: say(p, fmi2Error, "fmi2GetReal: unknown value reference", p->time); return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Probe *p = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case VR_I_IN: v[k] = p->i_in; break;
        case VR_I: v[k] = p->i; break;
        case VR_FAIL_STATUS: v[k] = p->fail_status; break;
        default: say(p, fmi2Error, "fmi2GetInteger: unknown value reference", p->time); return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Probe *p = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case VR_B_IN: v[k] = p->b_in; break;
        case VR_B: v[k] = p->b; break;
        default: say(p, fmi2Error, "fmi2GetBoolean: unknown value reference", p->time); return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr, (void)v;
    return n ? (say(c, fmi2Error, "fmi2GetString: no String variables", 0), fmi2Error) : fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Probe *p = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case VR_X_IN: p->x_in = v[k]; break;
        case VR_FAIL_TIME: p->fail_time = v[k]; break;
        case VR_NAN_TIME: p->nan_time = v[k]; break;
        case VR_GAIN: p->gain = v[k]; break;
        default: say(p, fmi2Error, "fmi2SetReal: not settable", p->time); return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Probe *p = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case VR_I_IN: p->i_in = v[k]; break;
        case VR_FAIL_STATUS: p->fail_status = v[k]; break;
        default: say(p, fmi2Error, "fmi2SetInteger: not settable", p->time); return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Probe *p = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != VR_B_IN) { say(p, fmi2Error, "fmi2SetBoolean: not settable", p->time); return fmi2Error; }
        p->b_in = v[k] != fmi2False;
    }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr, (void)v;
    return n ? (say(c, fmi2Error, "fmi2SetString: no String variables", 0), fmi2Error) : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Probe *p = c;
    (void)no_prior;
    if (p->fail_time >= 0 && t >= p->fail_time) {
        say(p, (fmi2Status)p->fail_status, "probe: fmi2DoStep fails as asked", t);
        return (fmi2Status)p->fail_status;
    }
    p->time = t + h;
    p->steps++;
    outputs(p);
    return fmi2OK;
}

/* the rest of the interface: not supported by this FMU */
#define UNSUPPORTED(c) (say((Probe *)(c), fmi2Error, "not supported by the probe FMU", 0), fmi2Error)
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return UNSUPPORTED(c); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; return UNSUPPORTED(c); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return UNSUPPORTED(c); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)s, (void)n; return UNSUPPORTED(c); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)s, (void)b, (void)n; return UNSUPPORTED(c); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)s, (void)b, (void)n; return UNSUPPORTED(c); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[]) {
    (void)u, (void)nu, (void)z, (void)nz, (void)du, (void)dz;
    return UNSUPPORTED(c);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { (void)vr, (void)n, (void)o, (void)v; return UNSUPPORTED(c); }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { (void)vr, (void)n, (void)o, (void)v; return UNSUPPORTED(c); }
fmi2Status fmi2CancelStep(fmi2Component c) { return UNSUPPORTED(c); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { (void)k, (void)v; return UNSUPPORTED(c); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k != fmi2LastSuccessfulTime) return UNSUPPORTED(c);
    *v = ((Probe *)c)->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)k, (void)v; return UNSUPPORTED(c); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { (void)k, (void)v; return UNSUPPORTED(c); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)k, (void)v; return UNSUPPORTED(c); }
