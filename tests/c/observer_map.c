/* The controller's observer update as a map, for tests/fmu/test_discretization.py: one sample of
 * controller_sample (DESO, mode 1) from a given observer state (x1h, x2h, x3h, xe1h, z2, xe2h)
 * with y and u_prev given; everything else at its default (variables.def) unless set.  Built
 * as a shared library with the controller's own sources, so the test linearizes the real code. */
#include "controller.h"

int observer_map(int discretization, int substeps, double v_s, double omega, double Ts,
                 const double x[6], double y, double u, double out[6]) {
    Vars v;
    vars_set_defaults(&v);
    v.mode = 1;
    v.discretization = discretization;
    v.observer_substeps = substeps;
    v.v_s = v_s;
    v.omega1 = v.omega2 = omega;
    v.Ts = v.tau1 = v.tau2 = Ts;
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
