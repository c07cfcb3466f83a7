/* The FMI 3.0 interface, co-simulation and (models with MODEL_HAS_ME) Model Exchange: each
 * fmi3 function checks its call against the shared state machine table (core.c, CORE_ALLOWED)
 * and maps FMI 3.0 types onto the core, beside the FMI 2.0 glue (fmi2_functions.c) and with
 * everything else shared: the same rules, refusals, range checks and FMU state snapshots.
 *
 * Types: Real -> Float64, Integer -> Int32, Boolean -> Boolean, Enumeration -> Int64 (FMI 3.0
 * reads and writes enumerations with fmi3Get/SetInt64).  The independent variable `time` has
 * value reference 0.  In co-simulation the FMU has no event mode (hasEventMode = false), never
 * returns early and has no clocks or intermediate updates; the functions of those features are
 * exported and refuse with a reason. */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "fmi3Functions.h"

typedef struct Fmi3Instance {
    Instance core; /* first: an fmi3Instance is a pointer to both */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    char *instance_name;
} Fmi3Instance;

#define CHECK(fn, op)                                                                      \
    Instance *inst = (Instance *)instance;                                                 \
    if (!core_allowed(inst, #fn, (op))) return fmi3Error

static fmi3Status status(CoreStatus st) { return (fmi3Status)st; }

/* ---------------------------------------------------------------- callbacks for the core */

static void log_message(Instance *inst, CoreStatus st, const char *category, const char *msg) {
    const Fmi3Instance *f = (const Fmi3Instance *)inst;
    f->logger(f->env, (fmi3Status)st, category, msg);
}

static void *core_alloc(Instance *inst, size_t n) {
    (void)inst;
    return calloc(1, n);
}

static void core_free(Instance *inst, void *p) {
    (void)inst;
    free(p);
}

/* ----------------------------------------------------------------------- version, logging */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    CHECK(fmi3SetDebugLogging, OP_SetDebugLogging);
    return status(core_set_debug_logging(inst, "fmi3SetDebugLogging", loggingOn, nCategories,
                                         categories));
}

/* ------------------------------------------------------------------ instance life cycle */

static fmi3Instance instantiate(fmi3String instanceName, fmi3String token, int model_exchange,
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
    Fmi3Instance *f = calloc(1, sizeof *f);
    if (!f) return NULL;
    f->instance_name = malloc(strlen(instanceName) + 1);
    if (!f->instance_name) {
        free(f);
        return NULL;
    }
    strcpy(f->instance_name, instanceName);
    f->env = env;
    f->logger = logger;
    const CoreCallbacks cb = {log_message, core_alloc, core_free};
    core_instance_init_for(&f->core, f->instance_name, &cb, loggingOn, model_exchange, 3);
    return f;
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
    Fmi3Instance *f = (Fmi3Instance *)instance;
    if (!f) return;
    core_log(&f->core, LOG_CALLS, "fmi3FreeInstance");
    core_free_all_fmu_states(&f->core);
    free(f->instance_name);
    free(f);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    CHECK(fmi3EnterInitializationMode, OP_EnterInitializationMode);
    CoreStatus st = core_setup_experiment(inst, "fmi3EnterInitializationMode", startTime,
                                          stopTimeDefined, stopTime);
    if (st > CORE_WARNING) return status(st);
    if (toleranceDefined)
        core_log(inst, LOG_EVENTS, "fmi3EnterInitializationMode: tolerance %g ignored; the FMU's "
                 "own tolerance parameters apply.", tolerance);
    return status(core_enter_initialization(inst));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CHECK(fmi3ExitInitializationMode, OP_ExitInitializationMode);
    return status(core_exit_initialization(inst));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    CHECK(fmi3EnterEventMode, OP_EnterEventMode);
    inst->phase = PH_EventMode;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    CHECK(fmi3Terminate, OP_Terminate);
    inst->phase = PH_Terminated;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    CHECK(fmi3Reset, OP_Reset);
    core_reset(inst);
    core_log(inst, LOG_EVENTS, "Reset.");
    return fmi3OK;
}

/* ------------------------------------------------------------------------- get and set */

static int count_ok(Instance *inst, const char *fn, size_t nvr, size_t nValues) {
    if (nvr == nValues) return 1;
    core_log(inst, LOG_ERROR, "%s: nValues = %zu but nValueReferences = %zu; every variable of "
             "this FMU is a scalar.", fn, nValues, nvr);
    return 0;
}

/* FMI 3.0 has a call per type: enumerations go through Int64 only, Integers through Int32
 * only (the core accepts either for both). */
static int enum_calls_ok(Instance *inst, const char *fn, const fmi3ValueReference vr[], size_t n,
                         int want_enum) {
    for (size_t i = 0; i < n && vr; i++) {
        int k = var_index(vr[i]);
        if (k < 0) continue; /* the core names unknown references */
        int is_enum = VAR_TABLE[k].type == VT_Enumeration;
        if (is_enum != want_enum && (want_enum || VAR_TABLE[k].type == VT_Enumeration)) {
            core_log(inst, LOG_ERROR, "%s: variable %s (vr %u) is %s.", fn, VAR_TABLE[k].name,
                     (unsigned)vr[i], is_enum ? "an enumeration: use fmi3GetInt64/fmi3SetInt64"
                                              : "not an enumeration (Int64 is for enumerations)");
            return 0;
        }
    }
    return 1;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    CHECK(fmi3GetFloat64, OP_Get);
    if (!count_ok(inst, "fmi3GetFloat64", nvr, nValues)) return status(core_to_error(inst));
    int has_time = 0;
    for (size_t i = 0; i < nvr && vr; i++) has_time |= vr[i] == 0;
    if (!has_time)
        return status(core_get(inst, "fmi3GetFloat64", vr, nvr, VT_Real, ARRAY_DOUBLE, values));
    CoreStatus worst = CORE_OK; /* with `time` (vr 0) among them: one by one */
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 0) {
            values[i] = inst->time;
            continue;
        }
        CoreStatus st = core_get(inst, "fmi3GetFloat64", &vr[i], 1, VT_Real, ARRAY_DOUBLE, &values[i]);
        if (st > CORE_WARNING) return status(st);
        if (st > worst) worst = st;
    }
    return status(worst);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    CHECK(fmi3SetFloat64, OP_Set);
    if (!count_ok(inst, "fmi3SetFloat64", nvr, nValues)) return status(core_to_error(inst));
    return status(core_set(inst, "fmi3SetFloat64", vr, nvr, VT_Real, ARRAY_DOUBLE, values));
}

