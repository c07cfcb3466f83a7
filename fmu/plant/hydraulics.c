#include "hydraulics.h"

#include <math.h>
#include <stdio.h>

#include "rosenbrock.h"

static const double PI = 3.14159265358979323846;

/* Parameters and inputs rearranged for the right-hand side, built once per plant_advance. */
typedef struct PlantCoeffs {
    double inv_J, tau_l;            /* 1/(J_A + m*r_d^2) [1/(kg*m^2)], m*g*r_d + tau_ext [N*m] */
    double D_A, B, A_f, inv_v_s;
    double beta_e, C_i, V01, V02, D_P; /* C_i = C_t - C_e/2: internal leakage [m^3/(s*Pa)] */
    double C_e, p_tank;             /* external leakage to tank [m^3/(s*Pa)], tank pressure [Pa] */
    double p_cv;                    /* p_tank - p_crack: the check valves open below it [Pa] */
    double p_relief, K_cv, K_rv, dp_smooth, inv_dp_smooth;
    double p_cav, K_cav;            /* vapour release below p_cav [Pa], its gain [m^3/(s*Pa)] */
    double phi_min, phi_max;        /* end stops [rad] */
    double K_stop, C_stop;          /* contact stiffness [N*m/rad] and damping [N*m*s/rad] */
    double stop_smooth, inv_stop_smooth, v_s; /* onset width [rad]; damping onset in w [rad/s] */
    double u_sat, inv_tau_m;        /* sat(u, w_max); 1/tau_m, 0 for the ideal motor */
    int n;                          /* length of x: PLANT_NX, or PLANT_NX - 1 without w_p */
} PlantCoeffs;                      /* (ideal motor in plant_advance: w_p = u_sat) */

static double sat(double u, double w_max) {
    return u > w_max ? w_max : (u < -w_max ? -w_max : u);
}

static double load_torque(const Vars *v) {
    return v->load_mass * v->g * v->drum_radius + v->tau_ext;
}

/* Table 1's C_t is the total leakage coefficient of the load-pressure equation, internal plus
 * half the external one (the chambers' drains C_e*p1 and C_e*p2 change p1 - p2 by C_e/2 each
 * per unit of it): the internal (cross-port) part is what remains, C_t - C_e/2 (docs/model.md). */
static double internal_leakage(const Vars *v) {
    return v->C_t - 0.5 * v->C_e;
}

static void coeffs_from_vars(const Vars *v, PlantCoeffs *c) {
    c->inv_J = 1.0 / (v->J_A + v->load_mass * v->drum_radius * v->drum_radius);
    c->tau_l = load_torque(v);
    c->D_A = v->D_A;
    c->B = v->B;
    c->A_f = v->A_f;
    c->inv_v_s = 1.0 / v->v_s;
    c->beta_e = v->beta_e;
    c->C_i = internal_leakage(v);
    c->V01 = v->V01;
    c->V02 = v->V02;
    c->D_P = v->D_P;
    c->C_e = v->C_e;
    c->p_tank = v->p_tank;
    c->p_cv = v->p_tank - v->p_crack;
    c->p_relief = v->p_relief;
    c->K_cv = v->K_cv;
    c->K_rv = v->K_rv;
    c->dp_smooth = v->dp_smooth;
    c->inv_dp_smooth = 1.0 / v->dp_smooth;
    c->p_cav = v->p_cav;
    c->K_cav = v->K_cav;
    c->phi_min = v->phi_min;
    c->phi_max = v->phi_max;
    c->K_stop = v->K_stop;
    c->C_stop = v->C_stop;
    c->stop_smooth = v->stop_smooth;
    c->inv_stop_smooth = 1.0 / v->stop_smooth;
    c->v_s = v->v_s;
    c->u_sat = sat(v->pump_speed_cmd, v->w_max);
    c->inv_tau_m = v->tau_m > 0.0 ? 1.0 / v->tau_m : 0.0;
    c->n = PLANT_NX;
}

/* tanh(z), which rounds to +-1 beyond |z| = 19.1 (1 - tanh(19.1) < 2^-54): skip libm there. */
static inline double tanh_sat(double z) {
    return z > 19.1 ? 1.0 : (z < -19.1 ? -1.0 : tanh(z));
}

/* C1 smoothing of max(0, x) over [0, width], exactly 0 for x <= 0; *slope = its derivative. */
static inline double ramp_w(double x, double width, double inv_width, double *slope) {
    if (x <= 0.0) { *slope = 0.0; return 0.0; }
    if (x < width) { *slope = x * inv_width; return 0.5 * x * *slope; }
    *slope = 1.0;
    return x - 0.5 * width;
}

