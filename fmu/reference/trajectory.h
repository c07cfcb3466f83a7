/* Reference trajectories x1d(t) [rad] with analytic dx1d [rad/s] and d2x1d [rad/s^2]:
 *
 *   shape 1  offset + A*(1 - cos(omega*t))*(1 - exp(-t/t_rise))          (paper, docs/metrics.md)
 *            for t >= 0, offset before (C2 at t = 0)
 *   shape 2  smooth step offset -> offset + A over [t_start, t_start + duration],
 *            quintic smoothstep 10s^3 - 15s^4 + 6s^5 (C2)
 *   shape 3  ramp offset -> offset + A over [t_start, t_start + duration], then hold.  Only C0:
 *            dx1d = A/duration on [t_start, t_start + duration), 0 elsewhere; d2x1d = 0
 *            (its Dirac impulses at the corners are left out)
 *   shape 4  offset + A*sin(omega*(t - t_start)) for t >= t_start, offset before (C0 at
 *            t_start: dx1d jumps from 0 to A*omega)
 *   shape 5  linear chirp offset + A*sin(phase), instantaneous frequency going linearly from
 *            omega to omega_end over [t_start, t_start + duration], held at omega_end after,
 *            phase continuous; offset before t_start
 *
 * A is amplitude.  At a corner the value right of it is returned. */
#ifndef VSPHS_TRAJECTORY_H
#define VSPHS_TRAJECTORY_H

#include <stddef.h>

#include "vartable.h"

/* out = {x1d, dx1d, d2x1d} at time t [s]. */
void trajectory_eval(const Vars *v, double t, double out[3]);

/* 0 if the parameters of v are usable, else 1 with msg = "<name> = <value>: expected <range>". */
int trajectory_check_params(const Vars *v, char *msg, size_t len);

#endif
