"""The observer's real dynamics: the eigenvalues of the default observer (ESO with the nominal
model's f2 and f3, and the DOB) linearized at 25 deg, at standstill and while moving, taken
from the C code's one-sample map (tests/c/observer_map.c) by central differences, against the
continuous observer's Jacobian written from docs/controller.md.  docs/controller.md reports
them ("The observer's real dynamics") and explains the slow mode; the held-step scenario
shows what it does (tests/study/test_held_step.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from observer_oracle import A_F, B, BETA, C_T, D_A, J, TS, V01, V02, W1, W2
import test_observer_oracle

Y = math.radians(25.0)


@pytest.fixture(scope="module")
def sample_map(tmp_path_factory):
    """controller_sample of the real sources as a map (tests/fmu/test_observer_oracle.py)."""
    return test_observer_oracle.build_sample_map(tmp_path_factory.mktemp("sample_map"))


def continuous_jacobian(x2h: float, v_s: float = 0.01) -> np.ndarray:
    """d/dX of docs/controller.md's ESO + DOB right-hand side, X = (x1h, x2h, x3h, xe1h, z2, xe2h),
    y and u held (y = 25 deg)."""
    G = BETA / (V01 + D_A * Y) + BETA / (V02 - D_A * Y)
    df2 = -B / J - (A_F / J) * (1.0 - math.tanh(x2h / v_s) ** 2) / v_s
    M = np.zeros((6, 6))
    M[0, :2] = -4 * W1, 1.0
    M[1, :3] = -6 * W1 ** 2, df2, 1.0
    M[2, :4] = -4 * W1 ** 3, -G * D_A ** 2 / J, -G * C_T, 1.0
    M[3, 0] = -W1 ** 4
    M[4, 1], M[4, 2], M[4, 4], M[4, 5] = df2 + 2 * W2, 1.0, -2 * W2, 1.0
    M[5, 1], M[5, 4] = W2 ** 2, -W2 ** 2
    return M


def map_eigenvalues(sample_map, x2h: float) -> np.ndarray:
    """Eigenvalues of the Jacobian of the C code's default sample (discretization 4, automatic
    sub-steps, DESO) with respect to the six observer states, by central differences (the law
    and the filters do not feed back into the observers within a sample).  At standstill the
    point is the observer's equilibrium with x2h = 0 (y = x1h = 25 deg, u = 0, every other
    state 0), so that the map is linearized about a constant trajectory on the friction's
    steepest point; moving, a state with x2h = 0.5 rad/s (the load's x3 = 33 rad/s^2,
    u_prev = 300 rad/s), where the friction's slope hardly changes within a sample.  Steps far
    inside each state's linear range (x2h: 1e-4*v_s against the friction's tanh)."""
    if x2h == 0.0:
        x0, u = np.array([Y, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), 0.0
    else:
        x0, u = np.array([Y, x2h, 33.0, -3000.0, x2h, -33.0, 0.0, 0.0]), 300.0
    d = np.array([1e-9, 1e-6, 1e-5, 1e-3, 1e-6, 1e-5])
    jac = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(8)
        e[j] = d[j]
        jac[:, j] = (sample_map(1, 4, 0, x0 + e, Y, Y, 0.0, u)[:6]
                     - sample_map(1, 4, 0, x0 - e, Y, Y, 0.0, u)[:6]) / (2 * d[j])
    return np.linalg.eigvals(jac)


def ros2_amplification(z: complex) -> complex:
    """R(z) of docs/controller.md's ROS2 step on y' = lambda*y, z = h*lambda, gamma = 1 + 1/sqrt(2):
    W*k1 = lambda*y, W*k2 = lambda*(y + h*k1) - 2*k1, y += h*(3*k1 + k2)/2 with W = 1 - gamma*z."""
    g = 1.0 + 1.0 / math.sqrt(2.0)
    k1 = z / (1.0 - g * z)                # h*k1 per unit y
    k2 = (z * (1.0 + k1) - 2.0 * k1) / (1.0 - g * z)
    return 1.0 + 0.5 * (3.0 * k1 + k2)


@pytest.mark.parametrize("x2h, expected", [
    # docs/controller.md's table: standstill, and moving at 0.5 rad/s (1/s)
    (0.0, [-30331.5, -744.24, -200.53, -50.0, -50.0, -0.0013807]),
    (0.5, [-625.30, -325.44 - 67.27j, -325.44 + 67.27j, -50.0, -50.0, -0.090509]),
])
def test_default_observer_modes(sample_map, x2h, expected):
    """The continuous observer's eigenvalues (docs/controller.md's Jacobian) are those the doc
    reports (to 0.1 %), and the C code's one-sample map has, for each, the amplification of 32
    ROS2 sub-steps, R(Ts*lambda/32)^32, to 1e-6 (the central differences' error is about 1e-8;
    the DOB's double pole at -50 is defective, so the differences resolve it only to about
    sqrt(1e-8) = 1e-4).  That amplification is within 2.5e-4 of the exact exp(Ts*lambda) for
    the moderate modes (ROS2's error at h*lambda = -0.023), equal to it for the slow mode
    (whose lambda = ln(mu)/Ts is recovered within 2 %), and 6e-11 for the stiff friction mode
    at standstill (exp(-30) = 7e-14): a mode an L-stable step damps at once."""
    lam = np.linalg.eigvals(continuous_jacobian(x2h))
    for want in expected:
        got = lam[np.argmin(np.abs(lam - want))]
        assert abs(got - want) <= 1e-3 * abs(want) + 0.02, (want, got)
    mu = map_eigenvalues(sample_map, x2h)
    for l in lam:
        target = ros2_amplification(TS * l / 32) ** 32
        got = mu[np.argmin(np.abs(mu - target))]
        assert abs(target - np.exp(TS * l)) < 2.5e-4, (l, target)
        if abs(l.real + 50.0) < 1.0:
            assert abs(got - target) < 1e-4, (l, got, target)
        else:
            assert abs(got - target) < 1e-6, (l, got, target)
        if abs(l) < 1.0:  # the slow mode
            assert abs(np.log(got.real) / TS - l.real) < 0.02 * abs(l.real), (l, got)
