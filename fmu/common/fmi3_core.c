/* The FMI 3.0 interface, co-simulation and (models with an me.def) Model Exchange, over the
 * same model hooks, variable table and FMU state snapshots as the FMI 2.0 glue (fmi2_core.c),
 * with the same rules: every call is checked against the states in which it is allowed and an
 * illegal call returns fmi3Error with a logged reason, leaving the instance as it was; any other
 * fmi3Error is logged and moves the instance to the Terminated-by-error state (FMI 3.0 section
 * 4.2.1, here ST_Error); no output ever holds a non-finite value.
 *
 * FMI 3.0 types: Real -> Float64, Integer -> Int32, Boolean -> Boolean.  The FMU has no event
 * mode in co-simulation (hasEventMode = false), never returns early and has no clocks: the
 * functions of those features are exported and refuse with a reason. */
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
    "Initialization, resets, events and parameter changes", "Messages with status fmi3Warning",
    "Messages with status fmi3Error", "Every call of an fmi3 function"};

/* ---------------------------------------------------------------- states allowed per call */

#define ME_MODES (ST_EventMode | ST_ContinuousTimeMode)
#define ANY_LIVE_STATE                                                                     \
    (ST_Instantiated | ST_InitializationMode | ST_StepComplete | ST_StepFailed |           \
     ST_Terminated | ST_Error | ME_MODES)

#define ALLOW_EnterInitializationMode ST_Instantiated
#define ALLOW_ExitInitializationMode ST_InitializationMode
#define ALLOW_Terminate (ST_StepComplete | ST_StepFailed | ME_MODES)
#define ALLOW_Get (ST_InitializationMode | ST_StepComplete | ST_StepFailed | ST_Terminated |   \
                   ST_Error | ME_MODES)
#define ALLOW_Set (ST_Instantiated | ST_InitializationMode | ST_StepComplete | ME_MODES)
#define ALLOW_FMUState ANY_LIVE_STATE
#define ALLOW_DoStep ST_StepComplete
#define ALLOW_EnterEventMode ST_ContinuousTimeMode
#define ALLOW_UpdateDiscreteStates ST_EventMode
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
    case ST_StepComplete: return "StepMode";
    case ST_StepFailed: return "StepDiscarded";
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
    if (!m || !m->logger) return;
    int always = category == LOG_ERROR || category == LOG_WARNING;
    if (!always && !(m->logging_on && (m->log_mask & (1u << category)))) return;
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    fmi3Status status = category == LOG_ERROR ? fmi3Error
                        : category == LOG_WARNING ? fmi3Warning : fmi3OK;
    m->logger(m->env, status, LOG_CATEGORY_NAMES[category], msg);
}

static int allowed(ModelInstance *m, const char *fn, unsigned int mask) {
    if (!m) return 0;
    core_log(m, LOG_CALLS, "%s", fn);
    if (m->state & mask) return 1;
    char names[320];
    allowed_names(mask, names, sizeof names);
    core_log(m, LOG_ERROR, "Illegal call sequence: %s called in state %s; allowed: %s.", fn,
             state_name(m->state), names);
    return 0;
}

