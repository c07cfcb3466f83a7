/* One sample of the controller FMU, docs/controller.md ("One sample, in this order"): mode 1
 * DESO-OFRBC (ESO + disturbance observer + DSC law), mode 2 SESO-OFRBC (the same with xe2h = 0),
 * mode 3 VF-PID.  Plain C, no FMI: the FMU glue copies Vars in and ControllerOutputs out. */
#ifndef VSPHS_CONTROLLER_H
#define VSPHS_CONTROLLER_H

#include <stddef.h>
#include <stdint.h>

#include "dob.h"
#include "dsc.h"
#include "eso.h"
#include "observers.h"
#include "pid.h"
#include "vartable.h"

/* Discretizations 3 and 4: A-stable observer steps and exact zero-order-hold filters. */
#define DISC_IS_STIFF(d) \
    ((d) == ObserverDiscretization_LINEARLY_IMPLICIT || (d) == ObserverDiscretization_ROSENBROCK2)

typedef enum ControllerStatus {
    CONTROLLER_OK = 0,
    CONTROLLER_BAD_INPUT,       /* an input outside its declared range, or mode not an item */
    CONTROLLER_OUTSIDE_TRAVEL,  /* a nominal chamber volume <= 0 at y: g3(y) undefined */
    CONTROLLER_DIVERGED         /* the command or an estimate came out non-finite */
} ControllerStatus;

/* The outputs of docs/interface.md, held until the next sample. */
typedef struct ControllerOutputs {
    double pump_speed_cmd;  /* clipped u [rad/s] */
    double x2_hat;          /* [rad/s] (0 in mode 3) */
    double x3_hat;          /* [rad/s^2] (0 in mode 3) */
    double xe1_hat;         /* [rad/s^3] (0 in mode 3) */
    double xe2_hat;         /* [rad/s^2] (0 in modes 2 and 3) */
    double e1;              /* y - x1d [rad] */
} ControllerOutputs;

/* Everything that evolves from sample to sample; plain numbers only, so that it can be
 * serialized with the FMU state.  The next sample is the first while n_samples == 0. */
typedef struct ControllerState {
    Eso eso;
    Dob dob;
    Dsc dsc;
    Pid pid;
    double u_prev;       /* clipped command of the previous sample [rad/s], 0 at first */
    double u_pending;    /* with command_delay = 1: the command to output at the next sample */
    uint64_t n_samples;  /* samples taken since controller_reset */
    ControllerOutputs out;
} ControllerState;

/* The automatic number of observer sub-steps (observer_substeps = 0) is capped here. */
#define CONTROLLER_AUTO_SUBSTEPS_MAX 1024

/* The observer sub-steps per sample: observer_substeps if > 0; automatic (0): 1 with
 * discretization 1, else the smallest power of two n with Ts/n*(nom_B + nom_A_f/v_s)/nom_J_A
 * <= 1 (the nominal friction's steepest mode resolved; 32 at the defaults), at most
 * CONTROLLER_AUTO_SUBSTEPS_MAX (docs/controller.md). */
int controller_substeps(const Vars *v);

/* Every state 0 (docs/controller.md: "Initial controller state"); the next sample is the first. */
void controller_reset(ControllerState *s);

/* The rules between parameters (each one's range: variables.def, vars_check_range): tau1,
 * tau2 >= Ts and forward-Euler stability of the observers at Ts/observer_substeps.  0 if they
 * hold, else 1 with msg = "<name> = <value>: expected <what>". */
int controller_check_params(const Vars *v, char *msg, size_t len);

/* One sample at measured angle y [rad], reference x1d [rad] and dx1d [rad/s].  On CONTROLLER_OK
 * s->out holds the new outputs; on any other status s is left unchanged and msg says why. */
ControllerStatus controller_sample(ControllerState *s, const Vars *v, double y, double x1d,
                                   double dx1d, char *msg, size_t len);

#endif
