#include "controller.h"

#include <math.h>

#include "checks.h"
#include "nominal.h"

void controller_reset(ControllerState *s) {
    *s = (ControllerState){0};
}

int controller_substeps(const Vars *v) {
    if (v->observer_substeps > 0) return v->observer_substeps;
    if (v->discretization == ObserverDiscretization_REFERENCE_EULER) return 1;
    const double slope = (v->nom_B + v->nom_A_f / v->v_s) / v->nom_J_A; /* [1/s] */
    int n = 1;
    while (n < CONTROLLER_AUTO_SUBSTEPS_MAX && v->Ts * slope > n) n *= 2;
    return n;
}

/* ---- rules between parameters (each one's range: variables.def) ---- */

/* A forward-Euler filter needs tau >= Ts (docs/controller.md); the exact zero-order-hold filter
 * of discretization 3 any tau > 0. */
static int check_filter(const char *name, double tau, double Ts, int disc, char *msg, size_t len) {
    if (DISC_IS_STIFF(disc))
        return tau > 0.0 ? 0
                         : check_report(msg, len, "%s = %.16g: expected a number > 0", name, tau);
    return tau >= Ts ? 0
                     : check_report(msg, len, "%s = %.16g: expected a number >= Ts = %.16g with "
                                    "discretization = %d (a forward-Euler filter)", name, tau, Ts,
                                    disc);
}

/* Forward-Euler stability of an observer whose error polynomial is (s + w)^n. */
static int check_euler(const char *name, double w, double Ts, double w_Ts_max, const char *what,
                       char *msg, size_t len) {
    return w * Ts < w_Ts_max
               ? 0
               : check_report(msg, len,
                        "%s = %.16g: expected %s*Ts < %g, i.e. %s < %.16g (forward-Euler %s "
                        "stability at Ts = %.16g)",
                        name, w, name, w_Ts_max, name, w_Ts_max / Ts, what, Ts);
}

/* Forward Euler needs w*Ts/observer_substeps below the bound of each observer; the linearly
 * implicit step is stable at any w*Ts. */
static int check_observer_steps(const Vars *v, char *msg, size_t len) {
    if (DISC_IS_STIFF(v->discretization)) return 0;
    const double dt = v->Ts / controller_substeps(v);
    return check_euler("omega1", v->omega1, dt, ESO_EULER_W_TS_MAX, "ESO", msg, len)
           || check_euler("omega2", v->omega2, dt, DOB_EULER_W_TS_MAX, "disturbance observer",
                          msg, len);
}

int controller_check_params(const Vars *v, char *msg, size_t len) {
    if (v->discretization == ObserverDiscretization_REFERENCE_EULER && v->observer_substeps > 1)
        return check_report(msg, len, "observer_substeps = %d: expected 0 (automatic) or 1 with "
                            "discretization = 1 (the reference single forward-Euler step); "
                            "sub-steps need discretization 2, 3 or 4", v->observer_substeps);
    return check_filter("tau1", v->tau1, v->Ts, v->discretization, msg, len)
           || check_filter("tau2", v->tau2, v->Ts, v->discretization, msg, len)
           || check_observer_steps(v, msg, len);
}

/* ---- one sample ---- */

static double clip(double u, double u_max) {
    return u > u_max ? u_max : (u < -u_max ? -u_max : u);
}

/* The observers over one sample, with y and u_prev held (variables.def, discretization):
 * 1, docs/controller.md: one forward-Euler step of Ts, the DOB on the ESO estimates from before it;
 * 2: the same with observer_substeps sub-steps of Ts/observer_substeps;
 * 3: observer_substeps (default 1) linearly implicit Euler steps of the joint ESO + DOB system,
 *    (I - h*J)*dx = h*f with the analytic Jacobian J.  Chosen because the observers' stiffness
 *    is local and known: the friction slope (B + A_f/v_s)/J at x2 = 0 (3.0e4 1/s at the
 *    defaults, Ts*slope = 30) and the hydraulic coupling G*D_A^2/J (4.2e4 1/s^2).  Every stable eigenvalue lambda of the linearized observer maps to
 *    1/(1 - h*lambda), inside the unit circle for any h, so no parameter set makes it unstable
 *    and no bound is to be checked or warned about; at |h*lambda| << 1 (the observer's own
 *    poles, w*Ts = 0.05) it agrees with forward Euler to O((h*lambda)^2).  An exact ZOH
 *    discretization was rejected because the matrix to exponentiate changes with x2h every
 *    sample; fixed sub-steps because their number needed grows with 1/v_s.
 * 1 if a linear solve failed. */
