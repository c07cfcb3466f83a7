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
#include "snapshot.h"

const char *const LOG_CATEGORY_NAMES[N_LOG_CATEGORIES] = {"logEvents", "logStatusWarning",
                                                           "logStatusError", "logCalls"};
const char *const LOG_CATEGORY_DESCRIPTIONS[N_LOG_CATEGORIES] = {
    "Initialization, resets and parameter changes", "Messages with status fmi2Warning",
    "Messages with status fmi2Error", "Every call of an fmi2 function"};

/* ---------------------------------------------------------------- states allowed per call */

#define ME_MODES (ST_EventMode | ST_ContinuousTimeMode)
#define ANY_LIVE_STATE                                                                     \
    (ST_Instantiated | ST_InitializationMode | ST_StepComplete | ST_StepFailed |           \
     ST_Terminated | ST_Error | ME_MODES)

#define ALLOW_SetDebugLogging ANY_LIVE_STATE
#define ALLOW_SetupExperiment ST_Instantiated
#define ALLOW_EnterInitializationMode ST_Instantiated
#define ALLOW_ExitInitializationMode ST_InitializationMode
#define ALLOW_Terminate (ST_StepComplete | ST_StepFailed | ME_MODES)
#define ALLOW_Reset ANY_LIVE_STATE
#define ALLOW_Get (ST_InitializationMode | ST_StepComplete | ST_StepFailed | ST_Terminated | ST_Error | ME_MODES)
#define ALLOW_Set (ST_Instantiated | ST_InitializationMode | ST_StepComplete | ME_MODES)
#define ALLOW_GetFMUstate ANY_LIVE_STATE
#define ALLOW_SetFMUstate ANY_LIVE_STATE
#define ALLOW_FreeFMUstate ANY_LIVE_STATE
#define ALLOW_SerializedFMUstateSize ANY_LIVE_STATE
#define ALLOW_SerializeFMUstate ANY_LIVE_STATE
#define ALLOW_DeSerializeFMUstate ANY_LIVE_STATE
#define ALLOW_GetDirectionalDerivative (ST_InitializationMode | ST_StepComplete | ST_StepFailed | ST_Terminated | ST_Error | ME_MODES)
#define ALLOW_SetRealInputDerivatives (ST_Instantiated | ST_InitializationMode | ST_StepComplete)
#define ALLOW_GetRealOutputDerivatives (ST_StepComplete | ST_StepFailed | ST_Terminated | ST_Error)
#define ALLOW_DoStep ST_StepComplete
#define ALLOW_CancelStep 0
#define ALLOW_GetStatus (ST_StepComplete | ST_StepFailed | ST_Terminated)
/* Model Exchange (FMI 2.0.x section 3.2.3) */
#define ALLOW_EnterEventMode ST_ContinuousTimeMode
#define ALLOW_NewDiscreteStates ST_EventMode
#define ALLOW_EnterContinuousTimeMode ST_EventMode
#define ALLOW_ContinuousTime ST_ContinuousTimeMode
#define ALLOW_SetTime (ST_EventMode | ST_ContinuousTimeMode)
#define ALLOW_GetStates (ST_InitializationMode | ME_MODES | ST_Terminated | ST_Error)
#define ALLOW_Nominals (ST_Instantiated | ALLOW_GetStates)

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
    case ST_EventMode: return "EventMode";
    case ST_ContinuousTimeMode: return "ContinuousTimeMode";
    }
    return "?";
}

