/* The FMI-free model API.  Each model (fmu/<model>/model.c) implements model_check, model_init
 * and model_step on its own Vars and ModelState (model.h), with no FMI type in sight; every
 * caller (the FMI 2.0 glue through fmu/common/core.c, an FMI 3.0 glue beside it, the native
 * benchmark wrappers in bench/native, the C tests in tests/c) goes through model_start and
 * model_advance, which add the checks generated from the variable table.
 *
 * Messages: each function writes what went wrong, or the warning, into msg (len bytes) as
 * "<what>: expected <what>" and returns MODEL_WARNING or MODEL_ERROR; msg is "" on MODEL_OK. */
#ifndef VSPHS_MODEL_API_H
#define VSPHS_MODEL_API_H

#include <stddef.h>

#include "checks.h"
#include "vartable.h"
#include "model.h"

typedef enum ModelStatus { MODEL_OK = 0, MODEL_WARNING, MODEL_ERROR } ModelStatus;

/* ---- implemented by each model (model.c) ---- */

/* The rules between parameters (each parameter's own range is the table's): 0 if they hold,
 * else 1 with msg. */
int model_check(const Vars *v, char *msg, size_t len);

/* Sets s from the parameters and inputs in v at the start time t0 and computes the outputs in
 * v.  The parameters have been checked. */
ModelStatus model_init(ModelState *s, Vars *v, double t0, char *msg, size_t len);

/* Advances s from t by h > 0, ending exactly at t + h, with the inputs in v held, and sets the
 * outputs in v.  Must not allocate.  On MODEL_ERROR s and v may be partly advanced: the caller
 * keeps copies (fmu/common/core.c restores the last communication point). */
ModelStatus model_step(ModelState *s, Vars *v, double t, double h, char *msg, size_t len);

/* Every field of ModelState with what a computed value of it satisfies (finite, in range,
 * whole; checks.h), one line per field: the core checks a restored state against it before
 * model_check_state. */
extern const StateField MODEL_STATE_FIELDS[];
extern const size_t MODEL_N_STATE_FIELDS;

/* The rules between the fields of a model state s restored from an FMU state
 * (fmi2SetFMUstate, fmi2DeSerializeFMUstate), its variables v, its `time` and the instance's
 * start_time, each field having passed MODEL_STATE_FIELDS: 0 if they hold as in a computed state
 * (consistent with the time and with v), else 1 with msg.  A CRC detects damage, not intent:
 * these checks stand between a forged state and model_step. */
int model_check_state(const ModelState *s, const Vars *v, double time, double start_time,
                      char *msg, size_t len);

#if defined(MODEL_HAS_ME) && MODEL_HAS_ME
/* ---- Model Exchange, for models whose model.h defines MODEL_HAS_ME 1 (structure in me.def,
 * fmu/common/me_table.h): the host integrates the continuous states itself ---- */
#include "me_table.h"

/* The continuous states, in me.def's order, from s / into s. */
void model_me_get_states(const ModelState *s, double x[]);
void model_me_set_states(ModelState *s, const double x[]);

/* Sets the outputs, the derivative variables and the event-indicator variables of v from the
 * time t, the states in s, the inputs and the parameters. */
ModelStatus model_me_evaluate(const ModelState *s, Vars *v, double t, char *msg, size_t len);

/* Handles an event at t (the initial one, a state event, a time event, a step event) and
 * returns in *next_event_time the next time event after t, or INFINITY. */
ModelStatus model_me_event(ModelState *s, Vars *v, double t, double *next_event_time, char *msg,
                           size_t len);
#endif

/* ---- fmu/common/model_api.c ---- */

/* Every parameter against its declared range (vars_check_range), then model_check. */
int model_validate(const Vars *v, char *msg, size_t len);

/* model_validate, then model_init. */
ModelStatus model_start(ModelState *s, Vars *v, double t0, char *msg, size_t len);

/* Every input against its declared range, then model_step. */
ModelStatus model_advance(ModelState *s, Vars *v, double t, double h, char *msg, size_t len);

#endif
