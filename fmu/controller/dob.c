#include "dob.h"

void dob_advance(Dob *d, const NominalModel *m, double w2, double Ts, double x2h, double x3h) {
    const double dz2 = x3h + nominal_f2(m, x2h) + d->xe2h + 2.0 * w2 * (x2h - d->z2);
    const double dxe2h = w2 * w2 * (x2h - d->z2);
    d->z2 += Ts * dz2;
    d->xe2h += Ts * dxe2h;
}

/* The DOB's own Jacobian is Jdd = [[-2*w2, 1], [-w2^2, 0]] and its coupling to the ESO
 * Jde = [[f2'(x2h) + 2*w2, 1], [w2^2, 0]] (columns x2h, x3h); the joint ESO + DOB Jacobian is
 * block lower triangular, so the joint linearly implicit step is the ESO's followed by
 * (I - h*Jdd)*dd = h*f + h*Jde*(dx2h, dx3h).  det(I - h*Jdd) = (1 + w2*h)^2 > 0. */
void dob_advance_implicit(Dob *d, const NominalModel *m, double w2, double h, double x2h,
                          double x3h, double dx2h, double dx3h) {
    const double r = x2h - d->z2;
    const double b0 = h * (x3h + nominal_f2(m, x2h) + d->xe2h + 2.0 * w2 * r)
                      + h * ((nominal_df2(m, x2h) + 2.0 * w2) * dx2h + dx3h);
    const double b1 = h * w2 * w2 * (r + dx2h);
    /* [[1 + 2*w2*h, -h], [w2^2*h, 1]] * (dz2, dxe2h) = (b0, b1), by Cramer's rule */
    const double det = (1.0 + w2 * h) * (1.0 + w2 * h);
    const double dz2 = (b0 + h * b1) / det;
    const double dxe2h = ((1.0 + 2.0 * w2 * h) * b1 - w2 * w2 * h * b0) / det;
    d->z2 += dz2;
    d->xe2h += dxe2h;
}
