/* The FMI-version-independent core (core.h).  Every operation is checked against the table of
 * phases in which it is allowed; an illegal call is answered with an error and a logged
 * reason, leaving the instance as it was.  Any other error (a refused argument or value, a
 * failed computation) is logged and moves the instance to the Error phase (FMI 2.0.x section
 * 2.1.3: the instance cannot go on; from Error only getters, FMU state restore, reset and free
 * are allowed).  No output ever holds a non-finite value: one that came out non-finite keeps
 * its last value and the call fails. */
#include "core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *const LOG_CATEGORY_NAMES[N_LOG_CATEGORIES] = {"logEvents", "logStatusWarning",
                                                           "logStatusError", "logCalls"};
const char *const LOG_CATEGORY_DESCRIPTIONS[N_LOG_CATEGORIES] = {
    "Initialization, resets and parameter changes", "Messages with status Warning",
    "Messages with status Error", "Every call of an FMI function"};

/* ------------------------------------------------------------ the state machine table */

#define ME_MODES (PH_EventMode | PH_ContinuousTimeMode)
#define ANY_LIVE_PHASE                                                                     \
    (PH_Instantiated | PH_InitializationMode | PH_StepComplete | PH_StepFailed |           \
     PH_Terminated | PH_Error | ME_MODES)
#define AFTER_INSTANTIATION                                                                \
    (PH_InitializationMode | PH_StepComplete | PH_StepFailed | PH_Terminated | PH_Error | ME_MODES)

const unsigned int CORE_ALLOWED[N_CORE_OPS] = {
    [OP_SetDebugLogging] = ANY_LIVE_PHASE,
    [OP_SetupExperiment] = PH_Instantiated,
    [OP_EnterInitializationMode] = PH_Instantiated,
    [OP_ExitInitializationMode] = PH_InitializationMode,
    [OP_Terminate] = PH_StepComplete | PH_StepFailed | ME_MODES,
    [OP_Reset] = ANY_LIVE_PHASE,
    [OP_Get] = AFTER_INSTANTIATION,
    [OP_Set] = PH_Instantiated | PH_InitializationMode | PH_StepComplete | ME_MODES,
    [OP_GetFMUState] = ANY_LIVE_PHASE,
    [OP_SetFMUState] = ANY_LIVE_PHASE,
    [OP_FreeFMUState] = ANY_LIVE_PHASE,
    [OP_SerializedFMUStateSize] = ANY_LIVE_PHASE,
    [OP_SerializeFMUState] = ANY_LIVE_PHASE,
    [OP_DeserializeFMUState] = ANY_LIVE_PHASE,
    [OP_GetDirectionalDerivative] = AFTER_INSTANTIATION,
    [OP_SetInputDerivatives] = PH_Instantiated | PH_InitializationMode | PH_StepComplete,
    [OP_GetOutputDerivatives] = PH_StepComplete | PH_StepFailed | PH_Terminated | PH_Error,
    [OP_DoStep] = PH_StepComplete,
    [OP_CancelStep] = 0,
    [OP_GetStatus] = PH_StepComplete | PH_StepFailed | PH_Terminated,
    /* Model Exchange, FMI 2.0.x section 3.2.3, FMI 3.0 section 3.2 */
    [OP_EnterEventMode] = PH_ContinuousTimeMode,
    [OP_NewDiscreteStates] = PH_EventMode,
    [OP_EnterContinuousTimeMode] = PH_EventMode,
    [OP_CompletedIntegratorStep] = PH_ContinuousTimeMode,
    [OP_SetTime] = ME_MODES,
    [OP_SetContinuousStates] = PH_ContinuousTimeMode,
    [OP_GetDerivatives] = PH_InitializationMode | ME_MODES | PH_Terminated | PH_Error,
    [OP_GetNominals] = PH_Instantiated | PH_InitializationMode | ME_MODES | PH_Terminated | PH_Error,
};

const char *core_phase_name(Phase p) {
    switch (p) {
    case PH_StartAndEnd: return "StartAndEnd";
    case PH_Instantiated: return "Instantiated";
    case PH_InitializationMode: return "InitializationMode";
    case PH_StepComplete: return "StepComplete";
    case PH_StepFailed: return "StepFailed";
    case PH_Terminated: return "Terminated";
    case PH_Error: return "Error";
    case PH_Fatal: return "Fatal";
    case PH_EventMode: return "EventMode";
    case PH_ContinuousTimeMode: return "ContinuousTimeMode";
    }
    return "?";
}

/* The phase as the glue's FMI version calls it. */
static const char *phase_name(const Instance *inst, Phase p) {
    if (inst->fmi_version == 3 && p == PH_StepComplete) return "StepMode";
    if (inst->fmi_version == 3 && p == PH_StepFailed) return "StepDiscarded";
    return core_phase_name(p);
}

