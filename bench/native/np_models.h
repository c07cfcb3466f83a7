/* The plain-C entry points of bench/native/<model>_np.c, which wrap each model without FMI, and
 * the master's communication points (vsphs.engine.execution.communication_points), for the benchmark
 * programs bench/native_loop.c and bench/plant_replay.c. */
#ifndef VSPHS_NP_MODELS_H
#define VSPHS_NP_MODELS_H

#include <math.h>
#include <stddef.h>

/* bench/native/plant_np.c */
void *np_plant_new(void);
void np_plant_free(void *p);
int np_plant_set(void *p, const char *name, double value);
const double *np_plant_real(void *p, const char *name);
int np_plant_init(void *p, char *msg, size_t len);
int np_plant_step(void *p, double pump_speed_cmd, double h, char *msg, size_t len);
long np_plant_internal_steps(void *p);
/* bench/native/controller_np.c */
void *np_controller_new(void);
void np_controller_free(void *c);
int np_controller_set(void *c, const char *name, double value);
const double *np_controller_real(void *c, const char *name);
int np_controller_init(void *c, double t0, char *msg, size_t len);
int np_controller_step(void *c, double y, double x1d, double dx1d, double t, double h,
                       char *msg, size_t len);
/* bench/native/reference_np.c */
void *np_reference_new(void);
void np_reference_free(void *r);
int np_reference_set(void *r, const char *name, double value);
const double *np_reference_real(void *r, const char *name);
int np_reference_init(void *r, double t0, char *msg, size_t len);
void np_reference_step(void *r, double t, double h);

/* Communication point k from t0: whole nanoseconds (t0_ns + k*h_ns)/1e9 when t0 and h are
 * whole nanoseconds, else t0 + k*h. */
static inline double np_point(double t0, double h, long k) {
    const double t0_ns = round(t0 * 1e9), h_ns = round(h * 1e9);
    if (h_ns > 0 && fabs(h_ns - h * 1e9) <= 1e-3 && fabs(t0_ns - t0 * 1e9) <= 1e-3)
        return (t0_ns + (double)k * h_ns) / 1e9;
    return t0 + (double)k * h;
}

#endif