/* The valve corner: width dp_smooth. */
static inline double ramp(const PlantCoeffs *c, double x, double *slope) {
    return ramp_w(x, c->dp_smooth, c->inv_dp_smooth, slope);
}

/* C1 step from 0 (d <= 0) to 1 (d >= width): 3z^2 - 2z^3, z = d/width; *slope = d/dd. */
static inline double onset(double d, double inv_width, double *slope) {
    double z = d * inv_width;
    if (z <= 0.0) { *slope = 0.0; return 0.0; }
    if (z >= 1.0) { *slope = 0.0; return 1.0; }
    *slope = 6.0 * z * (1.0 - z) * inv_width;
    return z * z * (3.0 - 2.0 * z);
}

/* Contact torque of one stop at penetration d >= 0 [rad], with v [rad/s] the speed into the stop:
 * K_stop*ramp(d) + C_stop*onset(d)*ramp(v), C1 in d and v and zero at d <= 0.  The damper
 * pushes only while the vane moves into the stop (ramp(v) with the friction's v_s as width), so
 * the stop never pulls.  *dd and *dv are the derivatives with respect to d and v. */
static double stop_torque(const PlantCoeffs *c, double d, double v, double *dd, double *dv) {
    double sk, so, sv;
    double spring = c->K_stop * ramp_w(d, c->stop_smooth, c->inv_stop_smooth, &sk);
    double o = onset(d, c->inv_stop_smooth, &so);
    double rv = ramp_w(v, c->v_s, c->inv_v_s, &sv);
    *dd = c->K_stop * sk + c->C_stop * so * rv;
    *dv = c->C_stop * o * sv;
    return spring + c->C_stop * o * rv;
}

/* Torque of the end stops on the vane [N*m] (positive opens, i.e. increases phi), 0 between
 * them; *dphi and *dw its derivatives. */
static inline double stops(const PlantCoeffs *c, double phi, double w, double *dphi, double *dw) {
    double dd, dv, tau;
    if (phi < c->phi_min) {
        tau = stop_torque(c, c->phi_min - phi, -w, &dd, &dv);
        *dphi = -dd;
        *dw = -dv;
        return tau;
    }
    if (phi > c->phi_max) {
        tau = stop_torque(c, phi - c->phi_max, w, &dd, &dv);
        *dphi = -dd;
        *dw = -dv;
        return -tau;
    }
    *dphi = *dw = 0.0;
    return 0.0;
}

/* Intermediate values shared by f and its Jacobian. */
typedef struct PlantLocal {
    double th;      /* tanh(w/v_s) */
    double k1, k2;  /* beta_e/V1, beta_e/V2 [Pa/m^3] */
    double iV1, iV2;
    double g1, g2;  /* d(Q_v5 + Q_c1 - Q_v3)/dp1, d(Q_v6 + Q_c2 - Q_v4)/dp2 [m^3/(s*Pa)] */
    double ts_phi, ts_w; /* derivatives of the end-stop torque [N*m/rad, N*m*s/rad] */
} PlantLocal;

/* Jacobian in the layout c->n (stride n; E is the last component). */
static void fill_jacobian(const PlantCoeffs *c, const double *x, const double *f, double wp,
                          const PlantLocal *l, double *jac) {
    const int n = c->n, iE = n - 1;
    for (int i = 0; i < n * n; i++) jac[i] = 0.0;
    double dSf = (1.0 - l->th * l->th) * c->inv_v_s;
    jac[X_PHI * n + X_W] = 1.0;
    jac[X_W * n + X_PHI] = c->inv_J * l->ts_phi;
    jac[X_W * n + X_W] = c->inv_J * (l->ts_w - c->B - c->A_f * dSf);
    jac[X_W * n + X_P1] = c->inv_J * c->D_A;
    jac[X_W * n + X_P2] = -c->inv_J * c->D_A;
    jac[X_P1 * n + X_PHI] = -f[X_P1] * c->D_A * l->iV1;
    jac[X_P1 * n + X_W] = -l->k1 * c->D_A;
    jac[X_P1 * n + X_P1] = l->k1 * (l->g1 - c->C_i - c->C_e);
    jac[X_P1 * n + X_P2] = l->k1 * c->C_i;
    jac[X_P2 * n + X_PHI] = f[X_P2] * c->D_A * l->iV2;
    jac[X_P2 * n + X_W] = l->k2 * c->D_A;
    jac[X_P2 * n + X_P1] = l->k2 * c->C_i;
    jac[X_P2 * n + X_P2] = l->k2 * (l->g2 - c->C_i - c->C_e);
    jac[iE * n + X_P1] = wp * c->D_P;
    jac[iE * n + X_P2] = -wp * c->D_P;
    if (n == PLANT_NX) {
        jac[X_P1 * n + X_WP] = l->k1 * c->D_P;
        jac[X_P2 * n + X_WP] = -l->k2 * c->D_P;
        jac[X_WP * n + X_WP] = -c->inv_tau_m;
        jac[iE * n + X_WP] = c->D_P * (x[X_P1] - x[X_P2]);
    }
}