static void allowed_names(const Instance *inst, unsigned int mask, char *buf, size_t len) {
    buf[0] = '\0';
    if (mask == 0) {
        snprintf(buf, len, "none");
        return;
    }
    for (unsigned int bit = 1; bit <= PH_ContinuousTimeMode; bit <<= 1) {
        if (mask & bit) {
            size_t n = strlen(buf);
            snprintf(buf + n, len - n, "%s%s", n ? ", " : "", phase_name(inst, (Phase)bit));
        }
    }
}

/* ---------------------------------------------------------------------------- logging */

void core_log(Instance *inst, int category, const char *fmt, ...) {
    if (!inst || !inst->cb.log) return;
    int always = category == LOG_ERROR || category == LOG_WARNING;
    if (!always && !(inst->logging_on && (inst->log_mask & (1u << category)))) return;
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    CoreStatus status = category == LOG_ERROR ? CORE_ERROR
                        : category == LOG_WARNING ? CORE_WARNING : CORE_OK;
    inst->cb.log(inst, status, LOG_CATEGORY_NAMES[category], msg);
}

int core_allowed(Instance *inst, const char *fn, CoreOp op) {
    if (!inst) return 0;
    core_log(inst, LOG_CALLS, "%s", fn);
    unsigned int mask = CORE_ALLOWED[op];
    if (inst->phase & mask) return 1;
    char names[320];
    allowed_names(inst, mask, names, sizeof names);
    core_log(inst, LOG_ERROR, "Illegal call sequence: %s called in state %s; allowed: %s.", fn,
             phase_name(inst, inst->phase), names);
    return 0;
}

CoreStatus core_to_error(Instance *inst) {
    inst->phase = PH_Error;
    return CORE_ERROR;
}

CoreStatus core_refuse(Instance *inst, const char *fmt, ...) {
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    core_log(inst, LOG_ERROR, "%s", msg);
    return core_to_error(inst);
}

/* A model's message at the status it came with: a warning is logged as one, an error as one. */
static CoreStatus model_status(Instance *inst, ModelStatus st, const char *fn, const char *msg) {
    if (st == MODEL_OK) return CORE_OK;
    if (st == MODEL_WARNING) {
        core_log(inst, LOG_WARNING, "%s", msg);
        return CORE_WARNING;
    }
    core_log(inst, LOG_ERROR, "%s%s%s", fn ? fn : "", fn ? ": " : "", msg);
    return CORE_ERROR;
}

CoreStatus core_set_debug_logging(Instance *inst, const char *fn, int logging_on, size_t n,
                                  const char *const categories[]) {
    if (n > 0 && !categories)
        return core_refuse(inst, "%s: categories is NULL with nCategories = %zu.", fn, n);
    unsigned int mask = 0;
    for (size_t i = 0; i < n; i++) {
        int k = 0;
        while (k < N_LOG_CATEGORIES && (!categories[i] || strcmp(categories[i], LOG_CATEGORY_NAMES[k])))
            k++;
        if (k == N_LOG_CATEGORIES) {
            return core_refuse(inst, "%s: unknown log category \"%s\"; expected "
                               "logEvents, logStatusWarning, logStatusError or logCalls.", fn,
                               categories[i] ? categories[i] : "(null)");
        }
        mask |= 1u << k;
    }
    inst->logging_on = logging_on;
    inst->log_mask = n == 0 ? ~0u : mask;
    return CORE_OK;
}

/* ------------------------------------------------------------------ instance life cycle */

void core_reset(Instance *inst) {
    vars_set_defaults(&inst->v);
    memset(&inst->s, 0, sizeof inst->s);
    inst->time = 0.0;
    inst->start_time = 0.0;
    inst->stop_time = 0.0;
    inst->stop_time_defined = 0;
    inst->outputs_stale = 1;
    inst->logging_on = inst->logging_on_at_instantiate;
    inst->log_mask = ~0u;
    inst->phase = PH_Instantiated;
}

void core_instance_init(Instance *inst, const char *instance_name, const CoreCallbacks *cb,
                        int logging_on) {
    core_instance_init_for(inst, instance_name, cb, logging_on, 0, 2);
}

