/* The controller's one-sample update as a map, for tests/fmu/test_discretization.py and
 * tests/fmu/test_observer_oracle.py: one call of controller_sample from a given state, with y, the
 * reference and u_prev given; every parameter not passed at its default (variables.def).  Built
 * as a shared library with the controller's own sources, so the tests check the real code.
 *
 * sample_map: mode 1 (DESO) or 2 (SESO), state x = (x1h, x2h, x3h, xe1h, z2, xe2h, a1f, a2f);
 * out receives the same eight after the sample and out[8] the clipped command u. */
#include "controller.h"

int sample_map(int mode, int discretization, int substeps, double tau1, double tau2, double v_s,
               const double x[8], double y, double x1d, double dx1d, double u_prev,
               double out[9]) {
    Vars v;
    vars_set_defaults(&v);
    v.mode = mode;
    v.discretization = discretization;
    v.observer_substeps = substeps;
    v.tau1 = tau1;
    v.tau2 = tau2;
    v.v_s = v_s;
    ControllerState s;
    controller_reset(&s);
    s.eso = (Eso){x[0], x[1], x[2], x[3]};
    s.dob = (Dob){x[4], x[5]};
    s.dsc = (Dsc){x[6], x[7]};
    s.n_samples = 1;
    s.u_prev = u_prev;
    char msg[256];
    int st = (int)controller_sample(&s, &v, y, x1d, dx1d, msg, sizeof msg);
    out[0] = s.eso.x1h;
    out[1] = s.eso.x2h;
    out[2] = s.eso.x3h;
    out[3] = s.eso.xe1h;
    out[4] = s.dob.z2;
    out[5] = s.dob.xe2h;
    out[6] = s.dsc.a1f;
    out[7] = s.dsc.a2f;
    out[8] = s.out.pump_speed_cmd;
    return st;
}

/* The observer states only (DESO), at sample time Ts and bandwidths omega1 = omega2 = omega,
 * y = x1d, dx1d = 0, the filters at 0 with tau1 = 2*Ts and tau2 = Ts (they do not feed back
 * into the observers). */
int observer_map(int discretization, int substeps, double v_s, double omega, double Ts,
                 const double x[6], double y, double u, double out[6]) {
    Vars v;
    vars_set_defaults(&v);
    v.mode = ControllerMode_DESO_OFRBC;
    v.discretization = discretization;
    v.observer_substeps = substeps;
    v.v_s = v_s;
    v.omega1 = v.omega2 = omega;
    v.Ts = Ts;
    v.tau1 = 2.0 * Ts;
    v.tau2 = Ts;
    ControllerState s;
    controller_reset(&s);
    s.eso = (Eso){x[0], x[1], x[2], x[3]};
    s.dob = (Dob){x[4], x[5]};
    s.n_samples = 1;
    s.u_prev = u;
    char msg[256];
    int st = (int)controller_sample(&s, &v, y, y, 0.0, msg, sizeof msg);
    out[0] = s.eso.x1h;
    out[1] = s.eso.x2h;
    out[2] = s.eso.x3h;
    out[3] = s.eso.xe1h;
    out[4] = s.dob.z2;
    out[5] = s.dob.xe2h;
    return st;
}