/* The RosFun of the plant: ctx is a PlantCoeffs.  Refuses states with a chamber volume <= 0.
 * Beyond docs/model.md: the end-stop torque tau_s in the torque balance and the vapour-release
 * flows Q_c1 = K_cav*ramp(p_cav - p1), Q_c2 likewise, into the chambers (README, "Modelling
 * assumptions"); both are exactly 0 between the stops and above p_cav. */
static int plant_eval(const void *ctx, const double *x, double *f, double *jac) {
    const PlantCoeffs *c = ctx;
    const int full = c->n == PLANT_NX;
    double w = x[X_W], p1 = x[X_P1], p2 = x[X_P2], wp = full ? x[X_WP] : c->u_sat;
    double V1 = c->V01 + c->D_A * x[X_PHI], V2 = c->V02 - c->D_A * x[X_PHI];
    if (!(V1 > 0.0) || !(V2 > 0.0)) return 1;
    PlantLocal l;
    l.iV1 = 1.0 / V1;
    l.iV2 = 1.0 / V2;
    l.k1 = c->beta_e * l.iV1;
    l.k2 = c->beta_e * l.iV2;
    l.th = tanh_sat(w * c->inv_v_s);
    double s5, s3, s6, s4, sc1, sc2;
    double Q5 = c->K_cv * ramp(c, c->p_cv - p1, &s5), Q3 = c->K_rv * ramp(c, p1 - c->p_relief, &s3);
    double Q6 = c->K_cv * ramp(c, c->p_cv - p2, &s6), Q4 = c->K_rv * ramp(c, p2 - c->p_relief, &s4);
    double Qc1 = c->K_cav * ramp(c, c->p_cav - p1, &sc1), Qc2 = c->K_cav * ramp(c, c->p_cav - p2, &sc2);
    l.g1 = -c->K_cv * s5 - c->K_rv * s3 - c->K_cav * sc1;
    l.g2 = -c->K_cv * s6 - c->K_rv * s4 - c->K_cav * sc2;
    double tau_s = stops(c, x[X_PHI], w, &l.ts_phi, &l.ts_w);
    double dp = p1 - p2;
    double q_p = c->D_P * wp - c->C_i * dp;
    double Qe1 = c->C_e * (p1 - c->p_tank), Qe2 = c->C_e * (p2 - c->p_tank); /* docs/model.md */
    f[X_PHI] = w;
    f[X_W] = c->inv_J * (c->D_A * dp - c->B * w - c->A_f * l.th - c->tau_l + tau_s);
    f[X_P1] = l.k1 * (q_p + Q5 + Qc1 - Q3 - Qe1 - c->D_A * w);
    f[X_P2] = l.k2 * (-q_p + Q6 + Qc2 - Q4 - Qe2 + c->D_A * w);
    if (full) f[X_WP] = (c->u_sat - wp) * c->inv_tau_m;
    f[c->n - 1] = wp * c->D_P * dp;
    if (jac) fill_jacobian(c, x, f, wp, &l, jac);
    return 0;
}

/* The smaller of th and the fraction of the step at which the argument g of a ramp of width w
 * (linear in the state: g0 at the start, g1 at the end) crosses one of its breakpoints 0 and w;
 * a step that starts on a breakpoint lies in one piece and crosses nothing there. */
static inline double ramp_crossing(double g0, double g1, double w, double th) {
    for (int k = 0; k < 2; k++) {
        const double b = k ? w : 0.0;
        if ((g0 <= b) != (g1 <= b) && g0 != b) {
            const double t = (b - g0) / (g1 - g0);
            if (t < th) th = t;
        }
    }
    return th;
}

/* The RosLocate of the plant (ctx a PlantCoeffs, x0 and x1 packed states): the breakpoints of
 * its ramps, each a plane in the state: the corners of the check, relief and vapour-release laws
 * in p1 and p2 and of the end-stop springs in phi.  The friction's tanh is smooth, and the
 * stop damper's ramp in w acts only within a stop's onset (its corners are not located). */
