#include "nominal.h"

#include <math.h>

void nominal_init(NominalModel *nom, const Vars *v) {
    const double J = v->nom_J_A;
    nom->B_J = v->nom_B / J;
    nom->A_f_J = v->nom_A_f / J;
    nom->v_s = v->v_s;
    nom->beta_e = v->nom_beta_e;
    nom->V01 = v->nom_V01;
    nom->V02 = v->nom_V02;
    nom->D_A = v->nom_D_A;
    nom->C_t = v->nom_C_t;
    nom->D_A2_J = v->nom_D_A * v->nom_D_A / J;
    nom->D_A_D_P_J = v->nom_D_A * v->nom_D_P / J;
}

int nominal_volumes_positive(const NominalModel *nom, double x1) {
    return nom->V01 + nom->D_A * x1 > 0.0 && nom->V02 - nom->D_A * x1 > 0.0;
}

double nominal_f2(const NominalModel *nom, double x2) {
    return -nom->B_J * x2 - nom->A_f_J * tanh(x2 / nom->v_s);
}

double nominal_df2(const NominalModel *nom, double x2) {
    const double th = tanh(x2 / nom->v_s);
    return -nom->B_J - nom->A_f_J * (1.0 - th * th) / nom->v_s;
}

double nominal_f2_df2(const NominalModel *nom, double x2, double *df2) {
    const double th = tanh(x2 / nom->v_s);
    *df2 = -nom->B_J - nom->A_f_J * (1.0 - th * th) / nom->v_s;
    return -nom->B_J * x2 - nom->A_f_J * th;
}

double nominal_G(const NominalModel *nom, double x1) {
    return nom->beta_e / (nom->V01 + nom->D_A * x1) + nom->beta_e / (nom->V02 - nom->D_A * x1);
}

double nominal_f3_of_G(const NominalModel *nom, double G, double x2, double x3) {
    return -G * (nom->C_t * x3 + nom->D_A2_J * x2);
}

double nominal_f3(const NominalModel *nom, double x1, double x2, double x3) {
    return nominal_f3_of_G(nom, nominal_G(nom, x1), x2, x3);
}

double nominal_g3(const NominalModel *nom, double x1) {
    return nominal_G(nom, x1) * nom->D_A_D_P_J;
}
