/* The FMI core shared by every FMU of the project: FMI 2.0 (fmi2_core.c) or, built with
 * VSPHS_FMI_VERSION=3, FMI 3.0 (fmi3_core.c); co-simulation and, for models with
 * MODEL_HAS_ME and an me.def, Model Exchange.
 *
 * A model provides, besides its variables.def:
 *   model.h   MODEL_IDENTIFIER, MODEL_NAME_DESCRIPTION, MODEL_STATE_VERSION, the defaults of
 *             DefaultExperiment, and `typedef struct ModelState {...} ModelState;` holding its
 *             internal state as plain numbers only (it is serialized byte for byte).
 *   model.c   the hooks below.
 * The core owns the FMI plumbing: state machine, logging, get/set dispatch over the variable
 * table, time keeping and FMU state get/set/serialize. */
#ifndef VSPHS_CORE_H
#define VSPHS_CORE_H

#ifndef VSPHS_FMI_VERSION
#define VSPHS_FMI_VERSION 2
#endif
#if VSPHS_FMI_VERSION == 3
#include "fmi3Functions.h"
/* the model hooks below report an fmi2Status in both builds (the FMI 3.0 glue maps it to the
 * fmi3Status of the same name and value) */
#include "fmi2FunctionTypes.h"
#else
#include "fmi2Functions.h"
#endif
#include "vartable.h"
#include "model.h"

/* a model whose model.h defines MODEL_HAS_ME 1 carries Model Exchange beside co-simulation,
 * with the structure of its me.def */
#ifndef MODEL_HAS_ME
#define MODEL_HAS_ME 0
#endif
#if MODEL_HAS_ME
#include "me_table.h"
#endif

#ifndef VSPHS_VERSION
#define VSPHS_VERSION "0.1.0"
#endif

typedef enum {
    ST_StartAndEnd = 1 << 0,
    ST_Instantiated = 1 << 1,
    ST_InitializationMode = 1 << 2,
    ST_StepComplete = 1 << 3,
    ST_StepFailed = 1 << 4,
    ST_Terminated = 1 << 5,
    ST_Error = 1 << 6,
    ST_Fatal = 1 << 7,
    ST_EventMode = 1 << 8,          /* Model Exchange (FMI 2.0 and 3.0) */
    ST_ContinuousTimeMode = 1 << 9  /* Model Exchange (FMI 2.0 and 3.0) */
} FmuState;                         /* ST_StepComplete is FMI 3.0's Step Mode */

typedef struct ModelInstance {
    char *instance_name;
    char guid[40];         /* core_guid(), computed once at fmi2Instantiate */
    unsigned long long state_tag; /* marks this FMU's FMU states (fmi2_core.c) */
#if VSPHS_FMI_VERSION == 3
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
#else
    fmi2CallbackFunctions cb;
#endif
    int model_exchange;    /* instantiated for Model Exchange, else co-simulation */
    int logging_on_at_instantiate;
    int logging_on;
    unsigned int log_mask; /* bit per LogCategory; LOG_ERROR and LOG_WARNING always pass */
    FmuState state;
    double time;
    double start_time;
    double stop_time;
    int stop_time_defined;
    int outputs_stale; /* a parameter or input changed in initialization mode; in Model
                          Exchange also the time or the continuous states */
    Vars v;
    ModelState s;
} ModelInstance;

/* Log categories, in the order of modelDescription's LogCategories. */
enum { LOG_EVENTS, LOG_WARNING, LOG_ERROR, LOG_CALLS, N_LOG_CATEGORIES };
extern const char *const LOG_CATEGORY_NAMES[N_LOG_CATEGORIES];
extern const char *const LOG_CATEGORY_DESCRIPTIONS[N_LOG_CATEGORIES];

#if defined(__MINGW32__)
/* mingw's "printf" is msvcrt's (no %zu); the build selects its C99 printf with
 * __USE_MINGW_ANSI_STDIO (CMakeLists.txt), which gnu_printf describes */
#define VSPHS_PRINTF(f, a) __attribute__((format(gnu_printf, f, a)))
#elif defined(__GNUC__)
#define VSPHS_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define VSPHS_PRINTF(f, a)
#endif

void core_log(ModelInstance *m, int category, const char *fmt, ...) VSPHS_PRINTF(3, 4);

/* ---- hooks implemented by each model (model.c) ---- */

/* Checks every parameter; logs (LOG_ERROR) what is wrong and returns fmi2Error, else fmi2OK.
 * Called at fmi2ExitInitializationMode and after any set of a tunable parameter in
 * StepComplete (a rejected value is rolled back by the core). */
fmi2Status model_check(ModelInstance *m);

/* Sets the internal state from the parameters and inputs at the start time and computes the
 * outputs.  Called with checked parameters at fmi2ExitInitializationMode, and in
 * initialization mode when outputs are read. */
fmi2Status model_initialize(ModelInstance *m);

/* Advances from m->time by h > 0, ending exactly at m->time + h, and updates the outputs.
 * Must not allocate.  The core sets m->time afterwards. */
fmi2Status model_do_step(ModelInstance *m, double h);

#if MODEL_HAS_ME
/* ---- Model Exchange hooks (models with MODEL_HAS_ME; the continuous states, their
 * derivative variables and the event indicators are listed in the model's me.def) ---- */

/* The continuous states, in me.def's order, from the model state / into it. */
void model_me_get_states(const ModelInstance *m, double x[]);
void model_me_set_states(ModelInstance *m, const double x[]);

/* Sets the outputs, the derivative variables and the event-indicator variables from m->time,
 * the continuous states, the inputs and the parameters. */
fmi2Status model_me_evaluate(ModelInstance *m);

/* Handles an event at m->time (state, time or step event; also the initial one) and returns
 * the time of the next time event after m->time, or INFINITY. */
fmi2Status model_me_event(ModelInstance *m, double *next_event_time);
#endif

/* The GUID (FMI 3.0: instantiation token), a hash of MODEL_IDENTIFIER, the FMI version (3.0
 * only, so that FMI 2.0 GUIDs stay as they were) and the variable table: {xxxxxxxx-xxxx-...}. */
void core_guid(char out[39]);

#endif