static double plant_locate(const void *ctx, const double *x0, const double *x1) {
    const PlantCoeffs *c = ctx;
    double th = 1.0;
    const double a1 = x0[X_P1], b1 = x1[X_P1], a2 = x0[X_P2], b2 = x1[X_P2];
    if (c->K_cv > 0.0) {
        th = ramp_crossing(c->p_cv - a1, c->p_cv - b1, c->dp_smooth, th);
        th = ramp_crossing(c->p_cv - a2, c->p_cv - b2, c->dp_smooth, th);
    }
    if (c->K_rv > 0.0) {
        th = ramp_crossing(a1 - c->p_relief, b1 - c->p_relief, c->dp_smooth, th);
        th = ramp_crossing(a2 - c->p_relief, b2 - c->p_relief, c->dp_smooth, th);
    }
    if (c->K_cav > 0.0) {
        th = ramp_crossing(c->p_cav - a1, c->p_cav - b1, c->dp_smooth, th);
        th = ramp_crossing(c->p_cav - a2, c->p_cav - b2, c->dp_smooth, th);
    }
    th = ramp_crossing(c->phi_min - x0[X_PHI], c->phi_min - x1[X_PHI], c->stop_smooth, th);
    th = ramp_crossing(x0[X_PHI] - c->phi_max, x1[X_PHI] - c->phi_max, c->stop_smooth, th);
    return th;
}

void plant_rhs(const Vars *v, const double x[PLANT_NX], double dx[PLANT_NX]) {
    PlantCoeffs c;
    coeffs_from_vars(v, &c);
    if (plant_eval(&c, x, dx, NULL) != 0)
        for (int i = 0; i < PLANT_NX; i++) dx[i] = NAN;
}

double plant_motor_input(const Vars *v) { return sat(v->pump_speed_cmd, v->w_max); }

void plant_jacobian(const Vars *v, const double x[PLANT_NX], double jac[PLANT_NX * PLANT_NX]) {
    PlantCoeffs c;
    double f[PLANT_NX];
    coeffs_from_vars(v, &c);
    if (plant_eval(&c, x, f, jac) != 0)
        for (int i = 0; i < PLANT_NX * PLANT_NX; i++) jac[i] = NAN;
}

static int param_error(char *msg, size_t len, const char *name, double value, const char *expected) {
    snprintf(msg, len, "%s = %.17g: expected %s", name, value, expected);
    return 1;
}

/* A value that must exceed another parameter: "<name> = <value>: expected > <other> = <x>". */
static int above(char *msg, size_t len, const char *name, double value, const char *other,
                 double bound) {
    if (value > bound) return 0;
    char expected[96];
    snprintf(expected, sizeof expected, "> %s = %.17g", other, bound);
    return param_error(msg, len, name, value, expected);
}

/* The end stops lie inside the travel that keeps both chamber volumes positive, phi0 between
 * them; the pressures are ordered p_cav <= p_base <= p_relief, p_tank < p_relief. */
static int check_geometry(const Vars *v, char *msg, size_t len) {
    double J = v->J_A + v->load_mass * v->drum_radius * v->drum_radius;
    if (!(J > 0.0)) return param_error(msg, len, "J_A + load_mass*drum_radius^2", J, "> 0");
    if (above(msg, len, "V01 + D_A*phi_min (chamber 1 volume at the lower end stop)",
              v->V01 + v->D_A * v->phi_min, "0", 0.0) ||
        above(msg, len, "V02 - D_A*phi_max (chamber 2 volume at the upper end stop)",
              v->V02 - v->D_A * v->phi_max, "0", 0.0) ||
        above(msg, len, "phi_max", v->phi_max, "phi_min", v->phi_min) ||
        above(msg, len, "p_relief", v->p_relief, "p_tank", v->p_tank))
        return 1;
    if (!(v->phi0 >= v->phi_min && v->phi0 <= v->phi_max)) {
        char expected[96];
        snprintf(expected, sizeof expected, "in [phi_min, phi_max] = [%.9g, %.9g]", v->phi_min,
                 v->phi_max);
        return param_error(msg, len, "phi0", v->phi0, expected);
    }
    if (!(v->p_base >= v->p_cav && v->p_base <= v->p_relief)) {
        char expected[96];
        snprintf(expected, sizeof expected, "in [p_cav, p_relief] = [%.9g, %.9g]", v->p_cav,
                 v->p_relief);
        return param_error(msg, len, "p_base", v->p_base, expected);
    }
    return 0;
}

