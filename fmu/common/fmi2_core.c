/* The FMI 2.0 co-simulation interface, shared by all models of the project.  Every fmi2
 * function checks the call sequence against the table of states in which it is allowed, and
 * answers an illegal call with fmi2Error and a logged reason, leaving the instance as it was.
 * Any other fmi2Error (a refused argument or value, a failed computation) is logged and moves
 * the instance to the Error state (FMI 2.0.x section 2.1.3: the instance cannot go on; from
 * Error only fmi2Get*, fmi2SetFMUstate & co, fmi2Reset and fmi2FreeInstance are allowed).
 * No output ever holds a non-finite value: one that came out non-finite keeps its last value
 * and the call fails. */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"

const char *const LOG_CATEGORY_NAMES[N_LOG_CATEGORIES] = {"logEvents", "logStatusWarning",
                                                           "logStatusError", "logCalls"};
const char *const LOG_CATEGORY_DESCRIPTIONS[N_LOG_CATEGORIES] = {
    "Initialization, resets and parameter changes", "Messages with status fmi2Warning",
    "Messages with status fmi2Error", "Every call of an fmi2 function"};

/* ---------------------------------------------------------------- states allowed per call */

#define ANY_LIVE_STATE                                                                     \
    (ST_Instantiated | ST_InitializationMode | ST_StepComplete | ST_StepFailed |           \
     ST_Terminated | ST_Error)

#define ALLOW_SetDebugLogging ANY_LIVE_STATE
#define ALLOW_SetupExperiment ST_Instantiated
#define ALLOW_EnterInitializationMode ST_Instantiated
#define ALLOW_ExitInitializationMode ST_InitializationMode
#define ALLOW_Terminate (ST_StepComplete | ST_StepFailed)
#define ALLOW_Reset ANY_LIVE_STATE
#define ALLOW_Get (ST_InitializationMode | ST_StepComplete | ST_StepFailed | ST_Terminated | ST_Error)
#define ALLOW_Set (ST_Instantiated | ST_InitializationMode | ST_StepComplete)
#define ALLOW_GetFMUstate (ST_Instantiated | ST_InitializationMode | ST_StepComplete | ST_StepFailed | ST_Terminated | ST_Error)
#define ALLOW_SetFMUstate (ST_Instantiated | ST_InitializationMode | ST_StepComplete | ST_StepFailed | ST_Terminated | ST_Error)
#define ALLOW_FreeFMUstate ANY_LIVE_STATE
#define ALLOW_SerializedFMUstateSize ANY_LIVE_STATE
#define ALLOW_SerializeFMUstate ANY_LIVE_STATE
#define ALLOW_DeSerializeFMUstate (ST_Instantiated | ST_InitializationMode | ST_StepComplete | ST_StepFailed | ST_Terminated | ST_Error)
#define ALLOW_GetDirectionalDerivative (ST_InitializationMode | ST_StepComplete | ST_StepFailed | ST_Terminated | ST_Error)
#define ALLOW_SetRealInputDerivatives (ST_Instantiated | ST_InitializationMode | ST_StepComplete)
#define ALLOW_GetRealOutputDerivatives (ST_StepComplete | ST_StepFailed | ST_Terminated | ST_Error)
#define ALLOW_DoStep ST_StepComplete
#define ALLOW_CancelStep 0
#define ALLOW_GetStatus (ST_StepComplete | ST_StepFailed | ST_Terminated)

static const char *state_name(FmuState s) {
    switch (s) {
    case ST_StartAndEnd: return "StartAndEnd";
    case ST_Instantiated: return "Instantiated";
    case ST_InitializationMode: return "InitializationMode";
    case ST_StepComplete: return "StepComplete";
    case ST_StepFailed: return "StepFailed";
    case ST_Terminated: return "Terminated";
    case ST_Error: return "Error";
    case ST_Fatal: return "Fatal";
    }
    return "?";
}

