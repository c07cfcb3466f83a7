#ifndef VSPHS_REFERENCE_MODEL_H
#define VSPHS_REFERENCE_MODEL_H

#define MODEL_IDENTIFIER "vsphs_reference"
#define MODEL_NAME_DESCRIPTION "Reference trajectory x1d(t) and its first two derivatives (SI)"
/* Model Exchange beside co-simulation, structure in me.def */
#define MODEL_HAS_ME 1
#define MODEL_STATE_VERSION 1
#define MODEL_DEFAULT_STOP_TIME 40.0
#define MODEL_DEFAULT_STEP_SIZE 1e-3

/* The trajectory is a function of time alone: no internal state. */
typedef struct ModelState {
    double unused;
} ModelState;

#endif
