/* The nominal model of docs/controller.md, built from the nom_* parameters and v_s:
 *
 *   f2(x2)       = -(B/J)*x2 - (A_f/J)*S_f(x2),      S_f(x2) = tanh(x2/v_s)
 *   G(x1)        = beta_e/(V01 + D_A*x1) + beta_e/(V02 - D_A*x1)
 *   f3(x1,x2,x3) = -G(x1) * (C_t*x3 + (D_A^2/J)*x2)
 *   g3(x1)       =  G(x1) * D_A*D_P/J
 *
 * J is nom_J_A: the load's inertia belongs to the disturbances d1, d2. */
#ifndef VSPHS_NOMINAL_H
#define VSPHS_NOMINAL_H

#include "vartable.h"

typedef struct NominalModel {
    double B_J;        /* B/J [1/s] */
    double A_f_J;      /* A_f/J [rad/s^2] */
    double v_s;        /* [rad/s] */
    double beta_e;     /* [Pa] */
    double V01, V02;   /* [m^3] */
    double D_A;        /* [m^3/rad] */
    double C_t;        /* [m^3/(s*Pa)] */
    double D_A2_J;     /* D_A^2/J [m^6/(rad^2*kg*m^2)] */
    double D_A_D_P_J;  /* D_A*D_P/J [m^6/(rad^2*kg*m^2)] */
} NominalModel;

void nominal_init(NominalModel *nom, const Vars *v);

/* 1 if both nominal chamber volumes are positive at x1, i.e. G(x1) is defined. */
int nominal_volumes_positive(const NominalModel *nom, double x1);

double nominal_f2(const NominalModel *nom, double x2);
/* df2/dx2 = -B/J - (A_f/J)*(1 - tanh^2(x2/v_s))/v_s, steepest at x2 = 0. */
double nominal_df2(const NominalModel *nom, double x2);
/* f2(x2) and, in *df2, df2/dx2, from one tanh (the same numbers as the two functions above). */
double nominal_f2_df2(const NominalModel *nom, double x2, double *df2);
double nominal_G(const NominalModel *nom, double x1);
double nominal_f3(const NominalModel *nom, double x1, double x2, double x3);
/* f3 with G = G(x1) given (a caller that holds x1 over many evaluations computes G once). */
double nominal_f3_of_G(const NominalModel *nom, double G, double x2, double x3);
double nominal_g3(const NominalModel *nom, double x1);

#endif