static int advance_observers(ControllerState *s, const NominalModel *nom, const Vars *v, int deso,
                             double y) {
    const int n = controller_substeps(v);
    const double dt = v->Ts / n;
    if (v->discretization == ObserverDiscretization_ROSENBROCK2) {
        ObsModel m;
        obs_model_init(&m, nom, v->omega1, v->omega2, y, s->u_prev, deso ? 6 : 4);
        return obs_advance_ros2(&s->eso, &s->dob, &m, dt, n);
    }
    for (int i = 0; i < n; i++) {
        const Eso before = s->eso;
        if (v->discretization == ObserverDiscretization_LINEARLY_IMPLICIT) {
            double dx[4];
            if (eso_advance_implicit(&s->eso, nom, v->omega1, dt, y, s->u_prev, dx)) return 1;
            if (deso)
                dob_advance_implicit(&s->dob, nom, v->omega2, dt, before.x2h, before.x3h, dx[1],
                                     dx[2]);
        } else {
            eso_advance(&s->eso, nom, v->omega1, dt, y, s->u_prev);
            if (deso) dob_advance(&s->dob, nom, v->omega2, dt, before.x2h, before.x3h);
        }
    }
    return 0;
}

/* DESO-OFRBC (mode 1) or SESO-OFRBC (mode 2): ESO, DOB (mode 1), DSC law. */
static ControllerStatus sample_ofrbc(ControllerState *s, const Vars *v, int first, double y,
                                     double x1d, double dx1d, double *u, char *msg, size_t len) {
    NominalModel nom;
    nominal_init(&nom, v);
    if (!nominal_volumes_positive(&nom, y)) {
        check_report(msg, len,
               "angle_meas = %.16g: expected %.16g < angle_meas < %.16g rad (a nominal chamber "
               "volume is <= 0 outside, g3 undefined)",
               y, -nom.V01 / nom.D_A, nom.V02 / nom.D_A);
        return CONTROLLER_OUTSIDE_TRAVEL;
    }
    const int deso = v->mode == ControllerMode_DESO_OFRBC;
    if (first) s->eso.x1h = y;
    if (advance_observers(s, &nom, v, deso, y)) {
        check_report(msg, len, "the linearly implicit observer step met a singular matrix "
                     "I - h*J at x2_hat = %.16g (nominal parameters out of their physical range?)",
                     s->eso.x2h);
        return CONTROLLER_DIVERGED;
    }
    const double xe2h = deso ? s->dob.xe2h : 0.0;
    *u = dsc_law(&s->dsc, &nom, v, first, y, x1d, dx1d, &s->eso, xe2h);
    s->out.x2_hat = s->eso.x2h;
    s->out.x3_hat = s->eso.x3h;
    s->out.xe1_hat = s->eso.xe1h;
    s->out.xe2_hat = xe2h;
    return CONTROLLER_OK;
}

static int outputs_finite(const ControllerOutputs *o) {
    return isfinite(o->x2_hat) && isfinite(o->x3_hat) && isfinite(o->xe1_hat)
           && isfinite(o->xe2_hat);
}

ControllerStatus controller_sample(ControllerState *s, const Vars *v, double y, double x1d,
                                   double dx1d, char *msg, size_t len) {
    /* the declared input ranges keep e1 and every product of the laws finite (NaN fails
     * them too); model_advance checks them already, a direct caller is checked here */
    if (var_check_value(&VAR_TABLE[IDX_angle_meas], y, msg, len)
        || var_check_value(&VAR_TABLE[IDX_angle_ref], x1d, msg, len)
        || var_check_value(&VAR_TABLE[IDX_angle_ref_der], dx1d, msg, len))
        return CONTROLLER_BAD_INPUT;
    ControllerState n = *s; /* committed only on success */
    const int first = n.n_samples == 0;
    double u = 0.0;
    n.out = (ControllerOutputs){0};
    if (v->mode == ControllerMode_DESO_OFRBC || v->mode == ControllerMode_SESO_OFRBC) {
        const ControllerStatus status = sample_ofrbc(&n, v, first, y, x1d, dx1d, &u, msg, len);
        if (status != CONTROLLER_OK) return status;
    } else if (v->mode == ControllerMode_VF_PID) {
        u = pid_law(&n.pid, v, first, y, x1d, dx1d);
    } else {
        check_report(msg, len, "mode = %d: expected %d, %d or %d", v->mode, ControllerMode_DESO_OFRBC,
                     ControllerMode_SESO_OFRBC, ControllerMode_VF_PID);
        return CONTROLLER_BAD_INPUT;
    }
    if (isnan(u) || !outputs_finite(&n.out)) {
        check_report(msg, len,
               "pump_speed_cmd = %.16g, x2_hat = %.16g, x3_hat = %.16g, xe1_hat = %.16g, "
               "xe2_hat = %.16g at sample %llu: expected finite numbers (controller diverged)",
               u, n.out.x2_hat, n.out.x3_hat, n.out.xe1_hat, n.out.xe2_hat,
               (unsigned long long)n.n_samples);
        return CONTROLLER_DIVERGED;
    }
    u = clip(u, v->u_max);
    n.u_prev = u;
    n.n_samples += 1;
    n.out.pump_speed_cmd = u;
    if (v->command_delay == 1) { /* output the previous sample's command, hold this one */
        n.out.pump_speed_cmd = s->u_pending;
        n.u_pending = u;
    }
    n.out.e1 = y - x1d;
    *s = n;
    return CONTROLLER_OK;
}