#define CHECK_STATE(fn, mask)                                                              \
    ModelInstance *m = (ModelInstance *)instance;                                          \
    if (!allowed(m, #fn, (mask))) return fmi3Error

/* the model hooks' fmi2Status values are those of fmi3Status (OK, Warning, Discard, Error,
 * Fatal); fmi2Pending does not occur */
static fmi3Status status3(fmi2Status st) { return (fmi3Status)st; }

static fmi3Status fail(ModelInstance *m) {
    m->state = ST_Error;
    return fmi3Error;
}

static fmi3Status refuse(ModelInstance *m, const char *fmt, ...) VSPHS_PRINTF(2, 3);
static fmi3Status refuse(ModelInstance *m, const char *fmt, ...) {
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
        core_log(m, LOG_ERROR, "%s: NULL array with nValueReferences = %zu.", fn, n);
        return 1;
    }
    return 0;
}

/* ----------------------------------------------------------------------- version, logging */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    CHECK_STATE(fmi3SetDebugLogging, ANY_LIVE_STATE);
    if (nCategories > 0 && !categories)
        return refuse(m, "fmi3SetDebugLogging: categories is NULL with nCategories = %zu.",
                      nCategories);
    unsigned int mask = 0;
    for (size_t i = 0; i < nCategories; i++) {
        int k = 0;
        while (k < N_LOG_CATEGORIES && (!categories[i] || strcmp(categories[i], LOG_CATEGORY_NAMES[k])))
            k++;
        if (k == N_LOG_CATEGORIES)
            return refuse(m, "fmi3SetDebugLogging: unknown log category \"%s\"; expected "
                          "logEvents, logStatusWarning, logStatusError or logCalls.",
                          categories[i] ? categories[i] : "(null)");
        mask |= 1u << k;
    }
    m->logging_on = loggingOn;
    m->log_mask = nCategories == 0 ? ~0u : mask;
    return fmi3OK;
}

/* ------------------------------------------------------------------ instance life cycle */

static void to_instantiated(ModelInstance *m) {
    vars_set_defaults(&m->v);
    memset(&m->s, 0, sizeof m->s);
    m->time = m->start_time = m->stop_time = 0.0;
    m->stop_time_defined = 0;
    m->outputs_stale = 1;
    m->logging_on = m->logging_on_at_instantiate;
    m->log_mask = ~0u;
    m->state = ST_Instantiated;
}

static ModelInstance *instantiate(fmi3String instanceName, fmi3String token, int model_exchange,
                                  const char *refusal, fmi3Boolean loggingOn,
                                  fmi3InstanceEnvironment env, fmi3LogMessageCallback logger) {
    if (!logger) return NULL; /* nowhere to say what went wrong */
    char guid[39];
    core_guid(guid);
    char why[256];
    const char *reason = refusal;
    if (!reason && (!instanceName || !instanceName[0]))
        reason = "fmi3Instantiate: instanceName is missing; expected a non-empty string.";
    if (!reason && (!token || strcmp(token, guid) != 0)) {
        snprintf(why, sizeof why, "fmi3Instantiate: expected instantiationToken %s but was %s.",
                 guid, token ? token : "(null)");
        reason = why;
    }
    if (reason) {
        logger(env, fmi3Error, "logStatusError", reason);
        return NULL;
    }
    ModelInstance *m = calloc(1, sizeof *m);
    if (!m) return NULL;
    m->instance_name = malloc(strlen(instanceName) + 1);
    if (!m->instance_name) {
        free(m);
        return NULL;
    }
    strcpy(m->instance_name, instanceName);
    m->env = env;
    m->logger = logger;
    m->model_exchange = model_exchange;
    memcpy(m->guid, guid, sizeof guid);
    m->state_tag = strtoull(guid + 1, NULL, 16) ^ 0x5653504853534e50ULL;
    m->logging_on_at_instantiate = loggingOn;
    to_instantiated(m);
    core_log(m, LOG_EVENTS, "Instantiated %s (%s) for %s.", MODEL_IDENTIFIER, guid,
             model_exchange ? "Model Exchange" : "co-simulation");
    return m;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath, (void)visible;
    return instantiate(instanceName, instantiationToken, 1,
                       MODEL_HAS_ME ? NULL : "fmi3InstantiateModelExchange: this FMU supports "
                       "only co-simulation.", loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed, (void)intermediateUpdate;
    (void)requiredIntermediateVariables;
    const char *refusal = NULL;
    if (eventModeUsed)
        refusal = "fmi3InstantiateCoSimulation: eventModeUsed = true, but this FMU has no event "
                  "mode in co-simulation (hasEventMode = false).";
    else if (nRequiredIntermediateVariables > 0)
        refusal = "fmi3InstantiateCoSimulation: this FMU provides no intermediate variables "
                  "(providesIntermediateUpdate = false).";
    return instantiate(instanceName, instantiationToken, 0, refusal, loggingOn,
                       instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU supports no scheduled execution.");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    ModelInstance *m = (ModelInstance *)instance;
    if (!m) return;
    core_log(m, LOG_CALLS, "fmi3FreeInstance");
    free(m->instance_name);
    free(m);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    CHECK_STATE(fmi3EnterInitializationMode, ALLOW_EnterInitializationMode);
    if (!isfinite(startTime) || (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime)))
        return refuse(m, "fmi3EnterInitializationMode: expected finite startTime <= stopTime but "
                      "was startTime = %.16g, stopTime = %.16g.", startTime, stopTime);
    if (toleranceDefined)
        core_log(m, LOG_EVENTS, "fmi3EnterInitializationMode: tolerance %g ignored; the FMU's "
                 "own tolerance parameters apply.", tolerance);
    m->start_time = m->time = startTime;
    m->stop_time = stopTime;
    m->stop_time_defined = stopTimeDefined;
    m->state = ST_InitializationMode;
    m->outputs_stale = 1;
    return fmi3OK;
}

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

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CHECK_STATE(fmi3ExitInitializationMode, ALLOW_ExitInitializationMode);
    fmi2Status st = initialize_now(m);
    if (st > fmi2Warning) return fail(m);
    m->state = m->model_exchange ? ST_EventMode : ST_StepComplete;
    core_log(m, LOG_EVENTS, "Initialized at t = %.16g.", m->time);
    return status3(st);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    CHECK_STATE(fmi3EnterEventMode, ALLOW_EnterEventMode);
    m->state = ST_EventMode;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    CHECK_STATE(fmi3Terminate, ALLOW_Terminate);
    m->state = ST_Terminated;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    CHECK_STATE(fmi3Reset, ANY_LIVE_STATE);
    to_instantiated(m);
    core_log(m, LOG_EVENTS, "Reset.");
    return fmi3OK;
}

