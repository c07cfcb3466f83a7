#include "pid.h"

double pid_law(Pid *p, const Vars *v, int first, double y, double x1d, double dx1d) {
    const double e = x1d - y;
    p->I += v->Ts * e;
    const double D = first ? 0.0 : (e - p->e_prev) / v->Ts;
    p->e_prev = e;
    return v->KP * e + v->KI * p->I + v->KD * D + v->KV * dx1d;
}
