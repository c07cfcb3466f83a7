/* The Model Exchange structure of a model, from its me.def:
 *
 *   STATE(state, derivative)            a continuous state: variable `state` (a Real of
 *                                       variables.def, whose nominal is the state's nominal)
 *                                       and its derivative variable (a Real local)
 *   EVENT_INDICATOR(name)               a Real local whose sign change is a state event
 *
 * The FMI glue reads the states and writes the derivatives through the model's hooks (core.h);
 * md_gen lists them in ModelStructure. */
#ifndef VSPHS_ME_TABLE_H
#define VSPHS_ME_TABLE_H

#include "vartable.h"

enum {
#define STATE(s, d) MS_##s,
#define EVENT_INDICATOR(z)
#include "me.def"
#undef STATE
#undef EVENT_INDICATOR
    N_STATES
};

enum {
#define STATE(s, d)
#define EVENT_INDICATOR(z) EI_##z,
#include "me.def"
#undef STATE
#undef EVENT_INDICATOR
    N_EVENT_INDICATORS
};

typedef struct MeState {
    int state, derivative; /* positions in VAR_TABLE */
} MeState;

/* N_STATES entries (and a sentinel, so that a model without states compiles) */
extern const MeState ME_STATES[N_STATES + 1];
/* N_EVENT_INDICATORS positions in VAR_TABLE (and a sentinel) */
extern const int ME_EVENT_INDICATORS[N_EVENT_INDICATORS + 1];

#endif