void core_instance_init_for(Instance *inst, const char *instance_name, const CoreCallbacks *cb,
                            int logging_on, int model_exchange, int fmi_version) {
    inst->instance_name = instance_name;
    inst->model_exchange = MODEL_HAS_ME && model_exchange;
    inst->fmi_version = fmi_version;
    inst->cb = *cb;
    core_guid(inst->guid);
    /* the GUID's first 8 hex digits as a number: differs between the FMUs */
    inst->snapshot_tag = strtoull(inst->guid + 1, NULL, 16) ^ 0x5653504853534e50ULL;
    inst->logging_on_at_instantiate = logging_on;
    core_reset(inst);
    core_log(inst, LOG_EVENTS, "Instantiated %s (%s) for %s.", MODEL_IDENTIFIER, inst->guid,
             inst->model_exchange ? "Model Exchange" : "co-simulation");
}

CoreStatus core_setup_experiment(Instance *inst, const char *fn, double start_time,
                                 int stop_time_defined, double stop_time) {
    if (!isfinite(start_time) || (stop_time_defined && !(isfinite(stop_time) && stop_time >= start_time))) {
        return core_refuse(inst, "%s: expected finite startTime <= stopTime but was "
                           "startTime = %.16g, stopTime = %.16g.", fn, start_time, stop_time);
    }
    inst->start_time = inst->time = start_time;
    inst->stop_time = stop_time;
    inst->stop_time_defined = stop_time_defined != 0;
    return CORE_OK;
}

CoreStatus core_enter_initialization(Instance *inst) {
    inst->phase = PH_InitializationMode;
    inst->outputs_stale = 1;
    return CORE_OK;
}

/* 1 if every Real output is finite; else logs the first that is not, gives every output its
 * value from `before` back and returns 0. */
static int outputs_finite(Instance *inst, const char *fn) {
    const VarInfo *bad = NULL;
    for (int i = 0; i < N_VARS && !bad; i++) {
        const VarInfo *x = &VAR_TABLE[i];
        if (x->causality == CA_output && x->type == VT_Real && !isfinite(vars_value(&inst->v, x)))
            bad = x;
    }
    if (!bad) return 1;
    core_log(inst, LOG_ERROR, "%s at t = %.16g: output %s = %g is not finite; every output keeps "
             "its previous value.", fn, inst->time, bad->name, vars_value(&inst->v, bad));
    return 0;
}

/* Parameters checked, then the model initialized (outputs up to date). */
static CoreStatus initialize_now(Instance *inst) {
    Vars before = inst->v;
    char msg[1024];
    CoreStatus st = model_status(inst, model_start(&inst->s, &inst->v, inst->time, msg, sizeof msg),
                                 NULL, msg);
#if MODEL_HAS_ME
    if (inst->model_exchange && st <= CORE_WARNING) {
        CoreStatus st2 = model_status(inst, model_me_evaluate(&inst->s, &inst->v, inst->time, msg,
                                                              sizeof msg), NULL, msg);
        if (st2 > st) st = st2;
    }
#endif
    if (st <= CORE_WARNING && !outputs_finite(inst, "Initialization")) {
        inst->v = before;
        st = CORE_ERROR;
    }
    if (st <= CORE_WARNING) inst->outputs_stale = 0;
    return st;
}

CoreStatus core_exit_initialization(Instance *inst) {
    CoreStatus st = initialize_now(inst);
    if (st > CORE_WARNING) return core_to_error(inst);
    inst->phase = inst->model_exchange ? PH_EventMode : PH_StepComplete;
    core_log(inst, LOG_EVENTS, "Initialized at t = %.16g.", inst->time);
    return st;
}

/* ------------------------------------------------------------------------- get and set */

static const VarInfo *lookup(Instance *inst, const char *fn, unsigned int vr, VarType type) {
    /* an Enumeration is read and written as an Integer (FMI 2.0; md_gen writes it as one) */
    static const char *const type_names[] = {"Real", "Integer", "Boolean", "Integer"};
    int i = var_index(vr);
    if (i < 0) {
        core_log(inst, LOG_ERROR, "%s: unknown value reference %u.", fn, vr);
        return NULL;
    }
    const VarInfo *x = &VAR_TABLE[i];
    if (x->type != type && !(type == VT_Integer && x->type == VT_Enumeration)) {
        core_log(inst, LOG_ERROR, "%s: variable %s (vr %u) is of type %s, not %s.", fn, x->name,
                 vr, type_names[x->type], type_names[type]);
        return NULL;
    }
    return x;
}

static int null_array(Instance *inst, const char *fn, size_t n, const void *a, const void *b) {
    if (n > 0 && (!a || !b)) {
        core_log(inst, LOG_ERROR, "%s: NULL array with nvr = %zu.", fn, n);
        return 1;
    }
    return 0;
}

/* In initialization mode outputs are computed on demand; in Model Exchange they follow the
 * time, the states and the inputs, evaluated when read after any of them changed. */