int plant_check_params(const Vars *v, char *msg, size_t len) {
    if (check_geometry(v, msg, len)) return 1;
    if (!(v->C_e <= 2.0 * v->C_t)) {
        char expected[128];
        snprintf(expected, sizeof expected, "<= 2*C_t = %.9g (the internal leakage C_t - C_e/2 "
                 "of the total C_t would be negative)", 2.0 * v->C_t);
        return param_error(msg, len, "C_e", v->C_e, expected);
    }
    if (msg && len) msg[0] = '\0';
    return 0;
}

void plant_initial_state(const Vars *v, double x[PLANT_NX]) {
    double dp = v->init_equilibrium ? load_torque(v) / v->D_A : 0.0; /* p1 - p2 holding it */
    x[X_PHI] = v->phi0;
    x[X_W] = 0.0;
    x[X_P1] = fmin(v->p_base + fmax(dp, 0.0), v->p_relief);
    x[X_P2] = fmin(v->p_base + fmax(-dp, 0.0), v->p_relief);
    x[X_WP] = v->tau_m > 0.0 ? 0.0 : sat(v->pump_speed_cmd, v->w_max);
    x[X_E] = 0.0;
}

/* What most likely made the integrator fail, for the message ("" if nothing stands out): a
 * load torque beyond what the actuator's pressures can hold, or the vane through its stop. */
static void likely_cause(const Vars *v, const double *x, char *out, size_t len) {
    const double tau_l = load_torque(v);
    const double tau_hold = v->D_A * (fmax(v->p_relief, v->p_base) - v->p_cav);
    const double V1 = v->V01 + v->D_A * x[X_PHI], V2 = v->V02 - v->D_A * x[X_PHI];
    out[0] = '\0';
    if (fabs(tau_l) > 10.0 * tau_hold)
        snprintf(out, len, "; likely cause: the load torque m*g*r_d + tau_ext = %.6g N*m (tau_ext "
                 "= %.6g N*m, load_mass = %.6g kg) is %.3g times what the actuator holds at the "
                 "relief pressure, D_A*(p_relief - p_cav) = %.6g N*m: check tau_ext and the load",
                 tau_l, v->tau_ext, v->load_mass, fabs(tau_l) / tau_hold, tau_hold);
    else if (V1 < 1e-6 * v->V01 || V2 < 1e-6 * v->V02)
        snprintf(out, len, "; likely cause: a chamber is empty, the vane went through its end stop "
                 "(load or pressure beyond what K_stop = %.6g N*m/rad holds)", v->K_stop);
}

static int advance_failed(const Vars *v, const double *x, RosStatus st, double h,
                          const RosResult *r, char *msg, size_t len) {
    double V1 = v->V01 + v->D_A * x[X_PHI], V2 = v->V02 - v->D_A * x[X_PHI];
    char cause[400];
    likely_cause(v, x, cause, sizeof cause);
    snprintf(msg, len,
             "plant integrator: %s after %.17g s of a %.17g s step (%ld steps, %ld rejected; "
             "phi = %.9g rad, w = %.9g rad/s, p1 = %.9g Pa, p2 = %.9g Pa, V1 = %.6g m3, V2 = %.6g m3)%s",
             ros_status_string(st), r->t_reached, h, r->steps, r->rejected, x[X_PHI], x[X_W],
             x[X_P1], x[X_P2], V1, V2, cause);
    return (int)st;
}

/* The integrated vector: x without w_p for the ideal motor (w_p = u_sat is then a constant). */
static int pack(const PlantCoeffs *c, const double *x, double *y) {
    for (int i = 0; i < X_WP; i++) y[i] = x[i];
    if (c->n == PLANT_NX) y[X_WP] = x[X_WP];
    y[c->n - 1] = x[X_E];
    return c->n;
}

static void unpack(const PlantCoeffs *c, const double *y, double *x) {
    for (int i = 0; i < X_WP; i++) x[i] = y[i];
    x[X_WP] = c->n == PLANT_NX ? y[X_WP] : c->u_sat;
    x[X_E] = y[c->n - 1];
}

