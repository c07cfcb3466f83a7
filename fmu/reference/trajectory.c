#include "trajectory.h"

#include <math.h>


static void set(double out[3], double x, double dx, double d2x) {
    out[0] = x;
    out[1] = dx;
    out[2] = d2x;
}

/* offset + A*c*r with c = 1 - cos(omega*t), r = 1 - exp(-t/t_rise) (product rule twice). */
static void paper(const Vars *v, double t, double out[3]) {
    const double w = v->omega, A = v->amplitude;
    const double c = 1.0 - cos(w * t), dc = w * sin(w * t), d2c = w * w * cos(w * t);
    const double ex = exp(-t / v->t_rise);
    const double r = 1.0 - ex, dr = ex / v->t_rise, d2r = -ex / (v->t_rise * v->t_rise);
    set(out, v->offset + A * c * r, A * (dc * r + c * dr), A * (d2c * r + 2.0 * dc * dr + c * d2r));
}

static void smooth_step(const Vars *v, double s, double out[3]) {
    const double A = v->amplitude, D = v->duration;
    const double s3 = s * s * s;
    set(out, v->offset + A * s3 * (10.0 - 15.0 * s + 6.0 * s * s),
        A * 30.0 * s * s * (1.0 - s) * (1.0 - s) / D,
        A * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (D * D));
}

static void ramp(const Vars *v, double s, double out[3]) {
    set(out, v->offset + v->amplitude * s, s < 1.0 ? v->amplitude / v->duration : 0.0, 0.0);
}

static void sine(const Vars *v, double tau, double out[3]) {
    const double w = v->omega, A = v->amplitude;
    set(out, v->offset + A * sin(w * tau), A * w * cos(w * tau), -A * w * w * sin(w * tau));
}

/* phase(tau) = omega*tau + (omega_end - omega)*tau^2/(2*duration) up to duration, then linear. */
static void chirp(const Vars *v, double tau, double out[3]) {
    const double A = v->amplitude, D = v->duration;
    const double rate = tau < D ? (v->omega_end - v->omega) / D : 0.0; /* d(frequency)/dt */
    const double phase = tau < D ? v->omega * tau + 0.5 * rate * tau * tau
                                 : 0.5 * (v->omega + v->omega_end) * D + v->omega_end * (tau - D);
    const double freq = tau < D ? v->omega + rate * tau : v->omega_end;
    set(out, v->offset + A * sin(phase), A * freq * cos(phase),
        -A * freq * freq * sin(phase) + A * rate * cos(phase));
}

static double unit_interval(double x) {
    return x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x);
}

void trajectory_eval(const Vars *v, double t, double out[3]) {
    const double tau = t - v->t_start;
    switch (v->shape) {
    case TrajectoryShape_PAPER:
        if (t >= 0.0) paper(v, t, out);
        else set(out, v->offset, 0.0, 0.0);
        break;
    case TrajectoryShape_SMOOTH_STEP: smooth_step(v, unit_interval(tau / v->duration), out); break;
    case TrajectoryShape_RAMP:
        if (tau >= 0.0) ramp(v, unit_interval(tau / v->duration), out);
        else set(out, v->offset, 0.0, 0.0);
        break;
    case TrajectoryShape_SINE:
        if (tau >= 0.0) sine(v, tau, out);
        else set(out, v->offset, 0.0, 0.0);
        break;
    case TrajectoryShape_CHIRP:
        if (tau >= 0.0) chirp(v, tau, out);
        else set(out, v->offset, 0.0, 0.0);
        break;
    default: set(out, NAN, NAN, NAN); break;
    }
}