static CoreStatus refresh_outputs(Instance *inst) {
    if (!inst->outputs_stale) return CORE_OK;
    if (inst->phase == PH_InitializationMode) return initialize_now(inst);
#if MODEL_HAS_ME
    if (inst->model_exchange && (inst->phase & ME_MODES)) {
        Vars before = inst->v;
        char msg[1024];
        CoreStatus st = model_status(inst, model_me_evaluate(&inst->s, &inst->v, inst->time, msg,
                                                             sizeof msg), NULL, msg);
        if (st <= CORE_WARNING && !outputs_finite(inst, "Model evaluation")) {
            inst->v = before;
            st = CORE_ERROR;
        }
        if (st <= CORE_WARNING) inst->outputs_stale = 0;
        return st;
    }
#endif
    return CORE_OK;
}

static double array_get(CoreArray kind, const void *values, size_t i) {
    switch (kind) {
    case ARRAY_DOUBLE: return ((const double *)values)[i];
    case ARRAY_INT: return (double)((const int *)values)[i];
    case ARRAY_BOOL8: return (double)((const unsigned char *)values)[i];
    case ARRAY_INT64: return (double)((const int64_t *)values)[i];
    }
    return 0.0;
}

static void array_put(CoreArray kind, void *values, size_t i, double x) {
    switch (kind) {
    case ARRAY_DOUBLE: ((double *)values)[i] = x; break;
    case ARRAY_INT: ((int *)values)[i] = (int)x; break;
    case ARRAY_BOOL8: ((unsigned char *)values)[i] = x != 0.0; break;
    case ARRAY_INT64: ((int64_t *)values)[i] = (int64_t)x; break;
    }
}

CoreStatus core_get(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                    VarType type, CoreArray kind, void *values) {
    if (null_array(inst, fn, n, vr, values)) return core_to_error(inst);
    for (size_t i = 0; i < n; i++) /* all checked before any is written */
        if (!lookup(inst, fn, vr[i], type)) return core_to_error(inst);
    CoreStatus st = refresh_outputs(inst);
    if (st > CORE_WARNING) return core_to_error(inst);
    for (size_t i = 0; i < n; i++) {
        const VarInfo *x = &VAR_TABLE[var_index(vr[i])];
        if (x->type == VT_Real && kind == ARRAY_DOUBLE)
            ((double *)values)[i] = *(const double *)((const char *)&inst->v + x->offset);
        else
            array_put(kind, values, i, vars_value(&inst->v, x));
    }
    return st;
}

/* May variable x take a new value in the current phase? */
static int settable(Instance *inst, const char *fn, const VarInfo *x) {
    const char *why = NULL;
    if (x->causality == CA_output)
        why = "it is an output";
    else if (x->causality == CA_local)
        why = "it is calculated by the FMU";
    else if (x->causality == CA_parameter && x->variability == VA_fixed &&
             (inst->phase & (PH_StepComplete | ME_MODES)))
        why = "it is a fixed parameter, settable only before ExitInitializationMode";
    else if (x->causality == CA_parameter && inst->phase == PH_ContinuousTimeMode)
        why = "a tunable parameter changes only in event mode";
    else if (x->causality == CA_input && inst->phase == PH_ContinuousTimeMode &&
             x->variability != VA_continuous)
        why = "a discrete input changes only in event mode";
    if (!why) return 1;
    core_log(inst, LOG_ERROR, "%s: cannot set %s: %s.", fn, x->name, why);
    return 0;
}

/* Reals must be finite (their range is checked with the parameters, see vartable.h); Integers
 * and Enumerations must lie in their declared range or items; Booleans are stored as 1 or 0
 * whatever nonzero value came. */
static int value_ok(const VarInfo *x, double value, char *why, size_t len) {
    if (x->type == VT_Real) return !var_check_finite(x, value, why, len);
    return !var_check_value(x, value, why, len);
}

static void store(Vars *v, const VarInfo *x, CoreArray kind, const void *values, size_t i) {
    char *p = (char *)v + x->offset;
    if (x->type == VT_Real)
        *(double *)p = kind == ARRAY_DOUBLE ? ((const double *)values)[i] : array_get(kind, values, i);
    else if (x->type == VT_Boolean)
        *(int *)p = array_get(kind, values, i) != 0.0;
    else
        *(int *)p = (int)array_get(kind, values, i);
}

/* The tunable parameters changed in StepComplete are checked with the model's rules, and
 * rolled back if refused. */
