#include "dsc.h"

#include <math.h>

#include "controller.h"

/* One step of a first-order filter tau*dxf = x - xf over Ts with x held: forward Euler (docs/controller.md,
 * discretizations 1 and 2) or exact for the zero-order-held input (3), which is stable for
 * every tau > 0 (the factor 1 - exp(-Ts/tau) lies in (0, 1)). */
static double filter_step(const Vars *v, double tau, double x, double xf, double dxf) {
    if (DISC_IS_STIFF(v->discretization)) return xf - expm1(-v->Ts / tau) * (x - xf);
    return xf + v->Ts * dxf;
}

double dsc_law(Dsc *f, const NominalModel *nom, const Vars *v, int first, double y, double x1d,
               double dx1d, const Eso *o, double xe2h) {
    const double e1 = y - x1d;
    const double a1 = dx1d - v->k1 * e1;
    if (first) f->a1f = a1;
    const double da1f = (a1 - f->a1f) / v->tau1;
    const double e2 = o->x2h - f->a1f;
    const double a2 = -nominal_f2(nom, o->x2h) - xe2h + da1f - v->k2 * e2 - e1;
    if (first) f->a2f = a2;
    const double da2f = (a2 - f->a2f) / v->tau2;
    const double e3 = o->x3h - f->a2f;
    const double u = (-nominal_f3(nom, y, o->x2h, o->x3h) - o->xe1h + da2f - v->k3 * e3 - e2)
                     / nominal_g3(nom, y);
    f->a1f = filter_step(v, v->tau1, a1, f->a1f, da1f);
    f->a2f = filter_step(v, v->tau2, a2, f->a2f, da2f);
    return u;
}