/* ---- valve regimes (valve_regimes = true, co-simulation only) ----
 *
 * A chamber whose check valve is open has the pressure equation
 *   dp_i/dt = k_i*(K_cv*ramp(x) + a*x - q_i),   x = p_cv - p_i,  a = C_i + C_e,
 * in which q_i collects the other flows (pump, cross-port leakage to the other chamber's
 * pressure, drain to p_tank, displacement) and does not depend on p_i:
 *   q_1 = a*p_cv - (D_P*w_p + C_i*p2 + C_e*p_tank - D_A*w)
 *   q_2 = a*p_cv - (-D_P*w_p + C_i*p1 + C_e*p_tank + D_A*w).
 * Its time constant 1/(k_i*(K_cv*s + a)), s = ramp'(x) the valve's slope, is about 8 us divided
 * by s at the defaults: while the valve is open with s >= HELD_SLOPE the pressure follows its quasi-steady
 * value x_q (the root of K_cv*ramp(x) + a*x = q_i, unique since the left side increases) within
 * well under a millisecond.  In the held regime p_i = p_cv - x_q is taken as algebraic (the
 * leading order of the singular perturbation; its error is that time constant times the rate of
 * p_q), so the command's jump at each communication point moves p_i at once instead of
 * starting a transient the integrator has to resolve.  One chamber at a time is held: the one
 * whose valve is open further.  The regime is entered at the start of a communication step when
 * the valve is open with slope >= HELD_SLOPE, x_q >= HELD_MARGIN times the x of that slope and
 * p_i at least dp_smooth above p_cav (the vapour release's corner); the integration stops where
 * either margin is lost, a step that would take x_q below the slope or p_i below p_cav is cut,
 * and the rest of the communication step runs the full model from p_i = p_cv - x_q.  The full
 * model in turn stops where a valve it integrates has opened with x_q >= HELD_REENTRY times that
 * x and p_i within HELD_JUMP*x_q of p_cv - x_q (the opening's transient has died down), and the
 * held regime takes over there: a communication step is a sequence of pieces, each in one. */

static const double HELD_SLOPE = 0.1;  /* the valve's smallest slope ramp'(x) in the regime */
static const double HELD_MARGIN = 1.2; /* entry and stop, in units of that x */
static const double HELD_REENTRY = 1.5; /* entry within a communication step, likewise */
static const double HELD_JUMP = 0.1;    /* ... with the pressure this close to quasi-steady */

typedef struct Reduced {
    const PlantCoeffs *c;
    int held;              /* X_P1 or X_P2: the held pressure's index */
    double x_min;          /* x at the slope HELD_SLOPE [Pa] */
    double x_q;            /* the quasi-steady opening choose_held found [Pa] */
    int n;                 /* length of the reduced vector */
    int full_of[ROS_NMAX]; /* reduced index -> index in the packed full vector */
} Reduced;

/* The valve's opening x_q of the held chamber at packed state y, with dx_q/dq in *dxdq; the held
 * entry of y is set to p_cv - x_q.  x_q <= 0 (valve shut) is returned as is. */
static double held_opening(const Reduced *r, double *y, double *dxdq) {
    const PlantCoeffs *c = r->c;
    const int full = c->n == PLANT_NX;
    const double w = y[X_W], wp = full ? y[X_WP] : c->u_sat, a = c->C_i + c->C_e;
    const double q = r->held == X_P1
        ? a * c->p_cv - (c->D_P * wp + c->C_i * y[X_P2] + c->C_e * c->p_tank - c->D_A * w)
        : a * c->p_cv - (-c->D_P * wp + c->C_i * y[X_P1] + c->C_e * c->p_tank + c->D_A * w);
    const double kd = c->K_cv * c->inv_dp_smooth; /* the corner's K_cv*x^2/(2*dp_smooth) */
    double x, slope;
    if (q >= c->K_cv * 0.5 * c->dp_smooth + a * c->dp_smooth) { /* beyond the corner */
        x = (q + 0.5 * c->K_cv * c->dp_smooth) / (c->K_cv + a);
        slope = 1.0;
    } else if (q > 0.0) { /* in the corner: kd/2*x^2 + a*x = q */
        x = 2.0 * q / (a + sqrt(a * a + 2.0 * kd * q));
        slope = x * c->inv_dp_smooth;
    } else {
        x = q / (a > 0.0 ? a : 1.0);
        slope = 0.0;
    }
    *dxdq = 1.0 / (c->K_cv * slope + a);
    y[r->held] = c->p_cv - x;
    return x;
}

/* The held regime holds at opening x and held pressure p: slope >= HELD_SLOPE, above p_cav. */
static int held_holds(const Reduced *r, double x, double p) {
    return x >= r->x_min && p > r->c->p_cav;
}

/* ... and is entered or continued only with the margins: x_q >= HELD_MARGIN*x_min, p_i >= p_cav
 * + dp_smooth (a regime that ends within these stops there instead of being approached by ever
 * shorter steps). */
static int held_within_margins(const Reduced *r, double x, double p) {
    return x >= HELD_MARGIN * r->x_min && p >= r->c->p_cav + r->c->dp_smooth;
}

