/* The ESO and the disturbance observer as one system of ordinary differential equations,
 * X = (x1h, x2h, x3h, xe1h, z2, xe2h), y and u held over a sample (docs/controller.md, paper
 * eqs. 10 and 25); SESO-OFRBC uses the first four states only.  Advanced by the two-stage
 * L-stable Rosenbrock method ROS2 (discretization 4, the default). */
#ifndef VSPHS_OBSERVERS_H
#define VSPHS_OBSERVERS_H

#include "dob.h"
#include "eso.h"
#include "nominal.h"

#define OBS_MAX 6

/* The observers over one sample: y and u held, so everything in the right-hand side but the
 * states is a constant of the sample, computed once by obs_model_init (the gains' products,
 * G(y), g3(y)*u).  n = 6 with the disturbance observer, 4 without. */
typedef struct ObsModel {
    const NominalModel *nom;
    double w1, w2;  /* bandwidths [rad/s] */
    double y, u;    /* held measured angle [rad] and command [rad/s] */
    int n;
    /* constants of the sample */
    double l1, l2, l3, l4; /* the ESO's gains 4*w1, 6*w1^2, 4*w1^3, w1^4 */
    double d1, d2;         /* the DOB's gains 2*w2, w2^2 */
    double G;              /* G(y) */
    double g3u;            /* g3(y)*u */
} ObsModel;

void obs_model_init(ObsModel *m, const NominalModel *nom, double w1, double w2, double y,
                    double u, int n);
void obs_rhs(const ObsModel *m, const double x[OBS_MAX], double f[OBS_MAX]);
void obs_jacobian(const ObsModel *m, const double x[OBS_MAX], double jac[OBS_MAX][OBS_MAX]);

/* steps ROS2 steps of length h (Verwer, Spee, Blom and Hundsdorfer's two-stage Rosenbrock
 * method, gamma = 1 + 1/sqrt(2)): with W = I - gamma*h*J(x),
 *   W*k1 = f(x),  W*k2 = f(x + h*k1) - 2*k1,  x += h*(3*k1 + k2)/2.
 * Second order for any Jacobian approximation of its form, L-stable: a linear mode lambda maps
 * to R(h*lambda) with |R| < 1 for every Re(lambda) < 0 and R -> 0 as h*lambda -> -infinity.
 * 1 if W is singular (eso, dob then hold the state of the last step that succeeded). */
int obs_advance_ros2(Eso *eso, Dob *dob, const ObsModel *m, double h, int steps);

#endif
