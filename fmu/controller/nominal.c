#include "nominal.h"

#include <math.h>

void nominal_init(NominalModel *m, const Vars *v) {
    const double J = v->nom_J_A;
    m->B_J = v->nom_B / J;
    m->A_f_J = v->nom_A_f / J;
    m->v_s = v->v_s;
    m->beta_e = v->nom_beta_e;
    m->V01 = v->nom_V01;
    m->V02 = v->nom_V02;
    m->D_A = v->nom_D_A;
    m->C_t = v->nom_C_t;
    m->D_A2_J = v->nom_D_A * v->nom_D_A / J;
    m->D_A_D_P_J = v->nom_D_A * v->nom_D_P / J;
}

int nominal_volumes_positive(const NominalModel *m, double x1) {
    return m->V01 + m->D_A * x1 > 0.0 && m->V02 - m->D_A * x1 > 0.0;
}

double nominal_f2(const NominalModel *m, double x2) {
    return -m->B_J * x2 - m->A_f_J * tanh(x2 / m->v_s);
}

double nominal_df2(const NominalModel *m, double x2) {
    const double th = tanh(x2 / m->v_s);
    return -m->B_J - m->A_f_J * (1.0 - th * th) / m->v_s;
}

double nominal_G(const NominalModel *m, double x1) {
    return m->beta_e / (m->V01 + m->D_A * x1) + m->beta_e / (m->V02 - m->D_A * x1);
}

double nominal_f3(const NominalModel *m, double x1, double x2, double x3) {
    return -nominal_G(m, x1) * (m->C_t * x3 + m->D_A2_J * x2);
}

double nominal_g3(const NominalModel *m, double x1) {
    return nominal_G(m, x1) * m->D_A_D_P_J;
}