static void expand(const Reduced *r, const double *z, double *y) {
    y[r->held] = 0.0;
    for (int k = 0; k < r->n; k++) y[r->full_of[k]] = z[k];
}

/* The RosFun of the reduced system: f and J of the full model at the held pressure, its row
 * dropped and its column folded in by the chain rule, dp/dy_j = -dx_q/dq * dq/dy_j. */
static int reduced_eval(const void *ctx, const double *z, double *fz, double *jz) {
    const Reduced *r = ctx;
    const PlantCoeffs *c = r->c;
    const int nf = c->n, h = r->held, other = h == X_P1 ? X_P2 : X_P1;
    double y[ROS_NMAX], f[ROS_NMAX], jac[ROS_NMAX * ROS_NMAX], dxdq;
    expand(r, z, y);
    if (!held_holds(r, held_opening(r, y, &dxdq), y[h])) return 1;
    if (plant_eval(c, y, f, jz ? jac : NULL) != 0) return 1;
    for (int a = 0; a < r->n; a++) fz[a] = f[r->full_of[a]];
    if (!jz) return 0;
    const double sgn = h == X_P1 ? 1.0 : -1.0; /* dq/dw = sgn*D_A, dq/dw_p = -sgn*D_P */
    for (int a = 0; a < r->n; a++) {
        const int ia = r->full_of[a];
        for (int k = 0; k < r->n; k++) {
            const int jk = r->full_of[k];
            double dq = 0.0;
            if (jk == X_W) dq = sgn * c->D_A;
            else if (nf == PLANT_NX && jk == X_WP) dq = -sgn * c->D_P;
            else if (jk == other) dq = -c->C_i;
            jz[a * r->n + k] = jac[ia * nf + jk] - jac[ia * nf + h] * dxdq * dq;
        }
    }
    return 0;
}

/* The breakpoints of the reduced system: the full model's at the held pressures. */
static double reduced_locate(const void *ctx, const double *z0, const double *z1) {
    const Reduced *r = ctx;
    double y0[ROS_NMAX], y1[ROS_NMAX], d;
    expand(r, z0, y0);
    expand(r, z1, y1);
    held_opening(r, y0, &d);
    held_opening(r, y1, &d);
    return plant_locate(r->c, y0, y1);
}

static RosCheckAction reduced_check(const void *ctx, const double *z) {
    const Reduced *r = ctx;
    double y[ROS_NMAX], dxdq;
    expand(r, z, y);
    const double x = held_opening(r, y, &dxdq);
    if (!held_holds(r, x, y[r->held])) return ROS_CHECK_REJECT;
    return held_within_margins(r, x, y[r->held]) ? ROS_CHECK_GO : ROS_CHECK_STOP;
}

/* Whether a chamber is held from the packed state y on, with the step's input and x_q at least
 * margin times x_min. */
static int choose_held(const PlantCoeffs *c, const double *y, Reduced *r, double margin) {
    r->c = c;
    r->x_min = HELD_SLOPE * c->dp_smooth;
    if (!(c->K_cv > 0.0)) return 0; /* no check valve to hold a chamber */
    const double x1 = c->p_cv - y[X_P1], x2 = c->p_cv - y[X_P2];
    if (!(fmax(x1, x2) >= r->x_min)) return 0;
    r->held = x1 >= x2 ? X_P1 : X_P2;
    double t[ROS_NMAX], dxdq;
    for (int i = 0; i < c->n; i++) t[i] = y[i];
    const double xq = r->x_q = held_opening(r, t, &dxdq);
    if (!held_holds(r, xq, t[r->held]) || !held_within_margins(r, xq, t[r->held]) ||
        !(xq >= margin * r->x_min))
        return 0;
    r->n = 0;
    for (int i = 0; i < c->n; i++)
        if (i != r->held) r->full_of[r->n++] = i;
    return 1;
}

/* The full model's check with the valve regimes: stop where a chamber can be held, its valve
 * open with the margin HELD_REENTRY and its pressure within HELD_JUMP of the quasi-steady
 * value (the transient of the valve's opening has died down, so holding it moves the pressure
 * by less than that fraction of the opening). */
static RosCheckAction full_check(const void *ctx, const double *y) {
    const PlantCoeffs *c = ctx;
    Reduced red;
    if (!choose_held(c, y, &red, HELD_REENTRY)) return ROS_CHECK_GO;
    const double x = c->p_cv - y[red.held];
    return fabs(red.x_q - x) <= HELD_JUMP * red.x_q ? ROS_CHECK_STOP : ROS_CHECK_GO;
}