/* ------------------------------------------------------------------------- get and set */

static const char *const TYPE_NAMES[] = {"Float64", "Int32", "Boolean"};

static const VarInfo *lookup(ModelInstance *m, const char *fn, fmi3ValueReference vr,
                             VarType type) {
    int i = var_index(vr);
    if (i < 0) {
        core_log(m, LOG_ERROR, "%s: unknown value reference %u.", fn, (unsigned)vr);
        return NULL;
    }
    const VarInfo *x = &VAR_TABLE[i];
    if (x->type != type) {
        core_log(m, LOG_ERROR, "%s: variable %s (vr %u) is of type %s, not %s.", fn, x->name,
                 (unsigned)vr, TYPE_NAMES[x->type], TYPE_NAMES[type]);
        return NULL;
    }
    return x;
}

/* Outputs computed on demand: in initialization mode, and in Model Exchange whenever the time,
 * the states, an input or a parameter changed since the last evaluation. */
static fmi2Status refresh_outputs(ModelInstance *m) {
    if (!m->outputs_stale) return fmi2OK;
    if (m->state == ST_InitializationMode) return initialize_now(m);
#if MODEL_HAS_ME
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

static int count_ok(ModelInstance *m, const char *fn, size_t nvr, size_t nValues) {
    if (nvr == nValues) return 1;
    core_log(m, LOG_ERROR, "%s: nValues = %zu but nValueReferences = %zu; every variable of this "
             "FMU is a scalar.", fn, nValues, nvr);
    return 0;
}

#define DEFINE_GET(FMI3T, VT, CTYPE)                                                       \
    fmi3Status fmi3Get##FMI3T(fmi3Instance instance, const fmi3ValueReference vr[],        \
                              size_t nvr, CTYPE values[], size_t nValues) {                \
        CHECK_STATE(fmi3Get##FMI3T, ALLOW_Get);                                            \
        if (null_array(m, "fmi3Get" #FMI3T, nvr, vr, values) ||                            \
            !count_ok(m, "fmi3Get" #FMI3T, nvr, nValues))                                  \
            return fail(m);                                                                \
        for (size_t i = 0; i < nvr; i++)                                                   \
            if (!lookup(m, "fmi3Get" #FMI3T, vr[i], VT)) return fail(m);                   \
        fmi2Status st = refresh_outputs(m);                                                \
        if (st > fmi2Warning) return fail(m);                                              \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *x = &VAR_TABLE[var_index(vr[i])];                               \
            const char *p = (const char *)&m->v + x->offset;                               \
            if (VT == VT_Real) values[i] = (CTYPE) * (const double *)p;                    \
            else values[i] = (CTYPE) * (const int *)p;                                     \
        }                                                                                  \
        return status3(st);                                                                \
    }

DEFINE_GET(Float64, VT_Real, fmi3Float64)
DEFINE_GET(Int32, VT_Integer, fmi3Int32)
DEFINE_GET(Boolean, VT_Boolean, fmi3Boolean)

/* May variable x take a new value in the current state (FMI 3.0 section 2.3.x, per mode)? */
static int settable(ModelInstance *m, const char *fn, const VarInfo *x) {
    const char *why = NULL;
    int running = m->state & (ST_StepComplete | ME_MODES);
    if (x->causality == CA_output || x->causality == CA_local)
        why = "it is calculated by the FMU";
    else if (x->causality == CA_parameter && x->variability == VA_fixed && running)
        why = "it is a fixed parameter, settable only before fmi3ExitInitializationMode";
    else if (x->causality == CA_parameter && m->state == ST_ContinuousTimeMode)
        why = "a tunable parameter changes only in event mode";
    else if (x->causality == CA_input && m->state == ST_ContinuousTimeMode &&
             x->variability != VA_continuous)
        why = "a discrete input changes only in event mode";
    if (!why) return 1;
    core_log(m, LOG_ERROR, "%s: cannot set %s in state %s: %s.", fn, x->name,
             state_name(m->state), why);
    return 0;
}

#define DEFINE_SET(FMI3T, VT, CTYPE, VALID, SHOW, SHOWV)                                   \
    fmi3Status fmi3Set##FMI3T(fmi3Instance instance, const fmi3ValueReference vr[],        \
                              size_t nvr, const CTYPE values[], size_t nValues) {          \
        CHECK_STATE(fmi3Set##FMI3T, ALLOW_Set);                                            \
        if (null_array(m, "fmi3Set" #FMI3T, nvr, vr, values) ||                            \
            !count_ok(m, "fmi3Set" #FMI3T, nvr, nValues))                                  \
            return fail(m);                                                                \
        int params = 0;                                                                    \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *x = lookup(m, "fmi3Set" #FMI3T, vr[i], VT);                     \
            if (!x || !settable(m, "fmi3Set" #FMI3T, x)) return fail(m);                   \
            if (!(VALID)) {                                                                \
                core_log(m, LOG_ERROR, "fmi3Set" #FMI3T ": %s = " SHOW " is not a valid "  \
                         "value; expected a finite number.", x->name, SHOWV);              \
                return fail(m);                                                            \
            }                                                                              \
            params |= x->causality == CA_parameter;                                        \
        }                                                                                  \
        Vars before = m->v;                                                                \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *x = &VAR_TABLE[var_index(vr[i])];                               \
            char *p = (char *)&m->v + x->offset;                                           \
            if (VT == VT_Real) *(double *)p = (double)values[i];                           \
            else *(int *)p = (int)values[i];                                               \
        }                                                                                  \
        m->outputs_stale = 1;                                                              \
        if (params && (m->state & (ST_StepComplete | ME_MODES))) {                         \
            if (model_check(m) > fmi2Warning) {                                            \
                m->v = before;                                                             \
                return fail(m);                                                            \
            }                                                                              \
            core_log(m, LOG_EVENTS, "Tunable parameter changed at t = %.16g.", m->time);  \
        }                                                                                  \
        return fmi3OK;                                                                     \
    }

DEFINE_SET(Float64, VT_Real, fmi3Float64, isfinite(values[i]), "%.16g", values[i])
DEFINE_SET(Int32, VT_Integer, fmi3Int32, 1, "%d", (int)values[i])
DEFINE_SET(Boolean, VT_Boolean, fmi3Boolean, 1, "%d", (int)values[i])

/* Types this FMU has no variables of: any value reference is unknown. */
#define GET_ARGS(T) (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,     \
                     T values[], size_t nValues)
#define SET_ARGS(T) (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,     \
                     const T values[], size_t nValues)
#define UNUSED_VALUES (void)values, (void)nValues
#define NO_VARIABLES_OF_V(FN, ARGS, KIND, NAME)                                            \
    fmi3Status FN ARGS {                                                                   \
        UNUSED_VALUES;                                                                     \
        ModelInstance *m = (ModelInstance *)instance;                                      \
        if (!allowed(m, NAME, (KIND))) return fmi3Error;                                   \
        if (nvr > 0 && !vr) return refuse(m, "%s: valueReferences is NULL.", NAME);        \
        if (nvr > 0)                                                                       \
            return refuse(m, "%s: unknown value reference %u (this FMU has no variables "  \
                          "of this type).", NAME, (unsigned)vr[0]);                        \
        return fmi3OK;                                                                     \
    }
#define NO_TYPE(T3, T)                                                                     \
    NO_VARIABLES_OF_V(fmi3Get##T3, GET_ARGS(T), ALLOW_Get, "fmi3Get" #T3)                  \
    NO_VARIABLES_OF_V(fmi3Set##T3, SET_ARGS(T), ALLOW_Set, "fmi3Set" #T3)

NO_TYPE(Float32, fmi3Float32)
NO_TYPE(Int8, fmi3Int8)
NO_TYPE(UInt8, fmi3UInt8)
NO_TYPE(Int16, fmi3Int16)
NO_TYPE(UInt16, fmi3UInt16)
NO_TYPE(UInt32, fmi3UInt32)
NO_TYPE(Int64, fmi3Int64)
NO_TYPE(UInt64, fmi3UInt64)
NO_TYPE(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    CHECK_STATE(fmi3GetBinary, ALLOW_Get);
    if (nvr > 0)
        return refuse(m, "fmi3GetBinary: unknown value reference %u (this FMU has no Binary "
                      "variables).", vr ? (unsigned)vr[0] : 0u);
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    CHECK_STATE(fmi3SetBinary, ALLOW_Set);
    if (nvr > 0)
        return refuse(m, "fmi3SetBinary: unknown value reference %u (this FMU has no Binary "
                      "variables).", vr ? (unsigned)vr[0] : 0u);
    return fmi3OK;
}

/* ------------------------------------------------------------------------------ stepping */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    CHECK_STATE(fmi3EnterStepMode, 0);
    return fmi3Error;
}

/* Outputs at t + h, or (failure) the state at the last communication point; the FMU has no
 * events in co-simulation and never ends the simulation or returns early by itself. */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_STATE(fmi3DoStep, ALLOW_DoStep);
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return refuse(m, "fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn and "
                      "lastSuccessfulTime must not be NULL.");
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    *lastSuccessfulTime = m->time;
    double t = currentCommunicationPoint, h = communicationStepSize;
    if (!(h > 0.0) || !isfinite(h))
        return refuse(m, "fmi3DoStep: expected communicationStepSize > 0 but was %.16g.", h);
    if (!(fabs(t - m->time) <= 1e-9 * fmax(1.0, fabs(m->time))))
        return refuse(m, "fmi3DoStep: expected currentCommunicationPoint = %.16g but was %.16g.",
                      m->time, t);
    if (!(t + h > t))
        return refuse(m, "fmi3DoStep: communicationStepSize = %.16g is below the resolution of "
                      "the time %.16g; expected a step that advances the time.", h, t);
    m->time = t;
    Vars before = m->v;
    fmi2Status st = model_do_step(m, h);
    if (!outputs_finite(m, &before, "fmi3DoStep") && st <= fmi2Warning) st = fmi2Error;
    if (st > fmi2Warning) {
        m->state = st == fmi2Discard ? ST_StepFailed : ST_Error;
        return status3(st);
    }
    m->time = t + h;
    *lastSuccessfulTime = m->time;
    return status3(st);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    CHECK_STATE(fmi3GetOutputDerivatives, ALLOW_Get);
    return refuse(m, "fmi3GetOutputDerivatives: not provided (maxOutputDerivativeOrder = 0).");
}

/* ------------------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK_STATE(fmi3GetFMUState, ALLOW_FMUState);
    if (!FMUState) return refuse(m, "fmi3GetFMUState: FMUState is NULL.");
    if (*FMUState && ((const Snapshot *)*FMUState)->tag != m->state_tag)
        return refuse(m, "fmi3GetFMUState: *FMUState is neither NULL nor a state of this FMU.");
    Snapshot *p = *FMUState ? (Snapshot *)*FMUState : calloc(1, sizeof *p);
    if (!p) return refuse(m, "fmi3GetFMUState: out of memory.");
    snapshot_take(m, p);
    *FMUState = p;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    CHECK_STATE(fmi3SetFMUState, ALLOW_FMUState);
    if (!FMUState) return refuse(m, "fmi3SetFMUState: FMUState is NULL.");
    if (!snapshot_valid(m, FMUState))
        return refuse(m, "fmi3SetFMUState: FMUState is not a state of this FMU.");
    snapshot_restore(m, FMUState);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK_STATE(fmi3FreeFMUState, ALLOW_FMUState);
    if (FMUState && *FMUState && ((const Snapshot *)*FMUState)->tag != m->state_tag)
        return refuse(m, "fmi3FreeFMUState: *FMUState is not a state of this FMU.");
    if (FMUState && *FMUState) {
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    CHECK_STATE(fmi3SerializedFMUStateSize, ALLOW_FMUState);
    if (!FMUState || !size)
        return refuse(m, "fmi3SerializedFMUStateSize: FMUState or size is NULL.");
    *size = snapshot_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    CHECK_STATE(fmi3SerializeFMUState, ALLOW_FMUState);
    size_t need = snapshot_serialized_size();
    if (!FMUState || !serializedState || size < need)
        return refuse(m, "fmi3SerializeFMUState: expected a state and a buffer of %zu bytes but "
                      "got %s, %zu bytes.", need, FMUState ? "a state" : "NULL", size);
    if (((const Snapshot *)FMUState)->tag != m->state_tag)
        return refuse(m, "fmi3SerializeFMUState: FMUState is not a state of this FMU.");
    snapshot_serialize(m, FMUState, serializedState);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    CHECK_STATE(fmi3DeserializeFMUState, ALLOW_FMUState);
    if (!serializedState || !FMUState)
        return refuse(m, "fmi3DeserializeFMUState: serializedState or FMUState is NULL.");
    Snapshot snap;
    char why[512];
    if (snapshot_deserialize(m, serializedState, size, &snap, why, sizeof why))
        return refuse(m, "fmi3DeserializeFMUState: %s.", why);
    if (*FMUState && ((const Snapshot *)*FMUState)->tag != m->state_tag)
        return refuse(m, "fmi3DeserializeFMUState: *FMUState is neither NULL nor a state of "
                      "this FMU.");
    Snapshot *p = *FMUState ? (Snapshot *)*FMUState : calloc(1, sizeof *p);
    if (!p) return refuse(m, "fmi3DeserializeFMUState: out of memory.");
    *p = snap;
    *FMUState = p;
    return fmi3OK;
}

/* ------------------------------------------------------------ Model Exchange (me.def) */

#if MODEL_HAS_ME
static int n_ok(ModelInstance *m, const char *fn, size_t n, size_t want, const void *a) {
    if (n == want && (n == 0 || a)) return 1;
    core_log(m, LOG_ERROR, "%s: expected an array of %zu values but got %zu%s.", fn, want, n,
             a ? "" : " (NULL)");
    return 0;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    CHECK_STATE(fmi3UpdateDiscreteStates, ALLOW_UpdateDiscreteStates);
    if (!m->model_exchange) return refuse(m, "fmi3UpdateDiscreteStates: not in Model Exchange.");
    double next = INFINITY;
    fmi2Status st = model_me_event(m, &next);
    if (st > fmi2Warning) return fail(m);
    m->outputs_stale = 1;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = false;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = false;
    if (nextEventTimeDefined) *nextEventTimeDefined = isfinite(next);
    if (nextEventTime) *nextEventTime = isfinite(next) ? next : 0.0;
    return status3(st);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    CHECK_STATE(fmi3EnterContinuousTimeMode, ALLOW_EnterContinuousTimeMode);
    if (!m->model_exchange) return refuse(m, "fmi3EnterContinuousTimeMode: not in Model Exchange.");
    m->state = ST_ContinuousTimeMode;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_STATE(fmi3CompletedIntegratorStep, ALLOW_ContinuousTime);
    if (!enterEventMode || !terminateSimulation)
        return refuse(m, "fmi3CompletedIntegratorStep: enterEventMode or terminateSimulation is NULL.");
    *enterEventMode = false;
    *terminateSimulation = false;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    CHECK_STATE(fmi3SetTime, ALLOW_SetTime);
    if (!isfinite(time) || time < m->start_time)
        return refuse(m, "fmi3SetTime: expected a finite time >= startTime = %.16g but was %.16g.",
                      m->start_time, time);
    m->time = time;
    m->outputs_stale = 1;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    CHECK_STATE(fmi3SetContinuousStates, ALLOW_ContinuousTime);
    if (!n_ok(m, "fmi3SetContinuousStates", nx, N_STATES, x)) return fail(m);
    for (size_t i = 0; i < nx; i++)
        if (!isfinite(x[i]))
            return refuse(m, "fmi3SetContinuousStates: %s = %g is not finite.",
                          VAR_TABLE[ME_STATES[i].state].name, x[i]);
    model_me_set_states(m, x);
    m->outputs_stale = 1;
    return fmi3OK;
}

/* Reads the local variables at positions idx[0..n) after an evaluation. */
static fmi3Status get_locals(ModelInstance *m, const char *fn, const int *idx, size_t want,
                             int derivative, fmi3Float64 out[], size_t n) {
    if (!n_ok(m, fn, n, want, out)) return fail(m);
    fmi2Status st = refresh_outputs(m);
    if (st > fmi2Warning) return fail(m);
    for (size_t i = 0; i < n; i++) {
        int k = derivative ? ME_STATES[i].derivative : idx[i];
        out[i] = *(const double *)((const char *)&m->v + VAR_TABLE[k].offset);
        if (!isfinite(out[i]))
            return refuse(m, "%s at t = %.16g: %s = %g is not finite.", fn, m->time,
                          VAR_TABLE[k].name, out[i]);
    }
    return status3(st);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[], size_t nx) {
    CHECK_STATE(fmi3GetContinuousStateDerivatives, ALLOW_GetStates);
    return get_locals(m, "fmi3GetContinuousStateDerivatives", NULL, N_STATES, 1, dx, nx);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t nz) {
    CHECK_STATE(fmi3GetEventIndicators, ALLOW_GetStates);
    return get_locals(m, "fmi3GetEventIndicators", ME_EVENT_INDICATORS, N_EVENT_INDICATORS, 0, z, nz);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    CHECK_STATE(fmi3GetContinuousStates, ALLOW_GetStates);
    if (!n_ok(m, "fmi3GetContinuousStates", nx, N_STATES, x)) return fail(m);
    fmi2Status st = refresh_outputs(m); /* in initialization mode: the initial states */
    if (st > fmi2Warning) return fail(m);
    model_me_get_states(m, x);
    return status3(st);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nx) {
    CHECK_STATE(fmi3GetNominalsOfContinuousStates, ALLOW_Nominals);
    if (!n_ok(m, "fmi3GetNominalsOfContinuousStates", nx, N_STATES, nominals)) return fail(m);
    for (size_t i = 0; i < nx; i++) nominals[i] = ME_STATES[i].nominal;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    CHECK_STATE(fmi3GetNumberOfEventIndicators, ANY_LIVE_STATE);
    if (!n) return refuse(m, "fmi3GetNumberOfEventIndicators: nEventIndicators is NULL.");
    *n = N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    CHECK_STATE(fmi3GetNumberOfContinuousStates, ANY_LIVE_STATE);
    if (!n) return refuse(m, "fmi3GetNumberOfContinuousStates: nContinuousStates is NULL.");
    *n = N_STATES;
    return fmi3OK;
}
#else
/* A co-simulation-only FMU exports the Model Exchange functions as well (importers such as
 * fmpy load every fmi3 function); each refuses. */
#define NO_ME(FN)                                                                          \
    ModelInstance *m = (ModelInstance *)instance;                                          \
    if (!allowed(m, #FN, ANY_LIVE_STATE)) return fmi3Error;                                \
    return refuse(m, #FN ": this FMU supports only co-simulation.")

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *a, fmi3Boolean *b,
                                    fmi3Boolean *c, fmi3Boolean *d, fmi3Boolean *e,
                                    fmi3Float64 *f) {
    (void)a, (void)b, (void)c, (void)d, (void)e, (void)f;
    NO_ME(fmi3UpdateDiscreteStates);
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { NO_ME(fmi3EnterContinuousTimeMode); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean a, fmi3Boolean *b,
                                       fmi3Boolean *c) {
    (void)a, (void)b, (void)c;
    NO_ME(fmi3CompletedIntegratorStep);
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    NO_ME(fmi3SetTime);
}
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    (void)x, (void)nx;
    NO_ME(fmi3SetContinuousStates);
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    (void)x, (void)nx;
    NO_ME(fmi3GetContinuousStateDerivatives);
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t nz) {
    (void)z, (void)nz;
    NO_ME(fmi3GetEventIndicators);
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    (void)x, (void)nx;
    NO_ME(fmi3GetContinuousStates);
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    (void)x, (void)nx;
    NO_ME(fmi3GetNominalsOfContinuousStates);
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    (void)n;
    NO_ME(fmi3GetNumberOfEventIndicators);
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    (void)n;
    NO_ME(fmi3GetNumberOfContinuousStates);
}
#endif

/* ------------------------------------------------------ capabilities declared as absent */

#define NOT_PROVIDED(FN, WHY)                                                              \
    ModelInstance *m = (ModelInstance *)instance;                                          \
    if (!allowed(m, #FN, ANY_LIVE_STATE)) return fmi3Error;                                \
    return refuse(m, #FN ": not provided (" WHY ").")

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr,
                                               size_t *n) {
    (void)vr, (void)n;
    NOT_PROVIDED(fmi3GetNumberOfVariableDependencies, "see ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t n) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents;
    (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)n;
    NOT_PROVIDED(fmi3GetVariableDependencies, "see ModelStructure");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    NOT_PROVIDED(fmi3GetDirectionalDerivative, "providesDirectionalDerivatives = false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    NOT_PROVIDED(fmi3GetAdjointDerivative, "providesAdjointDerivatives = false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    NOT_PROVIDED(fmi3EnterConfigurationMode, "this FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    NOT_PROVIDED(fmi3ExitConfigurationMode, "this FMU has no structural parameters");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    (void)vr, (void)nvr, (void)values;
    NOT_PROVIDED(fmi3GetClock, "this FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)vr, (void)nvr, (void)values;
    NOT_PROVIDED(fmi3SetClock, "this FMU has no clocks");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    NOT_PROVIDED(fmi3GetIntervalDecimal, "this FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    NOT_PROVIDED(fmi3GetIntervalFraction, "this FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    NOT_PROVIDED(fmi3GetShiftDecimal, "this FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    NOT_PROVIDED(fmi3GetShiftFraction, "this FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[]) {
    (void)vr, (void)nvr, (void)intervals;
    NOT_PROVIDED(fmi3SetIntervalDecimal, "this FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    NOT_PROVIDED(fmi3SetIntervalFraction, "this FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    NOT_PROVIDED(fmi3SetShiftDecimal, "this FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    NOT_PROVIDED(fmi3SetShiftFraction, "this FMU has no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    NOT_PROVIDED(fmi3EvaluateDiscreteStates, "this FMU has no clocks");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    NOT_PROVIDED(fmi3ActivateModelPartition, "this FMU supports no scheduled execution");
}
