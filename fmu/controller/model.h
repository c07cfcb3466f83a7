#ifndef VSPHS_CONTROLLER_MODEL_H
#define VSPHS_CONTROLLER_MODEL_H

#include "controller.h"

#define MODEL_IDENTIFIER "vsphs_controller"
#define MODEL_NAME_DESCRIPTION "DESO-OFRBC, SESO-OFRBC and VF-PID pump speed controllers of Nguyen & Ahn 2023, sampled with period Ts"
#define MODEL_STATE_VERSION 3
#define MODEL_DEFAULT_STOP_TIME 40.0
#define MODEL_DEFAULT_STEP_SIZE 1e-3

/* Samples are counted from the start time t0: sample n falls when the time elapsed since t0
 * reaches n*Ts.  The elapsed time is the exact sum of the communication steps (a double-double
 * elapsed_hi + elapsed_lo), not t - t0: a master's t (t += h accumulated, or t0 + k*h) carries
 * its own rounding, which grows with |t| (18 ms after 1e9 steps t += 1e-3), while the sum of
 * its steps is what it asked for. */
typedef struct ModelState {
    ControllerState c;
    double t0;                     /* start time [s] */
    double elapsed_hi, elapsed_lo; /* time elapsed since t0 [s], hi + lo exactly */
} ModelState;

/* One controller call (fmi2DoStep) may run at most this many observer sub-steps (samples
 * times observer_substeps; a VF-PID sample counts as one).  The costliest unit is a whole
 * DESO-OFRBC sample with the linearly implicit observers and one sub-step, about 0.2 us of CPU
 * time on the reference machine (bench/controller_bound.py prints each mode and
 * discretization), so a call takes at most about 0.4 s of CPU time there. */
#define CONTROLLER_MAX_WORK 2e6

/* At most 2^46 samples (2230 years at Ts = 1 ms, 2.2 years at Ts = 1 us): the counts and n*Ts
 * stay exact, the sample tolerance of 8 ulps of the elapsed time stays below Ts/64, and the
 * count follows from the elapsed time with a bounded correction. */
#define CONTROLLER_MAX_SAMPLES 70368744177664.0

#endif