#define DEFINE_INT(T3, CTYPE, VT, KIND, ENUMS)                                             \
    fmi3Status fmi3Get##T3(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                           CTYPE values[], size_t nValues) {                               \
        CHECK(fmi3Get##T3, OP_Get);                                                        \
        if (!count_ok(inst, "fmi3Get" #T3, nvr, nValues) ||                                \
            !enum_calls_ok(inst, "fmi3Get" #T3, vr, nvr, ENUMS))                           \
            return status(core_to_error(inst));                                            \
        return status(core_get(inst, "fmi3Get" #T3, vr, nvr, VT, KIND, values));           \
    }                                                                                      \
    fmi3Status fmi3Set##T3(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                           const CTYPE values[], size_t nValues) {                         \
        CHECK(fmi3Set##T3, OP_Set);                                                        \
        if (!count_ok(inst, "fmi3Set" #T3, nvr, nValues) ||                                \
            !enum_calls_ok(inst, "fmi3Set" #T3, vr, nvr, ENUMS))                           \
            return status(core_to_error(inst));                                            \
        return status(core_set(inst, "fmi3Set" #T3, vr, nvr, VT, KIND, values));           \
    }

_Static_assert(sizeof(fmi3Int32) == sizeof(int), "fmi3Int32 is the core's int");
_Static_assert(sizeof(fmi3Boolean) == 1, "fmi3Boolean is one byte");
DEFINE_INT(Int32, fmi3Int32, VT_Integer, ARRAY_INT, 0)
DEFINE_INT(Int64, fmi3Int64, VT_Integer, ARRAY_INT64, 1)
DEFINE_INT(Boolean, fmi3Boolean, VT_Boolean, ARRAY_BOOL8, 0)

/* Types this FMU has no variables of: any value reference is unknown. */
#define GET_ARGS(T) (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,     \
                     T values[], size_t nValues)
#define SET_ARGS(T) (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,     \
                     const T values[], size_t nValues)
#define NO_VARIABLES_OF(FN, ARGS, OP)                                                      \
    fmi3Status FN ARGS {                                                                   \
        (void)values, (void)nValues;                                                       \
        CHECK(FN, OP);                                                                     \
        if (nvr > 0 && !vr) return status(core_refuse(inst, #FN ": valueReferences is NULL.")); \
        if (nvr > 0)                                                                       \
            return status(core_refuse(inst, #FN ": unknown value reference %u (this FMU has " \
                                      "no variables of this type).", (unsigned)vr[0]));    \
        return fmi3OK;                                                                     \
    }
#define NO_TYPE(T3, T)                                                                     \
    NO_VARIABLES_OF(fmi3Get##T3, GET_ARGS(T), OP_Get)                                      \
    NO_VARIABLES_OF(fmi3Set##T3, SET_ARGS(T), OP_Set)

NO_TYPE(Float32, fmi3Float32)
NO_TYPE(Int8, fmi3Int8)
NO_TYPE(UInt8, fmi3UInt8)
NO_TYPE(Int16, fmi3Int16)
NO_TYPE(UInt16, fmi3UInt16)
NO_TYPE(UInt32, fmi3UInt32)
NO_TYPE(UInt64, fmi3UInt64)
NO_TYPE(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    CHECK(fmi3GetBinary, OP_Get);
    if (nvr > 0)
        return status(core_refuse(inst, "fmi3GetBinary: unknown value reference %u (this FMU has "
                                  "no Binary variables).", vr ? (unsigned)vr[0] : 0u));
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    CHECK(fmi3SetBinary, OP_Set);
    if (nvr > 0)
        return status(core_refuse(inst, "fmi3SetBinary: unknown value reference %u (this FMU has "
                                  "no Binary variables).", vr ? (unsigned)vr[0] : 0u));
    return fmi3OK;
}

/* ------------------------------------------------------------------------------ stepping */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    CHECK(fmi3EnterStepMode, OP_CancelStep); /* never allowed: no event mode in co-simulation */
    return fmi3Error;
}

/* Outputs at t + h, or (failure) those of the last communication point; the FMU has no events
 * in co-simulation and never ends the simulation or returns early by itself. */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi3DoStep, OP_DoStep);
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return status(core_refuse(inst, "fmi3DoStep: eventHandlingNeeded, terminateSimulation, "
                                  "earlyReturn and lastSuccessfulTime must not be NULL."));
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    CoreStatus st = core_do_step(inst, "fmi3DoStep", currentCommunicationPoint,
                                 communicationStepSize);
    *lastSuccessfulTime = inst->time;
    return status(st);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    CHECK(fmi3GetOutputDerivatives, OP_GetOutputDerivatives);
    return status(core_refuse(inst, "fmi3GetOutputDerivatives: not provided "
                              "(maxOutputDerivativeOrder = 0)."));
}

/* ------------------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK(fmi3GetFMUState, OP_GetFMUState);
    return status(core_get_fmu_state(inst, "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    CHECK(fmi3SetFMUState, OP_SetFMUState);
    return status(core_set_fmu_state(inst, "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK(fmi3FreeFMUState, OP_FreeFMUState);
    return status(core_free_fmu_state(inst, "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    CHECK(fmi3SerializedFMUStateSize, OP_SerializedFMUStateSize);
    if (!FMUState || !size)
        return status(core_refuse(inst, "fmi3SerializedFMUStateSize: FMUState or size is NULL."));
    *size = core_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    CHECK(fmi3SerializeFMUState, OP_SerializeFMUState);
    return status(core_serialize(inst, "fmi3SerializeFMUState", FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    CHECK(fmi3DeserializeFMUState, OP_DeserializeFMUState);
    return status(core_deserialize(inst, "fmi3DeserializeFMUState", serializedState, size, FMUState));
}

/* ------------------------------------------------------------------- Model Exchange */

#if MODEL_HAS_ME
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    CHECK(fmi3UpdateDiscreteStates, OP_NewDiscreteStates);
    double next;
    CoreStatus st = core_new_discrete_states(inst, "fmi3UpdateDiscreteStates", &next);
    if (st > CORE_WARNING) return status(st);
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = false;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = false;
    if (nextEventTimeDefined) *nextEventTimeDefined = isfinite(next);
    if (nextEventTime) *nextEventTime = isfinite(next) ? next : 0.0;
    return status(st);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    CHECK(fmi3EnterContinuousTimeMode, OP_EnterContinuousTimeMode);
    inst->phase = PH_ContinuousTimeMode;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi3CompletedIntegratorStep, OP_CompletedIntegratorStep);
    if (!enterEventMode || !terminateSimulation)
        return status(core_refuse(inst, "fmi3CompletedIntegratorStep: enterEventMode or "
                                  "terminateSimulation is NULL."));
    *enterEventMode = false;
    *terminateSimulation = false;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    CHECK(fmi3SetTime, OP_SetTime);
    return status(core_set_time(inst, "fmi3SetTime", time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    CHECK(fmi3SetContinuousStates, OP_SetContinuousStates);
    return status(core_set_states(inst, "fmi3SetContinuousStates", x, nx));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[], size_t nx) {
    CHECK(fmi3GetContinuousStateDerivatives, OP_GetDerivatives);
    return status(core_get_me(inst, "fmi3GetContinuousStateDerivatives", 0, dx, nx));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t nz) {
    CHECK(fmi3GetEventIndicators, OP_GetDerivatives);
    return status(core_get_me(inst, "fmi3GetEventIndicators", 1, z, nz));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    CHECK(fmi3GetContinuousStates, OP_GetDerivatives);
    return status(core_get_me(inst, "fmi3GetContinuousStates", 2, x, nx));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nx) {
    CHECK(fmi3GetNominalsOfContinuousStates, OP_GetNominals);
    return status(core_get_me(inst, "fmi3GetNominalsOfContinuousStates", 3, nominals, nx));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    CHECK(fmi3GetNumberOfEventIndicators, OP_SetDebugLogging);
    if (!n) return status(core_refuse(inst, "fmi3GetNumberOfEventIndicators: nEventIndicators is NULL."));
    *n = core_n_event_indicators();
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    CHECK(fmi3GetNumberOfContinuousStates, OP_SetDebugLogging);
    if (!n) return status(core_refuse(inst, "fmi3GetNumberOfContinuousStates: nContinuousStates is NULL."));
    *n = core_n_states();
    return fmi3OK;
}
#else
/* A co-simulation-only FMU exports the Model Exchange functions as well (importers such as
 * fmpy load every fmi3 function); each refuses. */
#define NO_ME(FN)                                                                          \
    Instance *inst = (Instance *)instance;                                                 \
    if (!core_allowed(inst, #FN, OP_SetDebugLogging)) return fmi3Error;                    \
    return status(core_refuse(inst, #FN ": this FMU supports only co-simulation."))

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
    Instance *inst = (Instance *)instance;                                                 \
    if (!core_allowed(inst, #FN, OP_SetDebugLogging)) return fmi3Error;                    \
    return status(core_refuse(inst, #FN ": not provided (" WHY ")."))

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
