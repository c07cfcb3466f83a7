/* The FMI 2.0 interface, co-simulation and (models with MODEL_HAS_ME) Model Exchange: each fmi2 function checks its call against the shared
 * state machine table (core.c, CORE_ALLOWED) and maps FMI 2.0 types onto the core.  An FMI
 * 3.0 glue (fmi3_functions.c) sits beside this file and shares everything in core.c. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "fmi2Functions.h"

/* The FMI 2.0 instance: the core's instance and the importer's callbacks. */
typedef struct Fmi2Instance {
    Instance core; /* first: an fmi2Component is a pointer to both */
    fmi2CallbackFunctions cb;
    char *instance_name;
} Fmi2Instance;

#define CHECK(fn, op)                                                                      \
    Instance *inst = (Instance *)c;                                                        \
    if (!core_allowed(inst, #fn, (op))) return fmi2Error

static fmi2Status status(CoreStatus st) { return (fmi2Status)st; }

/* ---------------------------------------------------------------- callbacks for the core */

static void log_message(Instance *inst, CoreStatus st, const char *category, const char *msg) {
    const Fmi2Instance *f = (const Fmi2Instance *)inst;
    /* the logger's message is a format string for the importer: pass ours as an argument */
    f->cb.logger(f->cb.componentEnvironment, f->instance_name, (fmi2Status)st, category, "%s", msg);
}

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

static void *core_alloc(Instance *inst, size_t n) {
    return mem_alloc(&((Fmi2Instance *)inst)->cb, n);
}

static void core_free(Instance *inst, void *p) {
    mem_free(&((Fmi2Instance *)inst)->cb, p);
}

/* ----------------------------------------------------------------------- version, types */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    CHECK(fmi2SetDebugLogging, OP_SetDebugLogging);
    return status(core_set_debug_logging(inst, "fmi2SetDebugLogging", loggingOn != fmi2False,
                                         nCategories, categories));
}

/* ------------------------------------------------------------------ instance life cycle */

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
    Fmi2Instance *f = mem_alloc(functions, sizeof *f);
    if (!f) return NULL;
    memset(f, 0, sizeof *f);
    f->cb = *functions;
    f->instance_name = mem_alloc(functions, strlen(instanceName) + 1);
    if (!f->instance_name) {
        mem_free(functions, f);
        return NULL;
    }
    strcpy(f->instance_name, instanceName);
    const CoreCallbacks cb = {log_message, core_alloc, core_free};
    core_instance_init_for(&f->core, f->instance_name, &cb, loggingOn != fmi2False,
                           fmuType == fmi2ModelExchange, 2);
    return f;
}

void fmi2FreeInstance(fmi2Component c) {
    Fmi2Instance *f = (Fmi2Instance *)c;
    if (!f) return;
    core_log(&f->core, LOG_CALLS, "fmi2FreeInstance");
    core_free_all_fmu_states(&f->core);
    fmi2CallbackFunctions cb = f->cb;
    mem_free(&cb, f->instance_name);
    mem_free(&cb, f);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    CHECK(fmi2SetupExperiment, OP_SetupExperiment);
    CoreStatus st = core_setup_experiment(inst, "fmi2SetupExperiment", startTime,
                                          stopTimeDefined != fmi2False, stopTime);
    if (st == CORE_OK && toleranceDefined)
        core_log(inst, LOG_EVENTS, "fmi2SetupExperiment: tolerance %g ignored; the FMU's own "
                 "tolerance parameters apply.", tolerance);
    return status(st);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(fmi2EnterInitializationMode, OP_EnterInitializationMode);
    return status(core_enter_initialization(inst));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(fmi2ExitInitializationMode, OP_ExitInitializationMode);
    return status(core_exit_initialization(inst));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK(fmi2Terminate, OP_Terminate);
    inst->phase = PH_Terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK(fmi2Reset, OP_Reset);
    core_reset(inst);
    core_log(inst, LOG_EVENTS, "Reset.");
    return fmi2OK;
}

/* ------------------------------------------------------------------------- get and set */

