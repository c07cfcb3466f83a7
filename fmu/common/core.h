/* The FMI core shared by every FMU of the project and by every FMI version's glue
 * (fmi2_functions.c and fmi3_functions.c): the state machine table, call
 * checks, logging, get/set dispatch over the variable table, time keeping, stepping through
 * the model API and FMU state snapshots with their serialization.  No FMI type appears here:
 * a glue file maps its types and statuses onto these.
 *
 * A model provides, besides its variables.def:
 *   model.h   MODEL_IDENTIFIER, MODEL_NAME_DESCRIPTION, MODEL_STATE_VERSION, the defaults of
 *             DefaultExperiment, and `typedef struct ModelState {...} ModelState;` holding its
 *             internal state as plain numbers only (it is serialized byte for byte).
 *   model.c   the FMI-free model API (model_api.h).
 *
 * Three different things, three names: Phase (where the instance is in the FMI state
 * machine), ModelState (the model's own evolving state) and Snapshot (what an FMU state,
 * fmi2FMUstate/fmi3FMUState, points to: a copy of everything needed to continue). */
#ifndef VSPHS_CORE_H
#define VSPHS_CORE_H

#include <stddef.h>
#include <stdint.h>

#include "model_api.h"
#include "vartable.h"

#ifndef MODEL_HAS_ME
#define MODEL_HAS_ME 0
#endif

#ifndef VSPHS_VERSION
#define VSPHS_VERSION "0.1.0"
#endif

/* The FMI version of the glue and modelDescription being built (CMakeLists.txt sets it). */
#ifndef VSPHS_FMI_VERSION
#define VSPHS_FMI_VERSION 2
#endif

/* In the order and with the values of fmi2Status and fmi3Status. */
typedef enum CoreStatus {
    CORE_OK = 0,
    CORE_WARNING = 1,
    CORE_DISCARD = 2,
    CORE_ERROR = 3,
    CORE_FATAL = 4
} CoreStatus;

/* The states of the FMI state machine: FMI 2.0 and 3.0 co-simulation (PH_StepComplete is FMI
 * 3.0's Step Mode, PH_StepFailed its StepDiscarded) and Model Exchange (event and
 * continuous-time mode). */
typedef enum Phase {
    PH_StartAndEnd = 1 << 0,
    PH_Instantiated = 1 << 1,
    PH_InitializationMode = 1 << 2,
    PH_StepComplete = 1 << 3,
    PH_StepFailed = 1 << 4,
    PH_Terminated = 1 << 5,
    PH_Error = 1 << 6,
    PH_Fatal = 1 << 7,
    PH_EventMode = 1 << 8,
    PH_ContinuousTimeMode = 1 << 9
} Phase;

/* The operations of the state machine table (CORE_ALLOWED); each glue function names the one
 * it performs. */
typedef enum CoreOp {
    OP_SetDebugLogging,
    OP_SetupExperiment,
    OP_EnterInitializationMode,
    OP_ExitInitializationMode,
    OP_Terminate,
    OP_Reset,
    OP_Get,
    OP_Set,
    OP_GetFMUState,
    OP_SetFMUState,
    OP_FreeFMUState,
    OP_SerializedFMUStateSize,
    OP_SerializeFMUState,
    OP_DeserializeFMUState,
    OP_GetDirectionalDerivative,
    OP_SetInputDerivatives,
    OP_GetOutputDerivatives,
    OP_DoStep,
    OP_CancelStep,
    OP_GetStatus,
    /* Model Exchange */
    OP_EnterEventMode,
    OP_NewDiscreteStates,        /* fmi2NewDiscreteStates, fmi3UpdateDiscreteStates */
    OP_EnterContinuousTimeMode,
    OP_CompletedIntegratorStep,
    OP_SetTime,
    OP_SetContinuousStates,
    OP_GetDerivatives,           /* also event indicators and continuous states */
    OP_GetNominals,
    N_CORE_OPS
} CoreOp;

/* Phases in which each operation is allowed (a bit mask of Phase). */
extern const unsigned int CORE_ALLOWED[N_CORE_OPS];

/* Log categories, in the order of modelDescription's LogCategories. */
enum { LOG_EVENTS, LOG_WARNING, LOG_ERROR, LOG_CALLS, N_LOG_CATEGORIES };
extern const char *const LOG_CATEGORY_NAMES[N_LOG_CATEGORIES];
extern const char *const LOG_CATEGORY_DESCRIPTIONS[N_LOG_CATEGORIES];

typedef struct Instance Instance;

/* What the glue gives the core: where messages go, and memory for FMU states. */
typedef struct CoreCallbacks {
    void (*log)(Instance *inst, CoreStatus status, const char *category, const char *message);
    void *(*alloc)(Instance *inst, size_t size); /* zeroed memory, NULL if none */
    void (*free)(Instance *inst, void *p);
} CoreCallbacks;

struct Instance {
    const char *instance_name;       /* owned by the glue */
    char guid[40];                   /* core_guid() */
    uint64_t snapshot_tag;           /* marks this FMU's serialized snapshots */
    struct SnapshotNode *snapshots;  /* the live FMU states of this instance, a list */
    CoreCallbacks cb;
    int logging_on_at_instantiate;
    int logging_on;
    unsigned int log_mask;           /* bit per log category; errors and warnings always pass */
    Phase phase;
    double time;
    double start_time;
    double stop_time;
    int stop_time_defined;
    int outputs_stale;               /* a parameter or input changed in initialization mode; in
                                        Model Exchange also the time or the states */
    int model_exchange;              /* instantiated for Model Exchange, else co-simulation */
    int fmi_version;                 /* 2 or 3: the glue's, for phase names in messages */
    Vars v;
    ModelState s;
};

