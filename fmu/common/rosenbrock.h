/* A small, allocation-free, error-controlled Rosenbrock integrator (RODAS4) for autonomous
 * systems dx/dt = f(x) of dimension n <= ROS_NMAX with an analytic Jacobian.  A non-autonomous
 * problem appends t as a state with dt/dt = 1.  See rosenbrock.c for the method and why. */
#ifndef VSPHS_ROSENBROCK_H
#define VSPHS_ROSENBROCK_H

#define ROS_NMAX 8

/* f = f(x); if jac != NULL also jac = df/dx, row-major n*n (jac[i*n + j] = df_i/dx_j).
 * Returns 0, or nonzero if x lies outside the domain of f (the step is then retried smaller). */
typedef int (*RosFun)(const void *ctx, const double *x, double *f, double *jac);

/* What to do with a step whose result x_new passed the error test: go on, take it and stop the
 * integration there (a regime of the model ends near x_new), or reject it and try half the step
 * (x_new lies beyond where the model's current form holds). */
typedef enum { ROS_CHECK_GO = 0, ROS_CHECK_STOP, ROS_CHECK_REJECT } RosCheckAction;
typedef RosCheckAction (*RosCheck)(const void *ctx, const double *x_new);

/* Where, as a fraction in (0, 1] of a step from x to x_new, f's first breakpoint between them
 * lies (a surface on which f is only C1, such as the corner of a smoothed valve law), from a
 * linear interpolation of the state; 1 if the step crosses none. */
typedef double (*RosLocate)(const void *ctx, const double *x, const double *x_new);

typedef struct RosProblem {
    RosFun fun;
    const void *ctx;
    int n;                /* dimension, 1..ROS_NMAX */
    int n_err;            /* the first n_err components enter the error norm, 1..n */
    int n_quad;           /* the last n_quad components are quadratures: no f_i depends on them
                           * (their Jacobian columns are 0), so only the leading n - n_quad
                           * block is factored; 0..n-1 */
    const double *scale;  /* nominal magnitude of each component: its absolute tolerance is atol*scale[i] */
    double rtol, atol;    /* error weight of component i: atol*scale[i] + rtol*|x_i| */
    long max_steps;       /* step attempts (accepted + rejected) allowed in one ros_integrate call */
    RosCheck check;       /* NULL, or called on each step that passed the error test (ctx as fun's) */
    RosLocate locate;     /* NULL, or f's breakpoints (ctx as fun's): a step that crosses one
                           * before 98 % of its length is retried to end 1 % of its length past
                           * it, whatever its error estimate: an accepted step spans a corner
                           * by at most 2 % of its length, unless two landings in a row fell
                           * short (the interpolation is linear) */
} RosProblem;

typedef enum {
    ROS_OK = 0,
    ROS_BAD_ARGS,         /* n, n_err, tolerances, scale or span out of range */
    ROS_MAX_STEPS,        /* max_steps attempts did not reach the end of the span */
    ROS_STEP_TOO_SMALL,   /* the step size fell below 10 eps * span */
    ROS_NONFINITE,        /* the state, f or the Jacobian is not finite */
    ROS_DOMAIN,           /* f refused an accepted state */
    ROS_STOPPED           /* check stopped the integration at res->t_reached < span (not an error) */
} RosStatus;

typedef struct RosResult {
    long steps, rejected; /* accepted and rejected steps in this call */
    double t_reached;     /* time reached within [0, span]; = span on success */
} RosResult;

/* Advances x from local time 0 to exactly span > 0.  *h_next is the proposed first step
 * (0 = choose one; a proposal below the floor 10*eps*span of this span is replaced by a fresh
 * estimate, so a tiny earlier span cannot make this one fail) and on return the proposal for
 * the next call.  On failure x holds the
 * last accepted state, at res->t_reached. */
RosStatus ros_integrate(const RosProblem *p, double *x, double span, double *h_next, RosResult *res);

/* The step sizes one call leaves for the next, for a span that starts where the last one ended
 * but whose inputs (held constant over each span) may have jumped there: h_next continues the
 * last call's step-size control; h_first is what the first step of the last call allowed (the
 * proposal after it, no growth after rejections), tried first, because an input jump starts a
 * fast transient in the stiff modes that the end of the last span did not see.  0 = none. */
typedef struct RosStepMemory {
    double h_next;   /* [s], >= 0 */
    double h_first;  /* [s], >= 0 */
} RosStepMemory;

/* As ros_integrate, starting with mem->h_first (else mem->h_next, else a fresh estimate; a value
 * below the floor 10*eps*span counts as none) and leaving both proposals in *mem. */
RosStatus ros_integrate_from(const RosProblem *p, double *x, double span, RosStepMemory *mem,
                             RosResult *res);

const char *ros_status_string(RosStatus s);

/* Dense LU with partial pivoting of the row-major n*n matrix a, in place: P a = L U with unit
 * lower L below the diagonal, U above it and 1/U_kk on it (so solves need no division).
 * Returns 0, or nonzero if a pivot is zero or not finite. */
int ros_lu(int n, double *a, int *piv);
/* Solves (LU) x = b in place, with the factors from ros_lu. */
void ros_lu_solve(int n, const double *lu, const int *piv, double *b);

#endif
