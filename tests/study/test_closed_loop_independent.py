"""An independent check of a closed-loop figure: case 2 with DESO-OFRBC at the default filters
and plant, with discretization 3 and one sub-step, computed once by the FMUs through the
project's master and once by a loop written here from the reference algorithms alone: the
controller of docs/controller.md (ESO, DOB, DSC law) with that discretization (a linearly
implicit Euler step of the observers,
its Jacobian by finite differences here rather than the C code's analytic one, and exact
zero-order-hold filters), and the plant integrated by scipy (tests/plant_reference.py).

The figure compared is the tracking error e = x1d - phi in degrees over the first 2 s (start,
first acceleration and the first pressure build-up), its maximum and its value at 2 s."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fmi_harness import REPO
from plant_reference import DEFAULT_PARAMS, encoder, initial_state, simulate_reference
from vsphs.study.master import System
from vsphs.study.paper import controller_mode
from vsphs.study.scenario import load_scenario

T_END = 2.0
TS = 1e-3
# case2_fast.toml: reference and load
OFFSET, AMP, OMEGA, T_RISE, MASS = math.radians(5.0), math.radians(20.0), 0.4 * math.pi, 1.0, 15.0
# the controller's defaults (fmu/controller/variables.def, Table 1)
K1, K2, K3, W1, W2, TAU1, TAU2, U_MAX, V_S = 80.0, 15.0, 30.0, 50.0, 50.0, 1.75e-3, 1.75e-3, 1e4, 0.01
J, D_A, B, A_F, BETA, C_T, V01, V02, D_P = 0.15, 5.8442e-6, 50.0, 45.0, 1.5e9, 4.267e-12, \
    1.25e-5, 2.27e-5, 0.1544e-7


def reference(t: float) -> tuple[float, float]:
    c, s, ex = math.cos(OMEGA * t), math.sin(OMEGA * t), math.exp(-t / T_RISE)
    return (OFFSET + AMP * (1 - c) * (1 - ex),
            AMP * (OMEGA * s * (1 - ex) + (1 - c) * ex / T_RISE))


def f2(x2: float) -> float:
    return -(B / J) * x2 - (A_F / J) * math.tanh(x2 / V_S)


def G(x1: float) -> float:
    return BETA / (V01 + D_A * x1) + BETA / (V02 - D_A * x1)


def f3(x1: float, x2: float, x3: float) -> float:
    return -G(x1) * (C_T * x3 + (D_A ** 2 / J) * x2)


def g3(x1: float) -> float:
    return G(x1) * D_A * D_P / J


def observers(X: np.ndarray, y: float, u: float) -> np.ndarray:
    """docs/controller.md and 2.2 as one system: X = x1h, x2h, x3h, xe1h, z2, xe2h."""
    x1h, x2h, x3h, xe1h, z2, xe2h = X
    e_o = y - x1h
    return np.array([x2h + 4 * W1 * e_o,
                     x3h + f2(x2h) + 6 * W1 ** 2 * e_o,
                     g3(y) * u + f3(y, x2h, x3h) + xe1h + 4 * W1 ** 3 * e_o,
                     W1 ** 4 * e_o,
                     x3h + f2(x2h) + xe2h + 2 * W2 * (x2h - z2),
                     W2 ** 2 * (x2h - z2)])


def implicit_step(X: np.ndarray, y: float, u: float) -> np.ndarray:
    """(I - Ts*J)*dX = Ts*f(X), J by central differences (steps far inside each state's
    linear range: x2h by 1e-5*v_s against the friction's tanh)."""
    f = observers(X, y, u)
    d = np.array([1e-9, 1e-5 * V_S, 1e-5, 1e-3, 1e-7, 1e-5])
    jac = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = d[j]
        jac[:, j] = (observers(X + e, y, u) - observers(X - e, y, u)) / (2 * d[j])
    return X + np.linalg.solve(np.eye(6) - TS * jac, TS * f)


def python_loop() -> tuple[np.ndarray, np.ndarray]:
    params = {**DEFAULT_PARAMS, "load_mass": MASS, "phi0": OFFSET}
    X = np.zeros(6)
    a1f = a2f = 0.0
    u_prev = 0.0
    n = int(round(T_END / TS))
    t_out, e_out = [0.0], [0.0]
    x = initial_state(params, 0.0)
    for k in range(n):
        t = k * TS
        y = float(encoder(np.array([x[0]]), 5000)[0])
        x1d, dx1d = reference(t)
        if k == 0:
            X[0] = y
        X = implicit_step(X, y, u_prev)
        x1h, x2h, x3h, xe1h, _z2, xe2h = X
        e1 = y - x1d
        a1 = dx1d - K1 * e1
        if k == 0:
            a1f = a1
        da1f = (a1 - a1f) / TAU1
        e2 = x2h - a1f
        a2 = -f2(x2h) - xe2h + da1f - K2 * e2 - e1
        if k == 0:
            a2f = a2
        da2f = (a2 - a2f) / TAU2
        e3 = x3h - a2f
        u = (-f3(y, x2h, x3h) - xe1h + da2f - K3 * e3 - e2) / g3(y)
        a1f += -math.expm1(-TS / TAU1) * (a1 - a1f)
        a2f += -math.expm1(-TS / TAU2) * (a2 - a2f)
        u = min(max(u, -U_MAX), U_MAX)
        u_prev = u
        res = simulate_reference(params, [t, t + TS], [u], x0=x, rtol=1e-9)
        x = np.array([res[s][-1] for s in ("phi", "w", "p1", "p2", "wp", "E")])
        t_out.append(t + TS)
        e_out.append(math.degrees(reference(t + TS)[0] - x[0]))
    return np.array(t_out), np.array(e_out)


@pytest.mark.slow
def test_case2_deso_error_agrees_with_an_independent_loop(fmu_dir):
    """The FMUs' error over the first 2 s of case 2 (DESO-OFRBC, defaults) against the loop
    above.  The two may differ by the plant FMU's tolerance (rtol 3e-6, atol 3e-7: about
    3e-7 rad = 1.7e-5 deg in the angle) carried through the loop; measured: 2.0e-7 deg at most.
    The bound 1e-4 deg is 6 times the plant's tolerance in the angle.  (Were a difference of
    that size to move the angle across an encoder step at one sample, the loops would part by
    a count, 0.018 deg, for a few ms: the bound would then have to be argued anew.)  A change of
    the law, the observers, the discretization or the plant moves the error by far more
    (tau1 = tau2 = 2 ms instead of 1.75 ms moves case 2's DESO M_e from 0.94 to 1.13 deg)."""
    sc = load_scenario(REPO / "scenarios" / "case2_fast.toml", fmu_dir=fmu_dir)
    with System(sc) as system:
        res = system.run(parameters={"controller.mode": controller_mode("deso"),
                                     "controller.discretization": 3,
                                     "controller.observer_substeps": 1}, progress=False)
    sel = res.time <= T_END + 1e-9
    e_fmu = np.degrees(res["reference.angle_ref"][sel] - res["plant.angle"][sel])
    t, e_py = python_loop()
    assert len(e_fmu) == len(e_py)
    assert np.abs(e_py).max() > 0.05  # the error is not trivially small
    assert abs(np.abs(e_fmu).max() - np.abs(e_py).max()) < 1e-4
    assert abs(e_fmu[-1] - e_py[-1]) < 1e-4
    assert np.abs(e_fmu - e_py).max() < 1e-4, np.abs(e_fmu - e_py).max()