CoreStatus core_set(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                    VarType type, CoreArray kind, const void *values) {
    if (null_array(inst, fn, n, vr, values)) return core_to_error(inst);
    int params = 0;
    for (size_t i = 0; i < n; i++) {
        const VarInfo *x = lookup(inst, fn, vr[i], type);
        if (!x || !settable(inst, fn, x)) return core_to_error(inst);
        char why[640];
        if (!value_ok(x, array_get(kind, values, i), why, sizeof why))
            return core_refuse(inst, "%s: %s.", fn, why);
        params |= x->causality == CA_parameter;
    }
    Vars before = inst->v;
    for (size_t i = 0; i < n; i++) store(&inst->v, &VAR_TABLE[var_index(vr[i])], kind, values, i);
    inst->outputs_stale = 1;
    if (params && (inst->phase & (PH_StepComplete | ME_MODES))) {
        char msg[1024];
        if (model_validate(&inst->v, msg, sizeof msg)) {
            inst->v = before;
            return core_refuse(inst, "%s", msg);
        }
        core_log(inst, LOG_EVENTS, "Tunable parameter changed at t = %.16g.", inst->time);
    }
    return CORE_OK;
}

/* ------------------------------------------------------------------------------ stepping */

/* The tolerance on currentCommunicationPoint: a few ulps of the time (a master's t0 + k*h and
 * the FMU's t + h round differently) or a millionth of the step, whichever is larger. */
static double time_tolerance(double t, double time, double h) {
    const double big = fmax(fabs(t), fabs(time));
    const double ulp = nextafter(big, INFINITY) - big;
    return fmax(4.0 * ulp, 1e-6 * h);
}

CoreStatus core_do_step(Instance *inst, const char *fn, double t, double h) {
    if (!(h > 0.0) || !isfinite(h))
        return core_refuse(inst, "%s: expected communicationStepSize > 0 but was %.16g.", fn, h);
    if (!isfinite(t) || !(fabs(t - inst->time) <= time_tolerance(t, inst->time, h)))
        return core_refuse(inst, "%s: expected currentCommunicationPoint = %.16g but was %.16g "
                           "(accepted: within %.3g s, 4 ulps of the time or 1e-6 of the step).",
                           fn, inst->time, t, time_tolerance(t, inst->time, h));
    if (!(t + h > t))
        return core_refuse(inst, "%s: communicationStepSize = %.16g is below the resolution "
                           "of the time %.16g; expected a step that advances the time.", fn, h, t);
    /* what the importer reads after a failed step: the last successful communication point */
    const Vars before = inst->v;
    const ModelState model_before = inst->s;
    const double time_before = inst->time;
    inst->time = t;
    char msg[1024];
    char where[64];
    snprintf(where, sizeof where, "%s at t = %.16g", fn, t);
    CoreStatus st = model_status(inst, model_advance(&inst->s, &inst->v, t, h, msg, sizeof msg),
                                 where, msg);
    if (st <= CORE_WARNING && !outputs_finite(inst, fn)) st = CORE_ERROR;
    if (st > CORE_WARNING) {
        inst->v = before;
        inst->s = model_before;
        inst->time = time_before;
        core_log(inst, LOG_EVENTS, "%s failed: every output keeps its value of t = %.16g.", fn,
                 time_before);
        return core_to_error(inst);
    }
    inst->time = t + h;
    return st;
}

/* ------------------------------------------------------------------------- FMU states */

/* A snapshot is plain numbers: the variable values, the model's state, the time and the
 * phase.  Serialized it is [SerialHeader][Snapshot][CRC-32C of everything before], the
 * header identifying it and the CRC guarding every byte (docs/fmi-interface-rules.md). */
typedef struct Snapshot {
    uint64_t tag;  /* the instance's snapshot_tag: refuses pointers that are not this FMU's */
    double time, start_time, stop_time;
    int32_t stop_time_defined, phase, outputs_stale, model_exchange;
    Vars v;
    ModelState s;
} Snapshot;

/* A live FMU state: the snapshot first (the FMU state pointer points to it), then the links of
 * the instance's list. */
typedef struct SnapshotNode {
    Snapshot snap;
    struct SnapshotNode *prev, *next;
} SnapshotNode;

/* The instance's live state at `state`, or NULL: pointers are compared, not dereferenced. */
static SnapshotNode *live_state(const Instance *inst, const void *state) {
    for (SnapshotNode *n = inst->snapshots; n; n = n->next)
        if ((const void *)n == state) return n;
    return NULL;
}

static Snapshot *new_state(Instance *inst) {
    SnapshotNode *n = inst->cb.alloc(inst, sizeof *n);
    if (!n) return NULL;
    n->prev = NULL;
    n->next = inst->snapshots;
    if (n->next) n->next->prev = n;
    inst->snapshots = n;
    return &n->snap;
}

static void drop_state(Instance *inst, SnapshotNode *n) {
    if (n->prev) n->prev->next = n->next;
    else inst->snapshots = n->next;
    if (n->next) n->next->prev = n->prev;
    inst->cb.free(inst, n);
}

