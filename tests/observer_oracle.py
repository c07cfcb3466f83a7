"""The oracle of the controller's observers, written from docs/controller.md alone (not from the
C code): the paper's ESO (eq. 10) and disturbance observer (eq. 25) integrated as ordinary
differential equations by scipy over one sample with y and u held, then the dynamic-surface
law and its filters.  Used by tests/fmu/test_observer_oracle.py (one sample against the C
code) and tests/study/test_closed_loop_oracle.py (a closed loop against the FMUs)."""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

# docs/controller.md, "Defaults": gains, bandwidths, nominal parameters (Table 1), limits
K1, K2, K3, W1, W2, U_MAX = 80.0, 15.0, 30.0, 50.0, 50.0, 1e4
J, D_A, B, A_F, BETA, C_T, V01, V02, D_P = 0.15, 5.8442e-6, 50.0, 45.0, 1.5e9, 4.267e-12, \
    1.25e-5, 2.27e-5, 0.1544e-7
TS = 1e-3
# filters deliberately unequal, so that exchanging them shows
TAU1, TAU2 = 3e-3, 1.5e-3


def f2(x2: float, v_s: float) -> float:
    return -(B / J) * x2 - (A_F / J) * math.tanh(x2 / v_s)


def G(x1: float) -> float:
    return BETA / (V01 + D_A * x1) + BETA / (V02 - D_A * x1)


def f3(x1: float, x2: float, x3: float) -> float:
    return -G(x1) * (C_T * x3 + (D_A ** 2 / J) * x2)


def g3(x1: float) -> float:
    return G(x1) * D_A * D_P / J


def observer_rhs(X: np.ndarray, y: float, u: float, deso: bool, v_s: float) -> np.ndarray:
    """docs/controller.md: ESO (x1h, x2h, x3h, xe1h) and, for DESO, DOB (z2, xe2h)."""
    x1h, x2h, x3h, xe1h = X[:4]
    e_o = y - x1h
    d = [x2h + 4 * W1 * e_o,
         x3h + f2(x2h, v_s) + 6 * W1 ** 2 * e_o,
         g3(y) * u + f3(y, x2h, x3h) + xe1h + 4 * W1 ** 3 * e_o,
         W1 ** 4 * e_o]
    if deso:
        z2, xe2h = X[4:6]
        d += [x3h + f2(x2h, v_s) + xe2h + 2 * W2 * (x2h - z2), W2 ** 2 * (x2h - z2)]
    return np.array(d)


def integrate_observers(X: np.ndarray, y: float, u: float, deso: bool, v_s: float,
                        method: str) -> np.ndarray:
    n = 6 if deso else 4
    atol = np.array([1e-14, 1e-12, 1e-10, 1e-7, 1e-12, 1e-10])[:n]
    sol = solve_ivp(lambda t, x: observer_rhs(x, y, u, deso, v_s), (0.0, TS), X[:n],
                    method=method, rtol=1e-12 if method == "DOP853" else 1e-10, atol=atol)
    assert sol.success, sol.message
    out = X.copy()
    out[:n] = sol.y[:, -1]
    return out


def law(X: np.ndarray, y: float, x1d: float, dx1d: float, deso: bool, v_s: float,
        exact_filters: bool, tau1: float = TAU1, tau2: float = TAU2) -> tuple[float, float, float]:
    """docs/controller.md's law on the new estimates X (with the filters a1f, a2f = X[6:8]
    from before the sample): (clipped u, a1f and a2f after the sample)."""
    x1h, x2h, x3h, xe1h, _z2, xe2h, a1f, a2f = X
    xe2h = xe2h if deso else 0.0
    e1 = y - x1d
    a1 = dx1d - K1 * e1
    da1f = (a1 - a1f) / tau1
    e2 = x2h - a1f
    a2 = -f2(x2h, v_s) - xe2h + da1f - K2 * e2 - e1
    da2f = (a2 - a2f) / tau2
    e3 = x3h - a2f
    u = (-f3(y, x2h, x3h) - xe1h + da2f - K3 * e3 - e2) / g3(y)
    if exact_filters:  # tau*daf/dt = a - af over Ts with a held
        a1f_new = a1 + (a1f - a1) * math.exp(-TS / tau1)
        a2f_new = a2 + (a2f - a2) * math.exp(-TS / tau2)
    else:
        a1f_new, a2f_new = a1f + TS * da1f, a2f + TS * da2f
    return min(max(u, -U_MAX), U_MAX), a1f_new, a2f_new


def oracle_sample(X, y, x1d, dx1d, u_prev, deso, v_s, exact_filters, method="DOP853"):
    Xn = integrate_observers(np.asarray(X, float), y, u_prev, deso, v_s, method)
    u, a1f, a2f = law(Xn, y, x1d, dx1d, deso, v_s, exact_filters)
    return np.array([*Xn[:6], a1f, a2f, u])
