#include "observers.h"

#include <math.h>

void obs_rhs(const ObsModel *m, const double x[OBS_MAX], double f[OBS_MAX]) {
    const NominalModel *nom = m->nom;
    const double w1 = m->w1, w1_2 = w1 * w1;
    const double e_o = m->y - x[0];
    f[0] = x[1] + 4.0 * w1 * e_o;
    f[1] = x[2] + nominal_f2(nom, x[1]) + 6.0 * w1_2 * e_o;
    f[2] = nominal_g3(nom, m->y) * m->u + nominal_f3(nom, m->y, x[1], x[2]) + x[3]
           + 4.0 * w1_2 * w1 * e_o;
    f[3] = w1_2 * w1_2 * e_o;
    if (m->n == 6) {
        const double r = x[1] - x[4];
        f[4] = x[2] + nominal_f2(nom, x[1]) + x[5] + 2.0 * m->w2 * r;
        f[5] = m->w2 * m->w2 * r;
    }
}

void obs_jacobian(const ObsModel *m, const double x[OBS_MAX], double jac[OBS_MAX][OBS_MAX]) {
    for (int i = 0; i < OBS_MAX; i++)
        for (int j = 0; j < OBS_MAX; j++) jac[i][j] = 0.0;
    const double w1 = m->w1, w1_2 = w1 * w1;
    const double G = nominal_G(m->nom, m->y);
    const double df2 = nominal_df2(m->nom, x[1]);
    jac[0][0] = -4.0 * w1;
    jac[0][1] = 1.0;
    jac[1][0] = -6.0 * w1_2;
    jac[1][1] = df2;
    jac[1][2] = 1.0;
    jac[2][0] = -4.0 * w1_2 * w1;
    jac[2][1] = -G * m->nom->D_A2_J;
    jac[2][2] = -G * m->nom->C_t;
    jac[2][3] = 1.0;
    jac[3][0] = -w1_2 * w1_2;
    if (m->n == 6) {
        const double w2 = m->w2;
        jac[4][1] = df2 + 2.0 * w2;
        jac[4][2] = 1.0;
        jac[4][4] = -2.0 * w2;
        jac[4][5] = 1.0;
        jac[5][1] = w2 * w2;
        jac[5][4] = -w2 * w2;
    }
}

/* LU factorization with partial pivoting of the n x n matrix a, in place (whole rows swapped,
 * as LAPACK's getrf); 1 if singular. */
static int lu_factor(double a[OBS_MAX][OBS_MAX], int n, int piv[OBS_MAX]) {
    for (int k = 0; k < n; k++) {
        int p = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(a[i][k]) > fabs(a[p][k])) p = i;
        if (!(fabs(a[p][k]) > 0.0)) return 1;
        piv[k] = p;
        if (p != k)
            for (int j = 0; j < n; j++) {
                const double t = a[k][j];
                a[k][j] = a[p][j];
                a[p][j] = t;
            }
        for (int i = k + 1; i < n; i++) {
            a[i][k] /= a[k][k];
            for (int j = k + 1; j < n; j++) a[i][j] -= a[i][k] * a[k][j];
        }
    }
    return 0;
}

/* b = a^-1 * b with the factors of lu_factor. */
static void lu_solve(double a[OBS_MAX][OBS_MAX], int n, const int piv[OBS_MAX],
                     double b[OBS_MAX]) {
    for (int k = 0; k < n; k++) { /* the row swaps, in the order lu_factor made them */
        const double t = b[k];
        b[k] = b[piv[k]];
        b[piv[k]] = t;
    }
    for (int k = 0; k < n; k++)
        for (int i = k + 1; i < n; i++) b[i] -= a[i][k] * b[k];
    for (int k = n - 1; k >= 0; k--) {
        double s = b[k];
        for (int j = k + 1; j < n; j++) s -= a[k][j] * b[j];
        b[k] = s / a[k][k];
    }
}

int obs_advance_ros2(Eso *eso, Dob *dob, const ObsModel *m, double h) {
    const double gamma = 1.0 + 1.0 / sqrt(2.0);
    const int n = m->n;
    double x[OBS_MAX] = {eso->x1h, eso->x2h, eso->x3h, eso->xe1h, dob->z2, dob->xe2h};
    double w[OBS_MAX][OBS_MAX], k1[OBS_MAX], k2[OBS_MAX], x1[OBS_MAX];
    int piv[OBS_MAX] = {0};
    obs_jacobian(m, x, w);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) w[i][j] = (i == j ? 1.0 : 0.0) - gamma * h * w[i][j];
    if (lu_factor(w, n, piv)) return 1;
    obs_rhs(m, x, k1);
    lu_solve(w, n, piv, k1);
    for (int i = 0; i < OBS_MAX; i++) x1[i] = i < n ? x[i] + h * k1[i] : x[i];
    obs_rhs(m, x1, k2);
    for (int i = 0; i < n; i++) k2[i] -= 2.0 * k1[i];
    lu_solve(w, n, piv, k2);
    for (int i = 0; i < n; i++) x[i] += 0.5 * h * (3.0 * k1[i] + k2[i]);
    eso->x1h = x[0];
    eso->x2h = x[1];
    eso->x3h = x[2];
    eso->xe1h = x[3];
    if (n == 6) {
        dob->z2 = x[4];
        dob->xe2h = x[5];
    }
    return 0;
}