void core_free_all_fmu_states(Instance *inst) {
    while (inst->snapshots) drop_state(inst, inst->snapshots);
}

typedef struct SerialHeader {
    char magic[8];        /* "VSPHSFMU" */
    uint32_t version;     /* SERIAL_VERSION */
    uint32_t model_state_version;
    uint64_t size;        /* of the whole serialized state, CRC included */
    char guid[40];
} SerialHeader;

/* 3: CRC-32C trailer; 4: the snapshot records the interface type (co-simulation or Model
 * Exchange) */
#define SERIAL_VERSION 4u
#define CRC_SIZE 4u

static void take_snapshot(const Instance *inst, Snapshot *p) {
    memset(p, 0, sizeof *p);
    p->tag = inst->snapshot_tag;
    p->time = inst->time;
    p->start_time = inst->start_time;
    p->stop_time = inst->stop_time;
    p->stop_time_defined = inst->stop_time_defined;
    p->phase = (int32_t)inst->phase;
    p->outputs_stale = inst->outputs_stale;
    p->model_exchange = inst->model_exchange;
    p->v = inst->v;
    p->s = inst->s;
}

static void restore_snapshot(Instance *inst, const Snapshot *p) {
    inst->time = p->time;
    inst->start_time = p->start_time;
    inst->stop_time = p->stop_time;
    inst->stop_time_defined = p->stop_time_defined;
    inst->phase = (Phase)p->phase;
    inst->outputs_stale = p->outputs_stale;
    inst->v = p->v;
    inst->s = p->s;
}

/* A snapshot taken in a phase of this instance's interface type (co-simulation or Model
 * Exchange: a state of one is not a state of the other). */
static int phase_ok(const Instance *inst, const Snapshot *p) {
    int common = p->phase == PH_Instantiated || p->phase == PH_InitializationMode ||
                 p->phase == PH_Terminated || p->phase == PH_Error;
    if (p->model_exchange != inst->model_exchange) return 0;
    if (inst->model_exchange) return common || p->phase == PH_EventMode || p->phase == PH_ContinuousTimeMode;
    return common || p->phase == PH_StepComplete || p->phase == PH_StepFailed;
}

/* The values of a snapshot pass what fmi2Set* and initialization would ask of them: every
 * Integer, Enumeration and Boolean is one the setters store, every Real finite, the times
 * finite; in a phase after initialization the parameters pass model_validate (declared ranges
 * and the model's rules) and the model's state its field table and model_check_state.  0, or 1 with msg. */
static int snapshot_values_ok(const Snapshot *p, char *msg, size_t len) {
    if (!isfinite(p->time) || !isfinite(p->start_time) || !isfinite(p->stop_time)) {
        snprintf(msg, len, "time = %.16g, start time = %.16g, stop time = %.16g: expected finite "
                 "numbers", p->time, p->start_time, p->stop_time);
        return 1;
    }
    for (int i = 0; i < N_VARS; i++) {
        const VarInfo *x = &VAR_TABLE[i];
        const double value = vars_value(&p->v, x);
        if (x->type == VT_Boolean && value != 0.0 && value != 1.0) {
            snprintf(msg, len, "%s = %.16g: expected a Boolean stored as 0 or 1", x->name, value);
            return 1;
        }
        if (x->type == VT_Real ? var_check_finite(x, value, msg, len)
                               : (x->causality != CA_output && var_check_value(x, value, msg, len)))
            return 1;
    }
    /* a state that can step again (or could have): its parameters were accepted once; an
     * Error state may hold the refused values that put it there, and never steps */
    const int initialized = p->phase == PH_StepComplete || p->phase == PH_StepFailed ||
                            p->phase == PH_Terminated || p->phase == PH_EventMode ||
                            p->phase == PH_ContinuousTimeMode;
    if (!initialized) return 0;
    return model_validate(&p->v, msg, len) ||
           check_state_fields(&p->s, MODEL_STATE_FIELDS, MODEL_N_STATE_FIELDS, msg, len) ||
           model_check_state(&p->s, &p->v, p->time, p->start_time, msg, len);
}

CoreStatus core_get_fmu_state(Instance *inst, const char *fn, void **state) {
    if (!state) return core_refuse(inst, "%s: FMUstate is NULL.", fn);
    if (*state && !live_state(inst, *state))
        return core_refuse(inst, "%s: *FMUstate is neither NULL nor a live state of this "
                           "instance.", fn);
    Snapshot *p = *state ? (Snapshot *)*state : new_state(inst);
    if (!p) return core_refuse(inst, "%s: out of memory.", fn);
    take_snapshot(inst, p);
    *state = p;
    return CORE_OK;
}

