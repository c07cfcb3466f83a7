/* Dynamic-surface backstepping law, docs/controller.md (paper eqs. 33-50):
 *
 *   e1 = y - x1d
 *   a1 = dx1d - k1*e1                                tau1*da1f = a1 - a1f,  a1f(0) = a1(0)
 *   e2 = x2h - a1f
 *   a2 = -f2(x2h) - xe2h + da1f - k2*e2 - e1         tau2*da2f = a2 - a2f,  a2f(0) = a2(0)
 *   e3 = x3h - a2f
 *   u  = (-f3(y, x2h, x3h) - xe1h + da2f - k3*e3 - e2) / g3(y)
 *
 * then one step of the filters a1f, a2f by Ts: forward Euler (docs/controller.md) or, with discretization 3,
 * exact for the input held over the sample. */
#ifndef VSPHS_DSC_H
#define VSPHS_DSC_H

#include "eso.h"
#include "nominal.h"
#include "vartable.h"

typedef struct Dsc {
    double a1f;  /* [rad/s] */
    double a2f;  /* [rad/s^2] */
} Dsc;

/* The unclipped command u [rad/s] from the new ESO estimates o and xe2h (0 for SESO); uses
 * k1, k2, k3, tau1, tau2, Ts of v.  first != 0 at the first sample initializes the filters.
 * g3(y) must be defined (nominal_volumes_positive). */
double dsc_law(Dsc *f, const NominalModel *m, const Vars *v, int first, double y, double x1d,
               double dx1d, const Eso *o, double xe2h);

#endif
