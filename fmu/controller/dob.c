#include "dob.h"

void dob_advance(Dob *d, const NominalModel *nom, double w2, double Ts, double x2h, double x3h) {
    const double dz2 = x3h + nominal_f2(nom, x2h) + d->xe2h + 2.0 * w2 * (x2h - d->z2);
    const double dxe2h = w2 * w2 * (x2h - d->z2);
    d->z2 += Ts * dz2;
    d->xe2h += Ts * dxe2h;
}