CoreStatus core_set_fmu_state(Instance *inst, const char *fn, const void *state) {
    if (!state) return core_refuse(inst, "%s: FMUstate is NULL.", fn);
    if (!live_state(inst, state))
        return core_refuse(inst, "%s: FMUstate is not a live state of this instance (freed, of "
                           "another instance or FMU, or not a state).", fn);
    const Snapshot *p = state;
    if (p->tag != inst->snapshot_tag || !phase_ok(inst, p))
        return core_refuse(inst, "%s: FMUstate is not a state of this FMU.", fn);
    char why[768];
    if (snapshot_values_ok(p, why, sizeof why))
        return core_refuse(inst, "%s: the state holds a value that the setters or the model would refuse: %s.", fn,
                           why);
    restore_snapshot(inst, p);
    return CORE_OK;
}

CoreStatus core_free_fmu_state(Instance *inst, const char *fn, void **state) {
    if (!state || !*state) return CORE_OK;
    SnapshotNode *n = live_state(inst, *state);
    if (!n)
        return core_refuse(inst, "%s: *FMUstate is not a live state of this instance (freed "
                           "already, of another instance or FMU, or not a state).", fn);
    drop_state(inst, n);
    *state = NULL;
    return CORE_OK;
}

size_t core_serialized_size(void) {
    return sizeof(SerialHeader) + sizeof(Snapshot) + CRC_SIZE;
}

static void make_header(const Instance *inst, SerialHeader *h) {
    memset(h, 0, sizeof *h);
    memcpy(h->magic, "VSPHSFMU", 8);
    h->version = SERIAL_VERSION;
    h->model_state_version = MODEL_STATE_VERSION;
    h->size = core_serialized_size();
    memcpy(h->guid, inst->guid, sizeof h->guid);
}

static void put_u32le(unsigned char *p, uint32_t x) {
    for (int i = 0; i < 4; i++) p[i] = (unsigned char)(x >> (8 * i));
}

static uint32_t get_u32le(const unsigned char *p) {
    uint32_t x = 0;
    for (int i = 0; i < 4; i++) x |= (uint32_t)p[i] << (8 * i);
    return x;
}

CoreStatus core_serialize(Instance *inst, const char *fn, const void *state, unsigned char *out,
                          size_t size) {
    size_t need = core_serialized_size();
    if (!state || !out || size < need)
        return core_refuse(inst, "%s: expected a state and a buffer of %zu bytes but got %s, %zu "
                           "bytes.", fn, need, state ? "a state" : "NULL", size);
    if (!live_state(inst, state))
        return core_refuse(inst, "%s: FMUstate is not a live state of this instance.", fn);
    SerialHeader h;
    make_header(inst, &h);
    memcpy(out, &h, sizeof h);
    memcpy(out + sizeof h, state, sizeof(Snapshot));
    put_u32le(out + need - CRC_SIZE, core_crc32c(0, out, need - CRC_SIZE));
    return CORE_OK;
}

CoreStatus core_deserialize(Instance *inst, const char *fn, const unsigned char *in, size_t size,
                            void **state) {
    size_t need = core_serialized_size();
    if (!in || !state) return core_refuse(inst, "%s: serializedState or FMUstate is NULL.", fn);
    SerialHeader want, got;
    make_header(inst, &want);
    if (size < sizeof got)
        return core_refuse(inst, "%s: expected %zu bytes but got %zu.", fn, need, size);
    memcpy(&got, in, sizeof got);
    const char *what = memcmp(got.magic, want.magic, 8) ? "not a serialized state of this project"
                       : got.version != want.version ? "serialization version differs"
                       : got.size != need || size != need ? "size differs"
                       : NULL;
    if (!what && get_u32le(in + need - CRC_SIZE) != core_crc32c(0, in, need - CRC_SIZE))
        return core_refuse(inst, "%s: integrity check failed: the CRC-32C of the %zu bytes does "
                           "not match the one stored with them (0x%08x, computed 0x%08x); the "
                           "state was changed or damaged after fmi2SerializeFMUstate.", fn,
                           need - CRC_SIZE, (unsigned)get_u32le(in + need - CRC_SIZE),
                           (unsigned)core_crc32c(0, in, need - CRC_SIZE));
    if (!what)
        what = got.model_state_version != want.model_state_version ? "model state version differs"
               : memcmp(got.guid, want.guid, sizeof got.guid) ? "state of a different FMU (GUID differs)"
               : NULL;
    if (what)
        return core_refuse(inst, "%s: %s; expected %zu bytes of %s state version %u.%u, got %zu "
                           "bytes.", fn, what, need, MODEL_IDENTIFIER, SERIAL_VERSION,
                           (unsigned)MODEL_STATE_VERSION, size);
    Snapshot snap;
    memcpy(&snap, in + sizeof got, sizeof snap);
    if (snap.tag != inst->snapshot_tag || !phase_ok(inst, &snap))
        return core_refuse(inst, "%s: invalid FMI state %d in the buffer.", fn, (int)snap.phase);
    char why[768];
    if (snapshot_values_ok(&snap, why, sizeof why))
        return core_refuse(inst, "%s: the state holds a value that the setters or the model would refuse: %s.", fn,
                           why);
    if (*state && !live_state(inst, *state))
        return core_refuse(inst, "%s: *FMUstate is neither NULL nor a live state of this "
                           "instance.", fn);
    Snapshot *p = *state ? (Snapshot *)*state : new_state(inst);
    if (!p) return core_refuse(inst, "%s: out of memory.", fn);
    *p = snap;
    *state = p;
    return CORE_OK;
}

