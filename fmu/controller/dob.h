/* Mismatched disturbance observer, docs/controller.md (paper eq. 25), bandwidth w2:
 *
 *   dz2   = x3h + f2(x2h) + xe2h + 2*w2*(x2h - z2)
 *   dxe2h = w2^2*(x2h - z2)
 *
 * advanced by one forward-Euler step of length Ts (dob_advance, docs/controller.md; x2h, x3h are the ESO
 * estimates from before this sample's ESO update) or as part of the joint linearly implicit step
 * of ESO and DOB (dob_advance_implicit). */
#ifndef VSPHS_DOB_H
#define VSPHS_DOB_H

#include "nominal.h"

typedef struct Dob {
    double z2;    /* [rad/s] */
    double xe2h;  /* [rad/s^2] */
} Dob;

/* Forward-Euler of the linear error dynamics has eigenvalues 1 - w2*Ts (characteristic
 * polynomial (s + w2)^2), so it is stable only for w2*Ts < 2. */
#define DOB_EULER_W_TS_MAX 2.0

void dob_advance(Dob *d, const NominalModel *m, double w2, double Ts, double x2h, double x3h);

/* The DOB's part of the linearly implicit step of ESO + DOB over h: x2h, x3h the ESO estimates
 * before the step, dx2h, dx3h their increments from eso_advance_implicit. */
void dob_advance_implicit(Dob *d, const NominalModel *m, double w2, double h, double x2h,
                          double x3h, double dx2h, double dx3h);

#endif
