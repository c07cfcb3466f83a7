#ifndef VSPHS_CONTROLLER_MODEL_H
#define VSPHS_CONTROLLER_MODEL_H

#include "controller.h"

#define MODEL_IDENTIFIER "vsphs_controller"
#define MODEL_NAME_DESCRIPTION "DESO-OFRBC, SESO-OFRBC and VF-PID pump speed controllers of Nguyen & Ahn 2023, sampled with period Ts"
#define MODEL_STATE_VERSION 1
#define MODEL_DEFAULT_STOP_TIME 40.0
#define MODEL_DEFAULT_STEP_SIZE 1e-3

typedef struct ModelState {
    ControllerState c;
    double t0; /* time of the first sample; sample n falls at t0 + n*Ts */
} ModelState;

#endif
