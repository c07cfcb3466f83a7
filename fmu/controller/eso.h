/* Extended state observer, docs/controller.md (paper eq. 10), bandwidth w1, with e_o = y - x1h:
 *
 *   dx1h  = x2h + 4*w1*e_o
 *   dx2h  = x3h + f2(x2h) + 6*w1^2*e_o
 *   dx3h  = g3(y)*u + f3(y, x2h, x3h) + xe1h + 4*w1^3*e_o
 *   dxe1h = w1^4*e_o
 *
 * advanced by one forward-Euler step of length Ts. */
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

void eso_advance(Eso *o, const NominalModel *m, double w1, double Ts, double y, double u);

#endif
