/* The FMI 2.0 co-simulation core shared by every FMU of the project.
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

#include "fmi2Functions.h"
#include "vartable.h"
#include "model.h"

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
    ST_Fatal = 1 << 7
} FmuState;

typedef struct ModelInstance {
    char *instance_name;
    char guid[40];         /* core_guid(), computed once at fmi2Instantiate */
    unsigned long long state_tag; /* marks this FMU's FMU states (fmi2_core.c) */
    fmi2CallbackFunctions cb;
    fmi2Boolean logging_on_at_instantiate;
    fmi2Boolean logging_on;
    unsigned int log_mask; /* bit per LogCategory; LOG_ERROR and LOG_WARNING always pass */
    FmuState state;
    double time;
    double start_time;
    double stop_time;
    int stop_time_defined;
    int outputs_stale; /* a parameter or input changed in initialization mode */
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

/* The GUID, a hash of MODEL_IDENTIFIER and the variable table: {xxxxxxxx-xxxx-...}. */
void core_guid(char out[39]);

#endif
