#include "eso.h"

#include <math.h>

void eso_advance(Eso *o, const NominalModel *m, double w1, double Ts, double y, double u) {
    const double e_o = y - o->x1h;
    const double w1_2 = w1 * w1;
    const double dx1h = o->x2h + 4.0 * w1 * e_o;
    const double dx2h = o->x3h + nominal_f2(m, o->x2h) + 6.0 * w1_2 * e_o;
    const double dx3h = nominal_g3(m, y) * u + nominal_f3(m, y, o->x2h, o->x3h) + o->xe1h
                        + 4.0 * w1_2 * w1 * e_o;
    const double dxe1h = w1_2 * w1_2 * e_o;
    o->x1h += Ts * dx1h;
    o->x2h += Ts * dx2h;
    o->x3h += Ts * dx3h;
    o->xe1h += Ts * dxe1h;
}

void eso_jacobian(const Eso *o, const NominalModel *m, double w1, double y, double jac[4][4]) {
    const double w1_2 = w1 * w1;
    const double G = nominal_G(m, y);
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) jac[i][j] = 0.0;
    jac[0][0] = -4.0 * w1;
    jac[0][1] = 1.0;
    jac[1][0] = -6.0 * w1_2;
    jac[1][1] = nominal_df2(m, o->x2h);
    jac[1][2] = 1.0;
    jac[2][0] = -4.0 * w1_2 * w1;
    jac[2][1] = -G * m->D_A2_J;
    jac[2][2] = -G * m->C_t;
    jac[2][3] = 1.0;
    jac[3][0] = -w1_2 * w1_2;
}

/* Solves a*x = b in place (b becomes x) by Gaussian elimination with partial pivoting; 1 if a
 * is singular.  a = I - h*J with J Hurwitz has eigenvalues 1 - h*lambda, |.| > 1: never. */
static int solve4(double a[4][4], double b[4]) {
    for (int k = 0; k < 4; k++) {
        int p = k;
        for (int i = k + 1; i < 4; i++)
            if (fabs(a[i][k]) > fabs(a[p][k])) p = i;
        if (!(fabs(a[p][k]) > 0.0)) return 1;
        if (p != k) {
            for (int j = 0; j < 4; j++) {
                double t = a[k][j];
                a[k][j] = a[p][j];
                a[p][j] = t;
            }
            double t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
        for (int i = k + 1; i < 4; i++) {
            double l = a[i][k] / a[k][k];
            for (int j = k; j < 4; j++) a[i][j] -= l * a[k][j];
            b[i] -= l * b[k];
        }
    }
    for (int k = 3; k >= 0; k--) {
        double s = b[k];
        for (int j = k + 1; j < 4; j++) s -= a[k][j] * b[j];
        b[k] = s / a[k][k];
    }
    return 0;
}

int eso_advance_implicit(Eso *o, const NominalModel *m, double w1, double h, double y, double u,
                         double dx[4]) {
    const double e_o = y - o->x1h;
    const double w1_2 = w1 * w1;
    double jac[4][4], a[4][4];
    dx[0] = h * (o->x2h + 4.0 * w1 * e_o);
    dx[1] = h * (o->x3h + nominal_f2(m, o->x2h) + 6.0 * w1_2 * e_o);
    dx[2] = h * (nominal_g3(m, y) * u + nominal_f3(m, y, o->x2h, o->x3h) + o->xe1h
                 + 4.0 * w1_2 * w1 * e_o);
    dx[3] = h * (w1_2 * w1_2 * e_o);
    eso_jacobian(o, m, w1, y, jac);
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) a[i][j] = (i == j ? 1.0 : 0.0) - h * jac[i][j];
    if (solve4(a, dx)) return 1;
    o->x1h += dx[0];
    o->x2h += dx[1];
    o->x3h += dx[2];
    o->xe1h += dx[3];
    return 0;
}