int plant_advance(const Vars *v, double x[PLANT_NX], double h, PlantIntegrator *integ, char *msg, size_t len) {
    static const double scale[PLANT_NX] = {PLANT_SCALE_PHI, PLANT_SCALE_W, PLANT_SCALE_P,
                                           PLANT_SCALE_P, PLANT_SCALE_WP, 1.0};
    if (!(h > 0.0) || !isfinite(h)) return param_error(msg, len, "communication step h", h, "> 0 and finite");
    if (!isfinite(v->pump_speed_cmd)) return param_error(msg, len, "pump_speed_cmd", v->pump_speed_cmd, "a finite number");
    if (!isfinite(v->tau_ext)) return param_error(msg, len, "tau_ext", v->tau_ext, "a finite number");
    PlantCoeffs c;
    coeffs_from_vars(v, &c);
    if (v->tau_m <= 0.0) c.n = PLANT_NX - 1;
    double y[PLANT_NX];
    int n = pack(&c, x, y);
    const long max_steps = PLANT_MAX_STEPS_BASE + (long)(PLANT_MAX_STEPS_PER_S * fmin(h, 1.0));
    RosStepMemory mem = {integ->h_next, integ->h_first};
    RosResult r = {0, 0, 0.0};
    RosStatus st = ROS_OK;
    double done = 0.0, pscale[PLANT_NX];
    pack(&c, scale, pscale);
    /* the span in pieces, each in one regime: held (a chamber's pressure quasi-steady) or the
     * full model, which stops where a valve opens far enough to be held */
    for (int piece = 0; st == ROS_OK; piece++) {
        Reduced red;
        /* the first piece continues the last call's step control, a later one starts afresh */
        RosStepMemory m = piece == 0 ? mem : (RosStepMemory){0.0, 0.0};
        RosResult rp;
        const double span = h - done;
        const long left = max_steps - r.steps - r.rejected;
        if (left < 1) { st = ROS_MAX_STEPS; break; }
        const double margin = piece == 0 ? HELD_MARGIN : HELD_REENTRY;
        if (v->valve_regimes && choose_held(&c, y, &red, margin)) {
            double z[ROS_NMAX], zscale[ROS_NMAX], dxdq;
            for (int k = 0; k < red.n; k++) {
                z[k] = y[red.full_of[k]];
                zscale[k] = pscale[red.full_of[k]];
            }
            RosProblem p = {reduced_eval, &red, red.n, red.n - 1, 1, zscale, v->rtol, v->atol,
                            left, reduced_check, reduced_locate};
            st = ros_integrate_from(&p, z, span, &m, &rp);
            expand(&red, z, y);
            held_opening(&red, y, &dxdq);
        } else {
            /* error control on phi, w, p1, p2 and (motor lag) w_p; E is a quadrature */
            RosProblem p = {plant_eval, &c, n, n - 1, 1, scale, v->rtol, v->atol, left,
                            v->valve_regimes ? full_check : NULL, plant_locate};
            st = ros_integrate_from(&p, y, span, &m, &rp);
        }
        if (piece == 0) mem.h_first = m.h_first;
        mem.h_next = m.h_next;
        r.steps += rp.steps;
        r.rejected += rp.rejected;
        r.t_reached = done + rp.t_reached;
        if (st != ROS_STOPPED) break; /* the end of the span, or a failure */
        st = ROS_OK;
        done += rp.t_reached;
    }
    unpack(&c, y, x);
    integ->h_next = (mem.h_next > 0.0 && isfinite(mem.h_next)) ? mem.h_next : 0.0;
    integ->h_first = (mem.h_first > 0.0 && isfinite(mem.h_first)) ? mem.h_first : 0.0;
    integ->n_steps += (double)r.steps;
    integ->n_rejected += (double)r.rejected;
    integ->last_steps = (double)r.steps;
    if (st != ROS_OK) return advance_failed(v, x, st, h, &r, msg, len);
    return 0;
}

void plant_outputs(Vars *v, const double x[PLANT_NX]) {
    double phi = x[X_PHI], dp = x[X_P1] - x[X_P2];
    v->angle = phi;
    if (v->encoder_ppr > 0) {
        double q = 2.0 * PI / (4.0 * v->encoder_ppr);
        v->angle_meas = q * floor(phi / q + 0.5);
    } else {
        v->angle_meas = phi;
    }
    v->velocity = x[X_W];
    v->p1 = x[X_P1];
    v->p2 = x[X_P2];
    v->pump_speed = x[X_WP];
    v->q_pump = v->D_P * x[X_WP] - internal_leakage(v) * dp;
    v->pump_power = x[X_WP] * v->D_P * dp;
    v->pump_energy = x[X_E];
}
