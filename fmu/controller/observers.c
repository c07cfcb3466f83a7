#include "observers.h"

#include <math.h>

void obs_model_init(ObsModel *m, const NominalModel *nom, double w1, double w2, double y,
                    double u, int n) {
    const double w1_2 = w1 * w1;
    *m = (ObsModel){.nom = nom, .w1 = w1, .w2 = w2, .y = y, .u = u, .n = n};
    m->l1 = 4.0 * w1;
    m->l2 = 6.0 * w1_2;
    m->l3 = 4.0 * w1_2 * w1;
    m->l4 = w1_2 * w1_2;
    m->d1 = 2.0 * w2;
    m->d2 = w2 * w2;
    m->G = nominal_G(nom, y);
    m->g3u = m->G * nom->D_A_D_P_J * u; /* nominal_g3(nom, y)*u */
}

/* The right-hand side with f2(x[1]) given (the first stage shares its tanh with the Jacobian). */
static inline void rhs_f2(const ObsModel *m, const double x[OBS_MAX], double f2,
                          double f[OBS_MAX]) {
    const NominalModel *nom = m->nom;
    const double e_o = m->y - x[0];
    f[0] = x[1] + m->l1 * e_o;
    f[1] = x[2] + f2 + m->l2 * e_o;
    f[2] = m->g3u + nominal_f3_of_G(nom, m->G, x[1], x[2]) + x[3] + m->l3 * e_o;
    f[3] = m->l4 * e_o;
    if (m->n == 6) {
        const double r = x[1] - x[4];
        f[4] = x[2] + f2 + x[5] + m->d1 * r;
        f[5] = m->d2 * r;
    }
}

void obs_rhs(const ObsModel *m, const double x[OBS_MAX], double f[OBS_MAX]) {
    rhs_f2(m, x, nominal_f2(m->nom, x[1]), f);
}

void obs_jacobian(const ObsModel *m, const double x[OBS_MAX], double jac[OBS_MAX][OBS_MAX]) {
    for (int i = 0; i < OBS_MAX; i++)
        for (int j = 0; j < OBS_MAX; j++) jac[i][j] = 0.0;
    const double df2 = nominal_df2(m->nom, x[1]);
    jac[0][0] = -m->l1;
    jac[0][1] = 1.0;
    jac[1][0] = -m->l2;
    jac[1][1] = df2;
    jac[1][2] = 1.0;
    jac[2][0] = -m->l3;
    jac[2][1] = -m->G * m->nom->D_A2_J;
    jac[2][2] = -m->G * m->nom->C_t;
    jac[2][3] = 1.0;
    jac[3][0] = -m->l4;
    if (m->n == 6) {
        jac[4][1] = df2 + m->d1;
        jac[4][2] = 1.0;
        jac[4][4] = -m->d1;
        jac[4][5] = 1.0;
        jac[5][1] = m->d2;
        jac[5][4] = -m->d2;
    }
}

/* The LU factorization and solves below are written for a size n known where they are inlined
 * (4 or 6), so that the compiler unrolls them; the arithmetic is the same for any n. */
#if defined(__GNUC__)
#define OBS_INLINE static inline __attribute__((always_inline))
#else
#define OBS_INLINE static inline
#endif

/* LU factorization with partial pivoting of the n x n matrix a, in place (whole rows swapped,
 * as LAPACK's getrf); 1 if singular. */
OBS_INLINE int lu_factor(double a[OBS_MAX][OBS_MAX], int n, int piv[OBS_MAX]) {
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
OBS_INLINE void lu_solve(double a[OBS_MAX][OBS_MAX], int n, const int piv[OBS_MAX],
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

/* steps ROS2 steps of the n observer states in x.  Within a sample only J[1][1] = df2(x2h) and
 * J[4][1] = df2 + 2*w2 change, so W = I - gamma*h*J is assembled once and those two entries are
 * renewed per step.  0, or 1 + the number of steps done if a W was singular. */
OBS_INLINE int ros2_steps(double x[OBS_MAX], const ObsModel *m, double h, int steps, const int n) {
    const double gh = (1.0 + 1.0 / sqrt(2.0)) * h; /* gamma*h */
    double w0[OBS_MAX][OBS_MAX], w[OBS_MAX][OBS_MAX], k1[OBS_MAX], k2[OBS_MAX], x1[OBS_MAX];
    int piv[OBS_MAX] = {0};
    obs_jacobian(m, x, w0);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) w0[i][j] = (i == j ? 1.0 : 0.0) - gh * w0[i][j];
    for (int s = 0; s < steps; s++) {
        double df2;
        const double f2 = nominal_f2_df2(m->nom, x[1], &df2);
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) w[i][j] = w0[i][j];
        w[1][1] = 1.0 - gh * df2;
        if (n == 6) w[4][1] = 0.0 - gh * (df2 + m->d1);
        if (lu_factor(w, n, piv)) return 1 + s;
        rhs_f2(m, x, f2, k1);
        lu_solve(w, n, piv, k1);
        for (int i = 0; i < OBS_MAX; i++) x1[i] = i < n ? x[i] + h * k1[i] : x[i];
        obs_rhs(m, x1, k2);
        for (int i = 0; i < n; i++) k2[i] -= 2.0 * k1[i];
        lu_solve(w, n, piv, k2);
        for (int i = 0; i < n; i++) x[i] += 0.5 * h * (3.0 * k1[i] + k2[i]);
    }
    return 0;
}

int obs_advance_ros2(Eso *eso, Dob *dob, const ObsModel *m, double h, int steps) {
    double x[OBS_MAX] = {eso->x1h, eso->x2h, eso->x3h, eso->xe1h, dob->z2, dob->xe2h};
    const int failed = m->n == 6 ? ros2_steps(x, m, h, steps, 6) : ros2_steps(x, m, h, steps, 4);
    eso->x1h = x[0];
    eso->x2h = x[1];
    eso->x3h = x[2];
    eso->xe1h = x[3];
    if (m->n == 6) {
        dob->z2 = x[4];
        dob->xe2h = x[5];
    }
    return failed != 0;
}