static void allowed_names(unsigned int mask, char *buf, size_t len) {
    buf[0] = '\0';
    if (mask == 0) {
        snprintf(buf, len, "none");
        return;
    }
    for (unsigned int bit = 1; bit <= ST_Fatal; bit <<= 1) {
        if (mask & bit) {
            size_t n = strlen(buf);
            snprintf(buf + n, len - n, "%s%s", n ? ", " : "", state_name((FmuState)bit));
        }
    }
}

/* ---------------------------------------------------------------------------- logging */

void core_log(ModelInstance *m, int category, const char *fmt, ...) {
    if (!m || !m->cb.logger) return;
    int always = category == LOG_ERROR || category == LOG_WARNING;
    if (!always && !(m->logging_on && (m->log_mask & (1u << category)))) return;
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    fmi2Status status = category == LOG_ERROR ? fmi2Error
                        : category == LOG_WARNING ? fmi2Warning : fmi2OK;
    /* the logger's message is a format string for the importer: pass ours as an argument */
    m->cb.logger(m->cb.componentEnvironment, m->instance_name, status,
                 LOG_CATEGORY_NAMES[category], "%s", msg);
}

/* Checks that `m` is an instance in one of the states `mask`; logs and fails otherwise. */
static int allowed(ModelInstance *m, const char *fn, unsigned int mask) {
    if (!m) return 0;
    core_log(m, LOG_CALLS, "%s", fn);
    if (m->state & mask) return 1;
    char names[256];
    allowed_names(mask, names, sizeof names);
    core_log(m, LOG_ERROR, "Illegal call sequence: %s called in state %s; allowed: %s.", fn,
             state_name(m->state), names);
    return 0;
}