static void allowed_names(unsigned int mask, char *buf, size_t len) {
    buf[0] = '\0';
    if (mask == 0) {
        snprintf(buf, len, "none");
        return;
    }
    for (unsigned int bit = 1; bit <= ST_ContinuousTimeMode; bit <<= 1) {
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
    } else if (fmuType != fmi2CoSimulation && !(MODEL_HAS_ME && fmuType == fmi2ModelExchange)) {
        snprintf(why, sizeof why, "fmi2Instantiate: fmuType is %s (%d); this FMU supports %s.",
                 fmuType == fmi2ModelExchange ? "fmi2ModelExchange" : "unknown", (int)fmuType,
                 MODEL_HAS_ME ? "fmi2ModelExchange and fmi2CoSimulation" : "only fmi2CoSimulation");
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
    m->model_exchange = fmuType == fmi2ModelExchange;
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

/* Parameters checked, then the model initialized (outputs up to date). */
static fmi2Status initialize_now(ModelInstance *m) {
    Vars before = m->v;
    fmi2Status st = model_check(m);
    if (st <= fmi2Warning) st = model_initialize(m);
#if MODEL_HAS_ME
    if (m->model_exchange && st <= fmi2Warning) {
        fmi2Status st2 = model_me_evaluate(m);
        if (st2 > st) st = st2;
    }
#endif
    if (!outputs_finite(m, &before, "Initialization") && st <= fmi2Warning) st = fmi2Error;
    if (st <= fmi2Warning) m->outputs_stale = 0;
    return st;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK_STATE(fmi2ExitInitializationMode, ALLOW_ExitInitializationMode);
    fmi2Status st = initialize_now(m);
    if (st > fmi2Warning) return fail(m);
    m->state = m->model_exchange ? ST_EventMode : ST_StepComplete;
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
    static const char *const type_names[] = {"Real", "Integer", "Boolean"};
    int i = var_index(vr);
    if (i < 0) {
        core_log(m, LOG_ERROR, "%s: unknown value reference %u.", fn, vr);
        return NULL;
    }
    const VarInfo *x = &VAR_TABLE[i];
    if (x->type != type) {
        core_log(m, LOG_ERROR, "%s: variable %s (vr %u) is of type %s, not %s.", fn, x->name,
                 vr, type_names[x->type], type_names[type]);
        return NULL;
    }
    return x;
}

/* In initialization mode outputs are computed on demand. */
static fmi2Status refresh_outputs(ModelInstance *m) {
    if (!m->outputs_stale) return fmi2OK;
    if (m->state == ST_InitializationMode) return initialize_now(m);
#if MODEL_HAS_ME
    /* Model Exchange: outputs, derivatives and event indicators follow the time, the states
     * and the inputs; evaluated when read after any of them changed */
    if (m->model_exchange && (m->state & ME_MODES)) {
        Vars before = m->v;
        fmi2Status st = model_me_evaluate(m);
        if (!outputs_finite(m, &before, "Model evaluation") && st <= fmi2Warning) st = fmi2Error;
        if (st <= fmi2Warning) m->outputs_stale = 0;
        return st;
    }
#endif
    return fmi2OK;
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
    else if (x->causality == CA_local)
        why = "it is calculated by the FMU";
    else if (x->causality == CA_parameter && x->variability == VA_fixed &&
             (m->state & (ST_StepComplete | ME_MODES)))
        why = "it is a fixed parameter, settable only before fmi2ExitInitializationMode";
    else if (x->causality == CA_parameter && m->state == ST_ContinuousTimeMode)
        why = "a tunable parameter changes only in event mode";
    else if (x->causality == CA_input && m->state == ST_ContinuousTimeMode &&
             x->variability != VA_continuous)
        why = "a discrete input changes only in event mode";
    if (!why) return 1;
    core_log(m, LOG_ERROR, "%s: cannot set %s: %s.", fn, x->name, why);
    return 0;
}

/* The values of a set call are all checked before any is written; a tunable parameter changed
 * during the simulation is checked with the model's rules, and rolled back if refused. */
#define DEFINE_SET(TYPE, CTYPE, VALID, SHOW)                                               \
    fmi2Status fmi2Set##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,   \
                             const CTYPE value[]) {                                        \
        CHECK_STATE(fmi2Set##TYPE, ALLOW_Set);                                             \
        if (null_array(m, "fmi2Set" #TYPE, nvr, vr, value)) return fail(m);                \
        int params = 0;                                                                    \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *x = lookup(m, "fmi2Set" #TYPE, vr[i], VT_##TYPE);               \
            if (!x || !settable(m, "fmi2Set" #TYPE, x)) return fail(m);                    \
            if (!(VALID)) {                                                                \
                core_log(m, LOG_ERROR, "fmi2Set" #TYPE ": %s = " SHOW " is not a valid "   \
                         "value; expected a finite number.", x->name, value[i]);           \
                return fail(m);                                                            \
            }                                                                              \
            params |= x->causality == CA_parameter;                                        \
        }                                                                                  \
        Vars before = m->v;                                                                \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *x = &VAR_TABLE[var_index(vr[i])];                               \
            *(VSPHS_CTYPE_##TYPE *)((char *)&m->v + x->offset) =                           \
                (VSPHS_CTYPE_##TYPE)value[i];                                              \
        }                                                                                  \
        m->outputs_stale = 1;                                                              \
        if (params && (m->state & (ST_StepComplete | ME_MODES))) {                                       \
            if (model_check(m) > fmi2Warning) {                                            \
                m->v = before;                                                             \
                return fail(m);                                                            \
            }                                                                              \
            core_log(m, LOG_EVENTS, "Tunable parameter changed at t = %.16g.", m->time);  \
        }                                                                                  \
        return fmi2OK;                                                                     \
    }

DEFINE_SET(Real, fmi2Real, isfinite(value[i]), "%.16g")
DEFINE_SET(Integer, fmi2Integer, 1, "%d")
DEFINE_SET(Boolean, fmi2Boolean, 1, "%d")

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

/* FMU states are snapshots (snapshot.c): plain numbers, serialized behind a checked header. */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_STATE(fmi2GetFMUstate, ALLOW_GetFMUstate);
    if (!FMUstate) return refuse(m, "fmi2GetFMUstate: FMUstate is NULL.");
    if (*FMUstate && ((const Snapshot *)*FMUstate)->tag != m->state_tag)
        return refuse(m, "fmi2GetFMUstate: *FMUstate is neither NULL nor a state of this FMU.");
    Snapshot *p = *FMUstate ? (Snapshot *)*FMUstate : mem_alloc(&m->cb, sizeof *p);
    if (!p) return refuse(m, "fmi2GetFMUstate: out of memory.");
    snapshot_take(m, p);
    *FMUstate = p;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK_STATE(fmi2SetFMUstate, ALLOW_SetFMUstate);
    if (!FMUstate) return refuse(m, "fmi2SetFMUstate: FMUstate is NULL.");
    if (!snapshot_valid(m, FMUstate))
        return refuse(m, "fmi2SetFMUstate: FMUstate is not a state of this FMU.");
    snapshot_restore(m, FMUstate);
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
    *size = snapshot_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    CHECK_STATE(fmi2SerializeFMUstate, ALLOW_SerializeFMUstate);
    size_t need = snapshot_serialized_size();
    if (!FMUstate || !serializedState || size < need)
        return refuse(m, "fmi2SerializeFMUstate: expected a state and a buffer of %zu bytes but "
                      "got %s, %zu bytes.", need, FMUstate ? "a state" : "NULL", size);
    if (((const Snapshot *)FMUstate)->tag != m->state_tag)
        return refuse(m, "fmi2SerializeFMUstate: FMUstate is not a state of this FMU.");
    snapshot_serialize(m, FMUstate, (unsigned char *)serializedState);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    CHECK_STATE(fmi2DeSerializeFMUstate, ALLOW_DeSerializeFMUstate);
    if (!serializedState || !FMUstate)
        return refuse(m, "fmi2DeSerializeFMUstate: serializedState or FMUstate is NULL.");
    Snapshot snap;
    char why[512];
    if (snapshot_deserialize(m, (const unsigned char *)serializedState, size, &snap, why, sizeof why))
        return refuse(m, "fmi2DeSerializeFMUstate: %s.", why);
    if (*FMUstate && ((const Snapshot *)*FMUstate)->tag != m->state_tag)
        return refuse(m, "fmi2DeSerializeFMUstate: *FMUstate is neither NULL nor a state of "
                      "this FMU.");
    Snapshot *p = *FMUstate ? (Snapshot *)*FMUstate : mem_alloc(&m->cb, sizeof *p);
    if (!p) return refuse(m, "fmi2DeSerializeFMUstate: out of memory.");
    *p = snap;
    *FMUstate = p;
    return fmi2OK;
}

/* ------------------------------------------------------------ Model Exchange (me.def) */

#if MODEL_HAS_ME
static int n_ok(ModelInstance *m, const char *fn, size_t n, size_t want, const void *a) {
    if (n == want && (n == 0 || a)) return 1;
    core_log(m, LOG_ERROR, "%s: expected an array of %zu values but got %zu%s.", fn, want, n,
             a ? "" : " (NULL)");
    return 0;
}

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    CHECK_STATE(fmi2EnterEventMode, ALLOW_EnterEventMode);
    m->state = ST_EventMode;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    CHECK_STATE(fmi2NewDiscreteStates, ALLOW_NewDiscreteStates);
    if (!info) return refuse(m, "fmi2NewDiscreteStates: fmi2EventInfo is NULL.");
    double next = INFINITY;
    fmi2Status st = model_me_event(m, &next);
    if (st > fmi2Warning) return fail(m);
    m->outputs_stale = 1;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = isfinite(next) ? fmi2True : fmi2False;
    info->nextEventTime = isfinite(next) ? next : 0.0;
    return st;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    CHECK_STATE(fmi2EnterContinuousTimeMode, ALLOW_EnterContinuousTimeMode);
    m->state = ST_ContinuousTimeMode;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_STATE(fmi2CompletedIntegratorStep, ALLOW_ContinuousTime);
    if (!enterEventMode || !terminateSimulation)
        return refuse(m, "fmi2CompletedIntegratorStep: enterEventMode or terminateSimulation is NULL.");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    CHECK_STATE(fmi2SetTime, ALLOW_SetTime);
    if (!isfinite(time) || time < m->start_time)
        return refuse(m, "fmi2SetTime: expected a finite time >= startTime = %.16g but was %.16g.",
                      m->start_time, time);
    m->time = time;
    m->outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK_STATE(fmi2SetContinuousStates, ALLOW_ContinuousTime);
    if (!n_ok(m, "fmi2SetContinuousStates", nx, N_STATES, x)) return fail(m);
    for (size_t i = 0; i < nx; i++)
        if (!isfinite(x[i]))
            return refuse(m, "fmi2SetContinuousStates: %s = %g is not finite.",
                          VAR_TABLE[ME_STATES[i].state].name, x[i]);
    model_me_set_states(m, x);
    m->outputs_stale = 1;
    return fmi2OK;
}

/* Reads derivatives (idx NULL) or event indicators after an evaluation. */
static fmi2Status get_locals(ModelInstance *m, const char *fn, const int *idx, size_t want,
                             fmi2Real out[], size_t n) {
    if (!n_ok(m, fn, n, want, out)) return fail(m);
    fmi2Status st = refresh_outputs(m);
    if (st > fmi2Warning) return fail(m);
    for (size_t i = 0; i < n; i++) {
        int k = idx ? idx[i] : ME_STATES[i].derivative;
        out[i] = *(const double *)((const char *)&m->v + VAR_TABLE[k].offset);
        if (!isfinite(out[i]))
            return refuse(m, "%s at t = %.16g: %s = %g is not finite.", fn, m->time,
                          VAR_TABLE[k].name, out[i]);
    }
    return st;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    CHECK_STATE(fmi2GetDerivatives, ALLOW_GetStates);
    return get_locals(m, "fmi2GetDerivatives", NULL, N_STATES, dx, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    CHECK_STATE(fmi2GetEventIndicators, ALLOW_GetStates);
    return get_locals(m, "fmi2GetEventIndicators", ME_EVENT_INDICATORS, N_EVENT_INDICATORS, z, nz);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK_STATE(fmi2GetContinuousStates, ALLOW_GetStates);
    if (!n_ok(m, "fmi2GetContinuousStates", nx, N_STATES, x)) return fail(m);
    fmi2Status st = refresh_outputs(m); /* in initialization mode: the initial states */
    if (st > fmi2Warning) return fail(m);
    model_me_get_states(m, x);
    return st;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominals[], size_t nx) {
    CHECK_STATE(fmi2GetNominalsOfContinuousStates, ALLOW_Nominals);
    if (!n_ok(m, "fmi2GetNominalsOfContinuousStates", nx, N_STATES, nominals)) return fail(m);
    for (size_t i = 0; i < nx; i++) nominals[i] = ME_STATES[i].nominal;
    return fmi2OK;
}
#endif
