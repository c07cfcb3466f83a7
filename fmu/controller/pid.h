/* VF-PID of docs/controller.md:
 *
 *   e = x1d - y;  I += Ts*e;  D = (e - e_prev)/Ts (0 at the first sample);  e_prev = e
 *   u = KP*e + KI*I + KD*D + KV*dx1d
 */
#ifndef VSPHS_PID_H
#define VSPHS_PID_H

#include "vartable.h"

typedef struct Pid {
    double I;       /* integral of e [rad*s] */
    double e_prev;  /* [rad] */
} Pid;

/* The unclipped command u [rad/s]; uses KP, KI, KD, KV, Ts of v. */
double pid_law(Pid *p, const Vars *v, int first, double y, double x1d, double dx1d);

#endif