#if defined(__MINGW32__)
/* mingw's "printf" is msvcrt's (no %zu); the build selects its C99 printf with
 * __USE_MINGW_ANSI_STDIO (CMakeLists.txt), which gnu_printf describes */
#define VSPHS_PRINTF(f, a) __attribute__((format(gnu_printf, f, a)))
#elif defined(__GNUC__)
#define VSPHS_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define VSPHS_PRINTF(f, a)
#endif

/* ---- life cycle ---- */

/* The GUID (FMI 3.0: instantiation token), a hash of MODEL_IDENTIFIER, the FMI version (3.0
 * only, so that FMI 2.0 GUIDs stay as they were) and the variable table: {xxxxxxxx-...}. */
void core_guid(char out[39]);

/* Fills a zeroed instance (logging per loggingOn) and moves it to Instantiated. */
void core_instance_init(Instance *inst, const char *instance_name, const CoreCallbacks *cb,
                        int logging_on);
/* The same for Model Exchange (models with MODEL_HAS_ME only) or co-simulation, with the glue's
 * FMI version for its messages. */
void core_instance_init_for(Instance *inst, const char *instance_name, const CoreCallbacks *cb,
                            int logging_on, int model_exchange, int fmi_version);
void core_reset(Instance *inst);

/* ---- the state machine and messages ---- */

/* 1 if inst is in a phase allowed for op; else logs "Illegal call sequence" (the instance
 * stays as it was) and returns 0. */
int core_allowed(Instance *inst, const char *fn, CoreOp op);
const char *core_phase_name(Phase p);

void core_log(Instance *inst, int category, const char *fmt, ...) VSPHS_PRINTF(3, 4);
/* Moves the instance to the Error phase; returns CORE_ERROR. */
CoreStatus core_to_error(Instance *inst);
/* Logs the message as an error and moves to the Error phase; returns CORE_ERROR. */
CoreStatus core_refuse(Instance *inst, const char *fmt, ...) VSPHS_PRINTF(2, 3);

CoreStatus core_set_debug_logging(Instance *inst, const char *fn, int logging_on, size_t n,
                                  const char *const categories[]);
CoreStatus core_setup_experiment(Instance *inst, const char *fn, double start_time,
                                 int stop_time_defined, double stop_time);
CoreStatus core_enter_initialization(Instance *inst);
CoreStatus core_exit_initialization(Instance *inst);

/* ---- values ---- */

/* How a glue's array holds values: double, int (fmi2Integer, fmi2Boolean, fmi3Int32), a
 * one-byte bool (fmi3Boolean) or int64_t (fmi3Int64, FMI 3.0's enumerations). */
typedef enum CoreArray { ARRAY_DOUBLE, ARRAY_INT, ARRAY_BOOL8, ARRAY_INT64 } CoreArray;

/* Gets/sets n variables of FMI type `type` (VT_Real, VT_Integer (also Enumerations) or
 * VT_Boolean); every reference and value is checked before anything is read or written. */
CoreStatus core_get(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                    VarType type, CoreArray kind, void *values);
CoreStatus core_set(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                    VarType type, CoreArray kind, const void *values);

/* ---- stepping ---- */

/* Steps from t = currentCommunicationPoint by h.  On failure every output keeps its value of
 * the last successful communication point.  CORE_DISCARD is never returned. */
CoreStatus core_do_step(Instance *inst, const char *fn, double t, double h);

/* ---- FMU states ---- */

/* An FMU state is this instance's: the pointer is looked up among the instance's live states
 * (compared, never dereferenced), so a freed, foreign or garbage pointer is refused without
 * reading what it points to. */
CoreStatus core_get_fmu_state(Instance *inst, const char *fn, void **state);
CoreStatus core_set_fmu_state(Instance *inst, const char *fn, const void *state);
CoreStatus core_free_fmu_state(Instance *inst, const char *fn, void **state);
/* Frees every FMU state the importer has not freed (at fmi2FreeInstance). */
void core_free_all_fmu_states(Instance *inst);
size_t core_serialized_size(void);
CoreStatus core_serialize(Instance *inst, const char *fn, const void *state, unsigned char *out,
                          size_t size);
CoreStatus core_deserialize(Instance *inst, const char *fn, const unsigned char *in, size_t size,
                            void **state);

/* ---- Model Exchange (models with MODEL_HAS_ME; the glue checks the phase first) ---- */

/* Event mode: model_me_event; *next (or INFINITY) the next time event. */
CoreStatus core_new_discrete_states(Instance *inst, const char *fn, double *next);
CoreStatus core_set_time(Instance *inst, const char *fn, double t);
CoreStatus core_set_states(Instance *inst, const char *fn, const double x[], size_t n);
/* what: 0 derivatives, 1 event indicators, 2 continuous states, 3 nominals */
CoreStatus core_get_me(Instance *inst, const char *fn, int what, double out[], size_t n);
size_t core_n_states(void);
size_t core_n_event_indicators(void);

/* CRC-32C (Castagnoli) of n bytes, continuing from crc (0 to start). */
uint32_t core_crc32c(uint32_t crc, const unsigned char *p, size_t n);

#endif