#define DEFINE_GET_SET(TYPE, CTYPE, VT, KIND)                                              \
    fmi2Status fmi2Get##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,   \
                             CTYPE value[]) {                                              \
        CHECK(fmi2Get##TYPE, OP_Get);                                                      \
        return status(core_get(inst, "fmi2Get" #TYPE, vr, nvr, VT, KIND, value));          \
    }                                                                                      \
    fmi2Status fmi2Set##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,   \
                             const CTYPE value[]) {                                        \
        CHECK(fmi2Set##TYPE, OP_Set);                                                      \
        return status(core_set(inst, "fmi2Set" #TYPE, vr, nvr, VT, KIND, value));          \
    }

DEFINE_GET_SET(Real, fmi2Real, VT_Real, ARRAY_DOUBLE)
DEFINE_GET_SET(Integer, fmi2Integer, VT_Integer, ARRAY_INT)
DEFINE_GET_SET(Boolean, fmi2Boolean, VT_Boolean, ARRAY_INT)

static fmi2Status no_strings(Instance *inst, const char *fn, const fmi2ValueReference vr[],
                             size_t nvr, const void *value) {
    if (nvr > 0 && (!vr || !value))
        return status(core_refuse(inst, "%s: NULL array with nvr = %zu.", fn, nvr));
    if (nvr > 0)
        return status(core_refuse(inst, "%s: unknown value reference %u (this FMU has no String "
                                  "variables).", fn, vr[0]));
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    CHECK(fmi2GetString, OP_Get);
    return no_strings(inst, "fmi2GetString", vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    CHECK(fmi2SetString, OP_Set);
    return no_strings(inst, "fmi2SetString", vr, nvr, value);
}

/* ------------------------------------------------------------------------------ stepping */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi2DoStep, OP_DoStep);
    return status(core_do_step(inst, "fmi2DoStep", currentCommunicationPoint,
                               communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK(fmi2CancelStep, OP_CancelStep);
    return fmi2Error;
}

/* fmi2Discard: "the slave is not able to return the required status information" (FMI 2.0.x
 * section 4.2.3); a NULL value pointer is refused. */
static fmi2Status no_status(Instance *inst, const char *fn, fmi2StatusKind s, const void *value) {
    if (!value) return status(core_refuse(inst, "%s: value is NULL.", fn));
    core_log(inst, LOG_WARNING, "%s: status kind %d is not provided (fmi2DoStep never returns "
             "fmi2Pending).", fn, (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    CHECK(fmi2GetStatus, OP_GetStatus);
    return no_status(inst, "fmi2GetStatus", s, value);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK(fmi2GetRealStatus, OP_GetStatus);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = inst->time;
        return fmi2OK;
    }
    return no_status(inst, "fmi2GetRealStatus", s, value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    CHECK(fmi2GetIntegerStatus, OP_GetStatus);
    return no_status(inst, "fmi2GetIntegerStatus", s, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK(fmi2GetBooleanStatus, OP_GetStatus);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return no_status(inst, "fmi2GetBooleanStatus", s, value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    CHECK(fmi2GetStringStatus, OP_GetStatus);
    return no_status(inst, "fmi2GetStringStatus", s, value);
}

/* ------------------------------------------------------- capabilities declared as false */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown, (void)nUnknown, (void)vKnown, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    CHECK(fmi2GetDirectionalDerivative, OP_GetDirectionalDerivative);
    return status(core_refuse(inst, "fmi2GetDirectionalDerivative: not provided "
                              "(providesDirectionalDerivative = false)."));
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    CHECK(fmi2SetRealInputDerivatives, OP_SetInputDerivatives);
    return status(core_refuse(inst, "fmi2SetRealInputDerivatives: not provided "
                              "(canInterpolateInputs = false)."));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    CHECK(fmi2GetRealOutputDerivatives, OP_GetOutputDerivatives);
    return status(core_refuse(inst, "fmi2GetRealOutputDerivatives: not provided "
                              "(maxOutputDerivativeOrder = 0)."));
}

/* ------------------------------------------------------------------------- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(fmi2GetFMUstate, OP_GetFMUState);
    return status(core_get_fmu_state(inst, "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK(fmi2SetFMUstate, OP_SetFMUState);
    return status(core_set_fmu_state(inst, "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(fmi2FreeFMUstate, OP_FreeFMUState);
    return status(core_free_fmu_state(inst, "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    CHECK(fmi2SerializedFMUstateSize, OP_SerializedFMUStateSize);
    if (!FMUstate || !size)
        return status(core_refuse(inst, "fmi2SerializedFMUstateSize: FMUstate or size is NULL."));
    *size = core_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    CHECK(fmi2SerializeFMUstate, OP_SerializeFMUState);
    return status(core_serialize(inst, "fmi2SerializeFMUstate", FMUstate,
                                 (unsigned char *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    CHECK(fmi2DeSerializeFMUstate, OP_DeserializeFMUState);
    return status(core_deserialize(inst, "fmi2DeSerializeFMUstate",
                                   (const unsigned char *)serializedState, size, FMUstate));
}

/* ------------------------------------------------------------------- Model Exchange */

#if MODEL_HAS_ME
fmi2Status fmi2EnterEventMode(fmi2Component c) {
    CHECK(fmi2EnterEventMode, OP_EnterEventMode);
    inst->phase = PH_EventMode;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    CHECK(fmi2NewDiscreteStates, OP_NewDiscreteStates);
    if (!info) return status(core_refuse(inst, "fmi2NewDiscreteStates: fmi2EventInfo is NULL."));
    double next;
    CoreStatus st = core_new_discrete_states(inst, "fmi2NewDiscreteStates", &next);
    if (st > CORE_WARNING) return status(st);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = isfinite(next) ? fmi2True : fmi2False;
    info->nextEventTime = isfinite(next) ? next : 0.0;
    return status(st);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    CHECK(fmi2EnterContinuousTimeMode, OP_EnterContinuousTimeMode);
    inst->phase = PH_ContinuousTimeMode;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi2CompletedIntegratorStep, OP_CompletedIntegratorStep);
    if (!enterEventMode || !terminateSimulation)
        return status(core_refuse(inst, "fmi2CompletedIntegratorStep: enterEventMode or "
                                  "terminateSimulation is NULL."));
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    CHECK(fmi2SetTime, OP_SetTime);
    return status(core_set_time(inst, "fmi2SetTime", time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK(fmi2SetContinuousStates, OP_SetContinuousStates);
    return status(core_set_states(inst, "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    CHECK(fmi2GetDerivatives, OP_GetDerivatives);
    return status(core_get_me(inst, "fmi2GetDerivatives", 0, dx, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    CHECK(fmi2GetEventIndicators, OP_GetDerivatives);
    return status(core_get_me(inst, "fmi2GetEventIndicators", 1, z, nz));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK(fmi2GetContinuousStates, OP_GetDerivatives);
    return status(core_get_me(inst, "fmi2GetContinuousStates", 2, x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominals[], size_t nx) {
    CHECK(fmi2GetNominalsOfContinuousStates, OP_GetNominals);
    return status(core_get_me(inst, "fmi2GetNominalsOfContinuousStates", 3, nominals, nx));
}
#endif
