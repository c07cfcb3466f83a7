/* Extended state observer, docs/controller.md (paper eq. 10), bandwidth w1, with e_o = y - x1h:
 *
 *   dx1h  = x2h + 4*w1*e_o
 *   dx2h  = x3h + f2(x2h) + 6*w1^2*e_o
 *   dx3h  = g3(y)*u + f3(y, x2h, x3h) + xe1h + 4*w1^3*e_o
 *   dxe1h = w1^4*e_o
 *
 * with y and u held over the step, advanced by one forward-Euler step (eso_advance, docs/controller.md) or
 * one linearly implicit Euler step (eso_advance_implicit). */
#ifndef VSPHS_ESO_H
#define VSPHS_ESO_H

#include "nominal.h"

typedef struct Eso {
    double x1h;   /* [rad] */
    double x2h;   /* [rad/s] */
    double x3h;   /* [rad/s^2] */
    double xe1h;  /* [rad/s^3] */
} Eso;

/* Forward-Euler of the linear error dynamics has eigenvalues 1 - w1*Ts (characteristic
 * polynomial (s + w1)^4), so it is stable only for w1*Ts < 2. */
#define ESO_EULER_W_TS_MAX 2.0

/* x += Ts*f(x): docs/controller.md's step. */
void eso_advance(Eso *o, const NominalModel *m, double w1, double Ts, double y, double u);

/* jac = df/dx of the right-hand side above at o (x = x1h, x2h, x3h, xe1h), y and u held:
 * analytic, with the friction slope f2'(x2h) = -B/J - (A_f/J)*(1 - tanh^2(x2h/v_s))/v_s. */
void eso_jacobian(const Eso *o, const NominalModel *m, double w1, double y, double jac[4][4]);

/* The linearly implicit (Rosenbrock-Euler) step x += dx, (I - h*J(x))*dx = h*f(x): exact in its
 * stability for the linearized error dynamics, whose eigenvalues lambda map to
 * 1/(1 - h*lambda), inside the unit circle for every Re(lambda) < 0 and every h > 0 (A- and
 * L-stable), however steep the friction.  dx receives the increments (the disturbance
 * observer's implicit step needs those of x2h and x3h).  1 if I - h*J is singular (o unchanged). */
int eso_advance_implicit(Eso *o, const NominalModel *m, double w1, double h, double y, double u,
                         double dx[4]);

#endif