/* CRC-32C (Castagnoli, reflected polynomial 0x82f63b78), bit by bit: no table, so no static
 * data; a serialized state of ~1 kB takes a few microseconds. */
uint32_t core_crc32c(uint32_t crc, const unsigned char *p, size_t n) {
    crc = ~crc;
    for (size_t i = 0; i < n; i++) {
        crc ^= p[i];
        for (int k = 0; k < 8; k++) crc = (crc >> 1) ^ (0x82f63b78u & (0u - (crc & 1u)));
    }
    return ~crc;
}

/* ------------------------------------------------------------------------ Model Exchange */

#if MODEL_HAS_ME
size_t core_n_states(void) { return N_STATES; }
size_t core_n_event_indicators(void) { return N_EVENT_INDICATORS; }

static int me_array(Instance *inst, const char *fn, size_t n, size_t want, const void *a) {
    if (!inst->model_exchange) {
        core_log(inst, LOG_ERROR, "%s: the instance is not a Model Exchange instance.", fn);
        return 0;
    }
    if (n == want && (n == 0 || a)) return 1;
    core_log(inst, LOG_ERROR, "%s: expected an array of %zu values but got %zu%s.", fn, want, n,
             a ? "" : " (NULL)");
    return 0;
}

CoreStatus core_new_discrete_states(Instance *inst, const char *fn, double *next) {
    *next = INFINITY;
    if (!me_array(inst, fn, 0, 0, NULL)) return core_to_error(inst);
    char msg[1024];
    CoreStatus st = model_status(inst, model_me_event(&inst->s, &inst->v, inst->time, next, msg,
                                                      sizeof msg), fn, msg);
    if (st > CORE_WARNING) return core_to_error(inst);
    inst->outputs_stale = 1;
    return st;
}

CoreStatus core_set_time(Instance *inst, const char *fn, double t) {
    if (!isfinite(t) || t < inst->start_time)
        return core_refuse(inst, "%s: expected a finite time >= startTime = %.16g but was %.16g.",
                           fn, inst->start_time, t);
    inst->time = t;
    inst->outputs_stale = 1;
    return CORE_OK;
}

CoreStatus core_set_states(Instance *inst, const char *fn, const double x[], size_t n) {
    if (!me_array(inst, fn, n, N_STATES, x)) return core_to_error(inst);
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i]))
            return core_refuse(inst, "%s: %s = %g is not finite.", fn,
                               VAR_TABLE[ME_STATES[i].state].name, x[i]);
    model_me_set_states(&inst->s, x);
    inst->outputs_stale = 1;
    return CORE_OK;
}

CoreStatus core_get_me(Instance *inst, const char *fn, int what, double out[], size_t n) {
    size_t want = what == 1 ? N_EVENT_INDICATORS : N_STATES;
    if (!me_array(inst, fn, n, want, out)) return core_to_error(inst);
    if (what == 3) {
        for (size_t i = 0; i < n; i++) out[i] = VAR_TABLE[ME_STATES[i].state].nominal;
        return CORE_OK;
    }
    CoreStatus st = refresh_outputs(inst); /* in initialization mode: the initial states */
    if (st > CORE_WARNING) return core_to_error(inst);
    if (what == 2) {
        model_me_get_states(&inst->s, out);
        return st;
    }
    for (size_t i = 0; i < n; i++) {
        const VarInfo *x = &VAR_TABLE[what == 0 ? ME_STATES[i].derivative : ME_EVENT_INDICATORS[i]];
        out[i] = vars_value(&inst->v, x);
        if (!isfinite(out[i]))
            return core_refuse(inst, "%s at t = %.16g: %s = %g is not finite.", fn, inst->time,
                               x->name, out[i]);
    }
    return st;
}
#endif