#define CHECK_STATE(fn, mask)                                                              \
    ModelInstance *m = (ModelInstance *)c;                                                 \
    if (!allowed(m, #fn, (mask))) return fmi2Error

static fmi2Status fail(ModelInstance *m) {
    m->state = ST_Error;
    return fmi2Error;
}

/* Logs a refusal and moves the instance to the Error state. */
static fmi2Status refuse(ModelInstance *m, const char *fmt, ...) VSPHS_PRINTF(2, 3);
static fmi2Status refuse(ModelInstance *m, const char *fmt, ...) {
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    core_log(m, LOG_ERROR, "%s", msg);
    return fail(m);
}

static int null_array(ModelInstance *m, const char *fn, size_t n, const void *a, const void *b) {
    if (n > 0 && (!a || !b)) {
        core_log(m, LOG_ERROR, "%s: NULL array with nvr = %zu.", fn, n);
        return 1;
    }
    return 0;
}

/* ---------------------------------------------------------------- memory via callbacks */

/* The importer's allocateMemory/freeMemory when it gives both, else calloc/free: memory is
 * never allocated by one and freed by the other. */
static int own_memory(const fmi2CallbackFunctions *cb) {
    return !cb || !cb->allocateMemory || !cb->freeMemory;
}

static void *mem_alloc(const fmi2CallbackFunctions *cb, size_t n) {
    return own_memory(cb) ? calloc(n, 1) : cb->allocateMemory(n, 1);
}

static void mem_free(const fmi2CallbackFunctions *cb, void *p) {
    if (!p) return;
    if (own_memory(cb))
        free(p);
    else
        cb->freeMemory(p);
}

/* ----------------------------------------------------------------------- version, types */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    CHECK_STATE(fmi2SetDebugLogging, ALLOW_SetDebugLogging);
    if (nCategories > 0 && !categories) {
        return refuse(m, "fmi2SetDebugLogging: categories is NULL with nCategories = %zu.",
                      nCategories);
    }
    unsigned int mask = 0;
    for (size_t i = 0; i < nCategories; i++) {
        int k = 0;
        while (k < N_LOG_CATEGORIES && (!categories[i] || strcmp(categories[i], LOG_CATEGORY_NAMES[k])))
            k++;
        if (k == N_LOG_CATEGORIES) {
            return refuse(m, "fmi2SetDebugLogging: unknown log category \"%s\"; expected "
                          "logEvents, logStatusWarning, logStatusError or logCalls.",
                          categories[i] ? categories[i] : "(null)");
        }
        mask |= 1u << k;
    }
    m->logging_on = loggingOn;
    m->log_mask = nCategories == 0 ? ~0u : mask;
    return fmi2OK;
}

/* ------------------------------------------------------------------ instance life cycle */

static void to_instantiated(ModelInstance *m) {
    vars_set_defaults(&m->v);
    memset(&m->s, 0, sizeof m->s);
    m->time = 0.0;
    m->start_time = 0.0;
    m->stop_time = 0.0;
    m->stop_time_defined = 0;
    m->outputs_stale = 1;
    m->logging_on = m->logging_on_at_instantiate;
    m->log_mask = ~0u;
    m->state = ST_Instantiated;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation; /* the models need no resources: any value, NULL too, is accepted */
    (void)visible;
    if (!functions || !functions->logger) return NULL; /* nowhere to say what went wrong */
    const char *who = instanceName ? instanceName : "(null)";
    char guid[39];
    core_guid(guid);
    const char *reason = NULL;
    char why[256];
    if (!instanceName || !instanceName[0]) {
        reason = "fmi2Instantiate: instanceName is missing; expected a non-empty string.";
    } else if (fmuType != fmi2CoSimulation) {
        snprintf(why, sizeof why, "fmi2Instantiate: fmuType is %s (%d); this FMU supports only "
                 "fmi2CoSimulation.", fmuType == fmi2ModelExchange ? "fmi2ModelExchange" : "unknown",
                 (int)fmuType);
        reason = why;
    } else if (!fmuGUID || strcmp(fmuGUID, guid) != 0) {
        snprintf(why, sizeof why, "fmi2Instantiate: expected GUID %s but was %s.", guid,
                 fmuGUID ? fmuGUID : "(null)");
        reason = why;
    }
    if (reason) {
        functions->logger(functions->componentEnvironment, who, fmi2Error, "logStatusError",
                          "%s", reason);
        return NULL;
    }
    ModelInstance *m = mem_alloc(functions, sizeof *m);
    if (!m) return NULL;
    memset(m, 0, sizeof *m);
    m->cb = *functions;
    m->instance_name = mem_alloc(functions, strlen(instanceName) + 1);
    if (!m->instance_name) {
        mem_free(functions, m);
        return NULL;
    }
    strcpy(m->instance_name, instanceName);
    memcpy(m->guid, guid, sizeof guid);
    /* the GUID's first 8 hex digits as a number: differs between the FMUs */
    m->state_tag = strtoull(guid + 1, NULL, 16) ^ 0x5653504853534e50ULL;
    m->logging_on_at_instantiate = loggingOn;
    to_instantiated(m);
    core_log(m, LOG_EVENTS, "Instantiated %s (%s).", MODEL_IDENTIFIER, guid);
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    ModelInstance *m = (ModelInstance *)c;
    if (!m) return;
    core_log(m, LOG_CALLS, "fmi2FreeInstance");
    fmi2CallbackFunctions cb = m->cb;
    mem_free(&cb, m->instance_name);
    mem_free(&cb, m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    CHECK_STATE(fmi2SetupExperiment, ALLOW_SetupExperiment);
    if (!isfinite(startTime) || (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))) {
        return refuse(m, "fmi2SetupExperiment: expected finite startTime <= stopTime but was "
                      "startTime = %.16g, stopTime = %.16g.", startTime, stopTime);
    }
    if (toleranceDefined)
        core_log(m, LOG_EVENTS, "fmi2SetupExperiment: tolerance %g ignored; the FMU's own "
                 "tolerance parameters apply.", tolerance);
    m->start_time = m->time = startTime;
    m->stop_time = stopTime;
    m->stop_time_defined = stopTimeDefined != fmi2False;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK_STATE(fmi2EnterInitializationMode, ALLOW_EnterInitializationMode);
    m->state = ST_InitializationMode;
    m->outputs_stale = 1;
    return fmi2OK;
}

/* 1 if every Real output is finite; else logs the first that is not, gives every output its
 * value from `before` back and returns 0. */
static int outputs_finite(ModelInstance *m, const Vars *before, const char *fn) {
    const VarInfo *bad = NULL;
    for (int i = 0; i < N_VARS && !bad; i++) {
        const VarInfo *x = &VAR_TABLE[i];
        if (x->causality == CA_output && x->type == VT_Real &&
            !isfinite(*(const double *)((const char *)&m->v + x->offset)))
            bad = x;
    }
    if (!bad) return 1;
    core_log(m, LOG_ERROR, "%s at t = %.16g: output %s = %g is not finite; every output keeps its "
             "previous value.", fn, m->time, bad->name,
             *(const double *)((const char *)&m->v + bad->offset));
    for (int i = 0; i < N_VARS; i++) {
        const VarInfo *x = &VAR_TABLE[i];
        if (x->causality == CA_output)
            memcpy((char *)&m->v + x->offset, (const char *)before + x->offset,
                   x->type == VT_Real ? sizeof(double) : sizeof(int));
    }
    return 0;
}

/* The parameters against their declared ranges (vartable.h), then the model's rules between
 * them. */
static fmi2Status check_parameters(ModelInstance *m) {
    char msg[640];
    if (vars_check_range(&m->v, VARS_PARAMETERS, msg, sizeof msg)) {
        core_log(m, LOG_ERROR, "%s", msg);
        return fmi2Error;
    }
    return model_check(m);
}

/* Parameters checked, then the model initialized (outputs up to date). */
static fmi2Status initialize_now(ModelInstance *m) {
    Vars before = m->v;
    fmi2Status st = check_parameters(m);
    if (st <= fmi2Warning) st = model_initialize(m);
    if (!outputs_finite(m, &before, "Initialization") && st <= fmi2Warning) st = fmi2Error;
    if (st <= fmi2Warning) m->outputs_stale = 0;
    return st;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK_STATE(fmi2ExitInitializationMode, ALLOW_ExitInitializationMode);
    fmi2Status st = initialize_now(m);
    if (st > fmi2Warning) return fail(m);
    m->state = ST_StepComplete;
    core_log(m, LOG_EVENTS, "Initialized at t = %.16g.", m->time);
    return st;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK_STATE(fmi2Terminate, ALLOW_Terminate);
    m->state = ST_Terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK_STATE(fmi2Reset, ALLOW_Reset);
    to_instantiated(m);
    core_log(m, LOG_EVENTS, "Reset.");
    return fmi2OK;
}

/* ------------------------------------------------------------------------- get and set */

static const VarInfo *lookup(ModelInstance *m, const char *fn, fmi2ValueReference vr,
                             VarType type) {
    /* FMI 2.0 reads and writes an Enumeration as an Integer (md_gen.c writes it as one) */
    static const char *const type_names[] = {"Real", "Integer", "Boolean", "Integer"};
    int i = var_index(vr);
    if (i < 0) {
        core_log(m, LOG_ERROR, "%s: unknown value reference %u.", fn, vr);
        return NULL;
    }
    const VarInfo *x = &VAR_TABLE[i];
    /* FMI 2.0: Enumeration variables are read and written with fmi2Get/SetInteger */
    if (x->type != type && !(type == VT_Integer && x->type == VT_Enumeration)) {
        core_log(m, LOG_ERROR, "%s: variable %s (vr %u) is of type %s, not %s.", fn, x->name,
                 vr, type_names[x->type], type_names[type]);
        return NULL;
    }
    return x;
}

/* In initialization mode outputs are computed on demand. */
static fmi2Status refresh_outputs(ModelInstance *m) {
    if (m->state != ST_InitializationMode || !m->outputs_stale) return fmi2OK;
    return initialize_now(m);
}

#define DEFINE_GET(TYPE, CTYPE)                                                            \
    fmi2Status fmi2Get##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,   \
                             CTYPE value[]) {                                              \
        CHECK_STATE(fmi2Get##TYPE, ALLOW_Get);                                             \
        if (null_array(m, "fmi2Get" #TYPE, nvr, vr, value)) return fail(m);                \
        for (size_t i = 0; i < nvr; i++) /* all checked before any is written */           \
            if (!lookup(m, "fmi2Get" #TYPE, vr[i], VT_##TYPE)) return fail(m);             \
        fmi2Status st = refresh_outputs(m);                                                \
        if (st > fmi2Warning) return fail(m);                                              \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *x = &VAR_TABLE[var_index(vr[i])];                               \
            value[i] = *(const VSPHS_CTYPE_##TYPE *)((const char *)&m->v + x->offset);     \
        }                                                                                  \
        return st;                                                                         \
    }

DEFINE_GET(Real, fmi2Real)
DEFINE_GET(Integer, fmi2Integer)
DEFINE_GET(Boolean, fmi2Boolean)

/* May variable x take a new value in the current state? */
static int settable(ModelInstance *m, const char *fn, const VarInfo *x) {
    const char *why = NULL;
    if (x->causality == CA_output)
        why = "it is an output";
    else if (x->causality == CA_parameter && x->variability == VA_fixed &&
             m->state == ST_StepComplete)
        why = "it is a fixed parameter, settable only before fmi2ExitInitializationMode";
    if (!why) return 1;
    core_log(m, LOG_ERROR, "%s: cannot set %s: %s.", fn, x->name, why);
    return 0;
}

/* The values of a set call are all checked before any is written; a tunable parameter changed
 * during the simulation is checked with the model's rules, and rolled back if refused. */
#define DEFINE_SET(TYPE, CTYPE, VALID)                                                     \
    fmi2Status fmi2Set##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,   \
                             const CTYPE value[]) {                                        \
        CHECK_STATE(fmi2Set##TYPE, ALLOW_Set);                                             \
        if (null_array(m, "fmi2Set" #TYPE, nvr, vr, value)) return fail(m);                \
        int params = 0;                                                                    \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *x = lookup(m, "fmi2Set" #TYPE, vr[i], VT_##TYPE);               \
            if (!x || !settable(m, "fmi2Set" #TYPE, x)) return fail(m);                    \
            char why[640];                                                                 \
            if (!(VALID)) {                                                                \
                core_log(m, LOG_ERROR, "fmi2Set" #TYPE ": %s.", why);                      \
                return fail(m);                                                            \
            }                                                                              \
            params |= x->causality == CA_parameter;                                        \
        }                                                                                  \
        Vars before = m->v;                                                                \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *x = &VAR_TABLE[var_index(vr[i])];                               \
            *(VSPHS_CTYPE_##TYPE *)((char *)&m->v + x->offset) = STORE(value[i]);          \
        }                                                                                  \
        m->outputs_stale = 1;                                                              \
        if (params && m->state == ST_StepComplete) {                                       \
            if (check_parameters(m) > fmi2Warning) {                                            \
                m->v = before;                                                             \
                return fail(m);                                                            \
            }                                                                              \
            core_log(m, LOG_EVENTS, "Tunable parameter changed at t = %.16g.", m->time);  \
        }                                                                                  \
        return fmi2OK;                                                                     \
    }

/* Reals must be finite (their range is checked with the parameters, see vartable.h);
 * Integers and Enumerations must lie in their declared range or items; Booleans are stored
 * as fmi2True or fmi2False whatever nonzero value came. */
#define VALID_REAL !var_check_finite(x, value[i], why, sizeof why)
#define VALID_INTEGER !var_check_value(x, (double)value[i], why, sizeof why)
#define STORE_AS_IS(x) (x)
#define STORE_BOOLEAN(x) ((x) != fmi2False ? fmi2True : fmi2False)
#define STORE STORE_AS_IS
DEFINE_SET(Real, fmi2Real, VALID_REAL)
DEFINE_SET(Integer, fmi2Integer, VALID_INTEGER)
#undef STORE
#define STORE STORE_BOOLEAN
DEFINE_SET(Boolean, fmi2Boolean, 1)
#undef STORE

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    CHECK_STATE(fmi2GetString, ALLOW_Get);
    if (null_array(m, "fmi2GetString", nvr, vr, value)) return fail(m);
    if (nvr > 0)
        return refuse(m, "fmi2GetString: unknown value reference %u (this FMU has no String "
                      "variables).", vr[0]);
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    CHECK_STATE(fmi2SetString, ALLOW_Set);
    if (null_array(m, "fmi2SetString", nvr, vr, value)) return fail(m);
    if (nvr > 0)
        return refuse(m, "fmi2SetString: unknown value reference %u (this FMU has no String "
                      "variables).", vr[0]);
    return fmi2OK;
}

/* ------------------------------------------------------------------------------ stepping */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_STATE(fmi2DoStep, ALLOW_DoStep);
    double t = currentCommunicationPoint, h = communicationStepSize;
    if (!(h > 0.0) || !isfinite(h))
        return refuse(m, "fmi2DoStep: expected communicationStepSize > 0 but was %.16g.", h);
    /* rounding of a master's accumulated time is accepted, a real mismatch is not */
    if (!(fabs(t - m->time) <= 1e-9 * fmax(1.0, fabs(m->time))))
        return refuse(m, "fmi2DoStep: expected currentCommunicationPoint = %.16g but was %.16g.",
                      m->time, t);
    if (!(t + h > t))
        return refuse(m, "fmi2DoStep: communicationStepSize = %.16g is below the resolution of "
                      "the time %.16g; expected a step that advances the time.", h, t);
    char why[640];
    if (vars_check_range(&m->v, VARS_INPUTS, why, sizeof why))
        return refuse(m, "fmi2DoStep at t = %.16g: input %s.", t, why);
    m->time = t;
    Vars before = m->v;
    fmi2Status st = model_do_step(m, h);
    if (!outputs_finite(m, &before, "fmi2DoStep") && st <= fmi2Warning) st = fmi2Error;
    if (st > fmi2Warning) {
        m->state = st == fmi2Discard ? ST_StepFailed : ST_Error;
        return st;
    }
    m->time = t + h;
    return st;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK_STATE(fmi2CancelStep, ALLOW_CancelStep);
    return fmi2Error;
}

/* fmi2Discard: "the slave is not able to return the required status information" (FMI 2.0.x
 * section 4.2.3); a NULL value pointer is refused. */
static fmi2Status no_status(ModelInstance *m, const char *fn, fmi2StatusKind s, const void *value) {
    if (!value) return refuse(m, "%s: value is NULL.", fn);
    core_log(m, LOG_WARNING, "%s: status kind %d is not provided (fmi2DoStep never returns "
             "fmi2Pending).", fn, (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    CHECK_STATE(fmi2GetStatus, ALLOW_GetStatus);
    return no_status(m, "fmi2GetStatus", s, value);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK_STATE(fmi2GetRealStatus, ALLOW_GetStatus);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = m->time;
        return fmi2OK;
    }
    return no_status(m, "fmi2GetRealStatus", s, value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    CHECK_STATE(fmi2GetIntegerStatus, ALLOW_GetStatus);
    return no_status(m, "fmi2GetIntegerStatus", s, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK_STATE(fmi2GetBooleanStatus, ALLOW_GetStatus);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return no_status(m, "fmi2GetBooleanStatus", s, value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    CHECK_STATE(fmi2GetStringStatus, ALLOW_GetStatus);
    return no_status(m, "fmi2GetStringStatus", s, value);
}

/* ------------------------------------------------------- capabilities declared as false */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown, (void)nUnknown, (void)vKnown, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    CHECK_STATE(fmi2GetDirectionalDerivative, ALLOW_GetDirectionalDerivative);
    return refuse(m, "fmi2GetDirectionalDerivative: not provided "
                  "(providesDirectionalDerivative = false).");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    CHECK_STATE(fmi2SetRealInputDerivatives, ALLOW_SetRealInputDerivatives);
    return refuse(m, "fmi2SetRealInputDerivatives: not provided (canInterpolateInputs = false).");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    CHECK_STATE(fmi2GetRealOutputDerivatives, ALLOW_GetRealOutputDerivatives);
    return refuse(m, "fmi2GetRealOutputDerivatives: not provided "
                  "(maxOutputDerivativeOrder = 0).");
}

/* ------------------------------------------------------------------------- FMU state */

/* The state is plain numbers: the variable values, the model's internal state, the time and
 * the FMI state.  Serialized, it is preceded by a header that identifies it. */
typedef struct Snapshot {
    uint64_t tag;  /* the instance's state_tag: refuses pointers that are not a state of this FMU */
    double time, start_time, stop_time;
    int32_t stop_time_defined, state, outputs_stale;
    Vars v;
    ModelState s;
} Snapshot;

typedef struct SerialHeader {
    char magic[8];        /* "VSPHSFMU" */
    uint32_t version;     /* SERIAL_VERSION */
    uint32_t model_state_version;
    uint64_t size;        /* of header and snapshot */
    char guid[40];
} SerialHeader;

#define SERIAL_VERSION 2u


static void take_snapshot(const ModelInstance *m, Snapshot *p) {
    memset(p, 0, sizeof *p);
    p->tag = m->state_tag;
    p->time = m->time;
    p->start_time = m->start_time;
    p->stop_time = m->stop_time;
    p->stop_time_defined = m->stop_time_defined;
    p->state = (int32_t)m->state;
    p->outputs_stale = m->outputs_stale;
    p->v = m->v;
    p->s = m->s;
}

static void restore_snapshot(ModelInstance *m, const Snapshot *p) {
    m->time = p->time;
    m->start_time = p->start_time;
    m->stop_time = p->stop_time;
    m->stop_time_defined = p->stop_time_defined;
    m->state = (FmuState)p->state;
    m->outputs_stale = p->outputs_stale;
    m->v = p->v;
    m->s = p->s;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_STATE(fmi2GetFMUstate, ALLOW_GetFMUstate);
    if (!FMUstate) return refuse(m, "fmi2GetFMUstate: FMUstate is NULL.");
    if (*FMUstate && ((const Snapshot *)*FMUstate)->tag != m->state_tag)
        return refuse(m, "fmi2GetFMUstate: *FMUstate is neither NULL nor a state of this FMU.");
    Snapshot *p = *FMUstate ? (Snapshot *)*FMUstate : mem_alloc(&m->cb, sizeof *p);
    if (!p) return refuse(m, "fmi2GetFMUstate: out of memory.");
    take_snapshot(m, p);
    *FMUstate = p;
    return fmi2OK;
}

static int state_ok(int32_t state) {
    return state == ST_Instantiated || state == ST_InitializationMode ||
           state == ST_StepComplete || state == ST_StepFailed || state == ST_Terminated ||
           state == ST_Error;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK_STATE(fmi2SetFMUstate, ALLOW_SetFMUstate);
    if (!FMUstate) return refuse(m, "fmi2SetFMUstate: FMUstate is NULL.");
    const Snapshot *p = FMUstate;
    if (p->tag != m->state_tag || !state_ok(p->state))
        return refuse(m, "fmi2SetFMUstate: FMUstate is not a state of this FMU.");
    restore_snapshot(m, p);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_STATE(fmi2FreeFMUstate, ALLOW_FreeFMUstate);
    if (FMUstate && *FMUstate && ((const Snapshot *)*FMUstate)->tag != m->state_tag)
        return refuse(m, "fmi2FreeFMUstate: *FMUstate is not a state of this FMU.");
    if (FMUstate && *FMUstate) {
        mem_free(&m->cb, *FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    CHECK_STATE(fmi2SerializedFMUstateSize, ALLOW_SerializedFMUstateSize);
    if (!FMUstate || !size)
        return refuse(m, "fmi2SerializedFMUstateSize: FMUstate or size is NULL.");
    *size = sizeof(SerialHeader) + sizeof(Snapshot);
    return fmi2OK;
}

static void make_header(const ModelInstance *m, SerialHeader *h) {
    memset(h, 0, sizeof *h);
    memcpy(h->magic, "VSPHSFMU", 8);
    h->version = SERIAL_VERSION;
    h->model_state_version = MODEL_STATE_VERSION;
    h->size = sizeof(SerialHeader) + sizeof(Snapshot);
    memcpy(h->guid, m->guid, sizeof h->guid);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    CHECK_STATE(fmi2SerializeFMUstate, ALLOW_SerializeFMUstate);
    size_t need = sizeof(SerialHeader) + sizeof(Snapshot);
    if (!FMUstate || !serializedState || size < need)
        return refuse(m, "fmi2SerializeFMUstate: expected a state and a buffer of %zu bytes but "
                      "got %s, %zu bytes.", need, FMUstate ? "a state" : "NULL", size);
    if (((const Snapshot *)FMUstate)->tag != m->state_tag)
        return refuse(m, "fmi2SerializeFMUstate: FMUstate is not a state of this FMU.");
    SerialHeader h;
    make_header(m, &h);
    memcpy(serializedState, &h, sizeof h);
    memcpy(serializedState + sizeof h, FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    CHECK_STATE(fmi2DeSerializeFMUstate, ALLOW_DeSerializeFMUstate);
    size_t need = sizeof(SerialHeader) + sizeof(Snapshot);
    if (!serializedState || !FMUstate)
        return refuse(m, "fmi2DeSerializeFMUstate: serializedState or FMUstate is NULL.");
    SerialHeader want, got;
    make_header(m, &want);
    if (size < sizeof got)
        return refuse(m, "fmi2DeSerializeFMUstate: expected %zu bytes but got %zu.", need, size);
    memcpy(&got, serializedState, sizeof got);
    const char *what = memcmp(got.magic, want.magic, 8) ? "not a serialized state of this project"
                       : got.version != want.version ? "serialization version differs"
                       : got.model_state_version != want.model_state_version
                           ? "model state version differs"
                       : memcmp(got.guid, want.guid, sizeof got.guid) ? "state of a different FMU (GUID differs)"
                       : got.size != need || size != need ? "size differs"
                       : NULL;
    if (what)
        return refuse(m, "fmi2DeSerializeFMUstate: %s; expected %zu bytes of %s state version "
                      "%u.%u, got %zu bytes.", what, need, MODEL_IDENTIFIER, SERIAL_VERSION,
                      (unsigned)MODEL_STATE_VERSION, size);
    Snapshot snap;
    memcpy(&snap, serializedState + sizeof got, sizeof snap);
    if (snap.tag != m->state_tag || !state_ok(snap.state))
        return refuse(m, "fmi2DeSerializeFMUstate: invalid FMI state %d in the buffer.",
                      (int)snap.state);
    if (*FMUstate && ((const Snapshot *)*FMUstate)->tag != m->state_tag)
        return refuse(m, "fmi2DeSerializeFMUstate: *FMUstate is neither NULL nor a state of "
                      "this FMU.");
    Snapshot *p = *FMUstate ? (Snapshot *)*FMUstate : mem_alloc(&m->cb, sizeof *p);
    if (!p) return refuse(m, "fmi2DeSerializeFMUstate: out of memory.");
    *p = snap;
    *FMUstate = p;
    return fmi2OK;
}
