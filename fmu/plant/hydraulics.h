/* The plant of docs/model.md: variable-speed pump, hydraulic rotary actuator, gravitational
 * load, check valves V5/V6 and relief valves V3/V4, optional first-order motor lag.  Plain C,
 * no FMI dependency; parameters and inputs come from the plant's Vars (variables.def).
 *
 * Beyond the paper (README, "Modelling assumptions"): end stops at phi_min and phi_max, a contact
 * torque K_stop*ramp(d) + C_stop*onset(d)*ramp(speed into the stop) at penetration d (ramp
 * with width stop_smooth, onset the C1 step 3z^2 - 2z^3 over it; the damper never pulls); and
 * a vapour-release flow K_cav*ramp(p_cav - p_i) into a chamber below the cavitation pressure
 * p_cav, which keeps the pressures above p_cav - Q/K_cav instead of below absolute vacuum.
 *
 * State vector x[PLANT_NX]:
 *   X_PHI  phi  [rad]      actuator angle
 *   X_W    w    [rad/s]    actuator velocity
 *   X_P1   p1   [Pa]       chamber 1 pressure (gauge)
 *   X_P2   p2   [Pa]       chamber 2 pressure (gauge)
 *   X_WP   w_p  [rad/s]    actual pump speed; with tau_m = 0 it is set to sat(u, w_max) at the
 *                          start of each plant_advance and has derivative 0
 *   X_E    E    [J]        pump hydraulic energy, the integral of w_p*D_P*(p1 - p2)
 *
 * Tolerances: the integrator's error weight of state i is atol*PLANT_SCALE_i + rtol*|x_i|, so
 * atol is an absolute tolerance on the states divided by these nominal magnitudes:
 *   phi 1 rad, w 1 rad/s, p1 and p2 1e6 Pa, w_p 1e3 rad/s
 * (one unit of each is a typical operating magnitude: angles of order 1 rad, speeds of order
 * 1 rad/s, load pressures of 1..10 MPa, pump speeds of hundreds to thousands of rad/s).  E is
 * not error-controlled: it is a quadrature of the controlled states, its error follows theirs,
 * and it grows without bound, which would only loosen or (near E = 0) tighten steps for nothing.
 *
 * Valves use ramp(x) = 0 (x <= 0), x^2/(2*dp_smooth) (0 < x < dp_smooth), x - dp_smooth/2
 * beyond: a C1 corner, exactly zero while the valve is closed. */
#ifndef VSPHS_HYDRAULICS_H
#define VSPHS_HYDRAULICS_H

#include <stddef.h>

#include "vartable.h"

enum { X_PHI, X_W, X_P1, X_P2, X_WP, X_E, PLANT_NX };

#define PLANT_SCALE_PHI 1.0 /* rad */
#define PLANT_SCALE_W 1.0   /* rad/s */
#define PLANT_SCALE_P 1e6   /* Pa */
#define PLANT_SCALE_WP 1e3  /* rad/s */

/* plant_advance allows PLANT_MAX_STEPS_BASE + PLANT_MAX_STEPS_PER_S*min(h, 1 s) step attempts
 * (at most 1.1e6, a fraction of a second of wall time): no call can run away. */
#define PLANT_MAX_STEPS_BASE 100000L
#define PLANT_MAX_STEPS_PER_S 1e6

/* The integrator's memory between calls: plain numbers only, serialized with the FMU state. */
typedef struct PlantIntegrator {
    double h_next;     /* proposed next internal step [s], 0 = choose; >= 0 */
    double h_first;    /* proposed first internal step of the next call [s] (RosStepMemory), 0 = none; >= 0 */
    double n_steps;    /* accepted internal steps since initialization */
    double n_rejected; /* rejected internal steps since initialization */
    double last_steps; /* accepted internal steps in the last plant_advance call */
} PlantIntegrator;

/* The rules between parameters (each parameter's own range is declared in variables.def and
 * checked by vars_check_range): J_A + m*r_d^2 > 0, the end stops lie where both chamber
 * volumes are positive, phi_min < phi_max, phi_min <= phi0 <= phi_max, p_cav <= p_base <=
 * p_relief and p_tank < p_relief.  0 if they hold; else nonzero, and msg = "<name> = <value>:
 * expected <what>". */
int plant_check_params(const Vars *v, char *msg, size_t len);

/* Initial state: at rest at phi0; with init_equilibrium (tau_l = m*g*r_d + tau_ext)
 * p2 = p_base, p1 = p_base + tau_l/D_A for tau_l >= 0, the mirror image p1 = p_base,
 * p2 = p_base - tau_l/D_A for tau_l < 0, each capped at p_relief (a heavier load than the relief
 * valve holds starts to sink at once); else p1 = p2 = p_base; w_p = sat(pump_speed_cmd) if
 * tau_m = 0, else 0 (motor at rest); E = 0. */
void plant_initial_state(const Vars *v, double x[PLANT_NX]);

/* Advances x over a span h > 0 with the inputs in v (pump_speed_cmd, tau_ext) held constant,
 * ending exactly at the end of the span.  Returns 0, or nonzero with a message in msg (non-finite
 * input or state, chamber volume <= 0, step limit exceeded, step size too small); x then holds
 * the last accepted state. */
int plant_advance(const Vars *v, double x[PLANT_NX], double h, PlantIntegrator *integ, char *msg, size_t len);

/* Sets the output variables of v from x: angle, angle_meas (encoder, q = 2*pi/(4*encoder_ppr),
 * phi_meas = q*floor(phi/q + 0.5); encoder_ppr = 0: phi), velocity, p1, p2, pump_speed,
 * q_pump = D_P*w_p - C_t*(p1 - p2), pump_power = w_p*D_P*(p1 - p2), pump_energy = E. */
void plant_outputs(Vars *v, const double x[PLANT_NX]);

/* dx = f(x) with the inputs in v.  With tau_m = 0, dx[X_WP] = 0 (w_p is taken from x).
 * Outside the domain (a chamber volume <= 0) dx, and below jac, are NaN. */
void plant_rhs(const Vars *v, const double x[PLANT_NX], double dx[PLANT_NX]);

/* The pump speed the motor is driven to: sat(pump_speed_cmd, w_max) [rad/s]. */
double plant_motor_input(const Vars *v);

/* jac = df/dx, row-major PLANT_NX*PLANT_NX (jac[i*PLANT_NX + j] = df_i/dx_j), analytic. */
void plant_jacobian(const Vars *v, const double x[PLANT_NX], double jac[PLANT_NX * PLANT_NX]);

#endif
