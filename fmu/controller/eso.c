#include "eso.h"

void eso_advance(Eso *o, const NominalModel *nom, double w1, double Ts, double y, double u) {
    const double e_o = y - o->x1h;
    const double w1_2 = w1 * w1;
    const double dx1h = o->x2h + 4.0 * w1 * e_o;
    const double dx2h = o->x3h + nominal_f2(nom, o->x2h) + 6.0 * w1_2 * e_o;
    const double dx3h = nominal_g3(nom, y) * u + nominal_f3(nom, y, o->x2h, o->x3h) + o->xe1h
                        + 4.0 * w1_2 * w1 * e_o;
    const double dxe1h = w1_2 * w1_2 * e_o;
    o->x1h += Ts * dx1h;
    o->x2h += Ts * dx2h;
    o->x3h += Ts * dx3h;
    o->xe1h += Ts * dxe1h;
}
