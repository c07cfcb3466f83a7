#ifndef VSPHS_PLANT_MODEL_H
#define VSPHS_PLANT_MODEL_H

#include "encoder.h"
#include "hydraulics.h"

#define MODEL_IDENTIFIER "vsphs_plant"
#define MODEL_NAME_DESCRIPTION "Variable-speed pump-controlled hydraulic rotary actuator with gravitational load (Nguyen & Ahn 2023)"
/* Model Exchange beside co-simulation, structure in me.def */
#define MODEL_HAS_ME 1
#define MODEL_STATE_VERSION 4
#define MODEL_DEFAULT_STOP_TIME 40.0
#define MODEL_DEFAULT_STEP_SIZE 1e-3

typedef struct ModelState {
    double x[PLANT_NX];
    PlantIntegrator integ;
    int clipping; /* the command exceeded w_max in the last step (warned once per episode) */
    double t0;    /* start time [s]: the encoder noise grid counts from it */
} ModelState;

#endif
