"""The controller FMU (vsphs_controller) against docs/controller.md and docs/interface.md, through fmpy.

An independent Python implementation of docs/controller.md's "One sample, in this order" (`SpecController`)
and an independent simulation of docs/controller.md's nominal model (`NominalPlant`) are the references.
Round-off bounds use eps = 2**-52; every bound says where it comes from.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from fmi_harness import FMICallException, Instance
from vsphs.study.enumerations import ControllerMode, ObserverDiscretization

pytestmark = pytest.mark.usefixtures("fmu_dir")  # skipped, with the reason, if not built

EPS = float(np.finfo(float).eps)
OUTPUTS = ("pump_speed_cmd", "x2_hat", "x3_hat", "xe1_hat", "xe2_hat", "e1")


# This module checks docs/controller.md's per-sample algorithm (forward Euler, the reference algorithm),
# which the FMU runs with discretization = 1 and the reference filters; the default discretization
# (4) and option 3 have their tests in test_discretization.py and test_observer_oracle.py.  Every instance here starts from these.
REFERENCE_ALGORITHM = {"discretization": ObserverDiscretization.REFERENCE_EULER, "observer_substeps": 1,
                       "tau1": 2e-3, "tau2": 2e-3}


def defaults() -> dict:
    """The controller's parameters at their modelDescription start values, with the reference algorithm (discretization 1, tau = 2 ms)."""
    inst = Instance("vsphs_controller")
    p = {v.name: (int(v.start) if v.type == "Integer" else float(v.start))
         for v in inst.md.modelVariables if v.causality == "parameter"}
    inst.free()
    return {**p, **REFERENCE_ALGORITHM}


DEFAULTS = defaults()


# --------------------------------------------------------------------------- references

class SpecController:
    """docs/controller.md, "One sample", written from the documented algorithm (not from the C code).

    `wrong` names one deliberate deviation from the order (used to show that the comparison
    detects it).  `mag` holds, after each sample, the sum of the magnitudes of the terms that
    make up each output, for round-off bounds."""

    WRONG = ("dob_after_eso", "dsc_before_eso", "xe2_before_dob", "no_filter_init",
             "no_x1h_init", "unclipped_u_prev")

    def __init__(self, p: dict, wrong: str | None = None):
        self.p, self.wrong = dict(p), wrong
        self.x1h = self.x2h = self.x3h = self.xe1h = 0.0  # ESO
        self.z2 = self.xe2h = 0.0                         # DOB
        self.a1f = self.a2f = 0.0                         # DSC filters
        self.I = self.e_prev = 0.0                        # PID
        self.u_prev = self.u_prev_unclipped = 0.0
        self.first = True
        self.mag: dict[str, float] = {}

    # nominal model of docs/controller.md (J = nom_J_A)
    def f2(self, x2):
        p = self.p
        J = p["nom_J_A"]
        return -(p["nom_B"] / J) * x2 - (p["nom_A_f"] / J) * math.tanh(x2 / p["v_s"])

    def G(self, x1):
        p = self.p
        return (p["nom_beta_e"] / (p["nom_V01"] + p["nom_D_A"] * x1)
                + p["nom_beta_e"] / (p["nom_V02"] - p["nom_D_A"] * x1))

    def f3(self, x1, x2, x3):
        p = self.p
        return -self.G(x1) * (p["nom_C_t"] * x3 + (p["nom_D_A"] ** 2 / p["nom_J_A"]) * x2)

    def f3_mag(self, x1, x2, x3):
        p = self.p
        return self.G(x1) * (abs(p["nom_C_t"] * x3) + abs(p["nom_D_A"] ** 2 / p["nom_J_A"] * x2))

    def g3(self, x1):
        p = self.p
        return self.G(x1) * (p["nom_D_A"] * p["nom_D_P"] / p["nom_J_A"])

    def _observers(self, y, dt, u):
        """One forward-Euler step of dt of the ESO (2.1) and, for DESO, the DOB (2.2)."""
        p, w1, w2 = self.p, self.p["omega1"], self.p["omega2"]
        x1h, x2h, x3h, xe1h = self.x1h, self.x2h, self.x3h, self.xe1h
        e_o = y - x1h
        d_x1h = x2h + 4 * w1 * e_o
        d_x2h = x3h + self.f2(x2h) + 6 * w1 ** 2 * e_o
        d_x3h = self.g3(y) * u + self.f3(y, x2h, x3h) + xe1h + 4 * w1 ** 3 * e_o
        d_xe1h = w1 ** 4 * e_o
        self.mag = {
            "x2_hat": abs(x2h) + dt * (abs(x3h) + abs(self.f2(x2h)) + 6 * w1 ** 2 * abs(e_o)),
            "x3_hat": abs(x3h) + dt * (abs(self.g3(y) * u) + self.f3_mag(y, x2h, x3h)
                                       + abs(xe1h) + 4 * w1 ** 3 * abs(e_o)),
            "xe1_hat": abs(xe1h) + dt * w1 ** 4 * abs(e_o),
        }
        self.x1h, self.x2h = x1h + dt * d_x1h, x2h + dt * d_x2h
        self.x3h, self.xe1h = x3h + dt * d_x3h, xe1h + dt * d_xe1h
        if p["mode"] == 1:
            # with the ESO estimates from before this update (docs/controller.md)
            b2, b3 = (self.x2h, self.x3h) if self.wrong == "dob_after_eso" else (x2h, x3h)
            z2, xe2h = self.z2, self.xe2h
            self.z2 = z2 + dt * (b3 + self.f2(b2) + xe2h + 2 * w2 * (b2 - z2))
            self.xe2h = xe2h + dt * (w2 ** 2 * (b2 - z2))
            self.mag["xe2_hat"] = abs(xe2h) + dt * w2 ** 2 * (abs(b2) + abs(z2))
        return x2h, x3h, xe1h

    def sample(self, y: float, x1d: float, dx1d: float) -> tuple[float, ...]:
        p, Ts = self.p, self.p["Ts"]
        if p["mode"] in (1, 2):
            if self.first and self.wrong != "no_x1h_init":
                self.x1h = y
            u_eso = self.u_prev_unclipped if self.wrong == "unclipped_u_prev" else self.u_prev
            xe2h_before = self.xe2h
            n = p.get("observer_substeps", 1)
            for i in range(n):
                old = self._observers(y, Ts / n, u_eso)
                if i == 0:
                    x2h_old, x3h_old, xe1h_old = old
            if self.wrong == "dsc_before_eso":
                x2h, x3h, xe1h = x2h_old, x3h_old, xe1h_old
            else:
                x2h, x3h, xe1h = self.x2h, self.x3h, self.xe1h  # the new estimates
            if p["mode"] == 1:
                xe2h = xe2h_before if self.wrong == "xe2_before_dob" else self.xe2h
            else:
                xe2h = 0.0
                self.mag["xe2_hat"] = 0.0
            k1, k2, k3 = p["k1"], p["k2"], p["k3"]
            init = self.first and self.wrong != "no_filter_init"
            e1 = y - x1d
            a1 = dx1d - k1 * e1
            if init:
                self.a1f = a1
            da1f = (a1 - self.a1f) / p["tau1"]
            e2 = x2h - self.a1f
            a2 = -self.f2(x2h) - xe2h + da1f - k2 * e2 - e1
            if init:
                self.a2f = a2
            da2f = (a2 - self.a2f) / p["tau2"]
            e3 = x3h - self.a2f
            g3 = self.g3(y)
            u = (-self.f3(y, x2h, x3h) - xe1h + da2f - k3 * e3 - e2) / g3
            self.mag["pump_speed_cmd"] = (self.f3_mag(y, x2h, x3h) + abs(xe1h) + abs(da2f)
                                          + abs(k3 * e3) + abs(e2)) / abs(g3)
            self.a1f += Ts * da1f
            self.a2f += Ts * da2f
            estimates = (x2h, x3h, xe1h, xe2h)
        else:
            e = x1d - y
            self.I += Ts * e
            D = 0.0 if self.first else (e - self.e_prev) / Ts
            self.e_prev = e
            terms = (p["KP"] * e, p["KI"] * self.I, p["KD"] * D, p["KV"] * dx1d)
            u = terms[0] + terms[1] + terms[2] + terms[3]
            self.mag = {"pump_speed_cmd": sum(abs(x) for x in terms),
                        "x2_hat": 0.0, "x3_hat": 0.0, "xe1_hat": 0.0, "xe2_hat": 0.0}
            estimates = (0.0, 0.0, 0.0, 0.0)
        self.u_prev_unclipped = u
        u = min(max(u, -p["u_max"]), p["u_max"])
        self.u_prev = u
        self.first = False
        return (u, *estimates, y - x1d)


def nominal_G(p, x1):
    return (p["nom_beta_e"] / (p["nom_V01"] + p["nom_D_A"] * x1)
            + p["nom_beta_e"] / (p["nom_V02"] - p["nom_D_A"] * x1))


class NominalPlant:
    """docs/controller.md's design model with constant disturbances, integrated by classical RK4:

        dx1 = x2,  dx2 = x3 + f2(x2) + d1,  dx3 = g3(x1)*u + f3(x1, x2, x3) + d2

    with f2, f3, g3 from the controller's nom_* parameters and v_s (J = nom_J_A)."""

    def __init__(self, p: dict, d1: float, d2: float, x1: float):
        J = p["nom_J_A"]
        self.B_J, self.Af_J, self.v_s = p["nom_B"] / J, p["nom_A_f"] / J, p["v_s"]
        self.DA2_J, self.DADP_J = p["nom_D_A"] ** 2 / J, p["nom_D_A"] * p["nom_D_P"] / J
        self.p, self.C_t, self.d1, self.d2 = p, p["nom_C_t"], d1, d2
        self.x = (x1, 0.0, 0.0)  # at rest, no load pressure

    def rhs(self, x1, x2, x3, u):
        G = nominal_G(self.p, x1)
        return (x2,
                x3 - self.B_J * x2 - self.Af_J * math.tanh(x2 / self.v_s) + self.d1,
                G * self.DADP_J * u - G * (self.C_t * x3 + self.DA2_J * x2) + self.d2)

    def advance(self, u: float, T: float, n: int) -> None:
        """n RK4 steps of T/n with u held (zero-order hold)."""
        h = T / n
        x1, x2, x3 = self.x
        f = self.rhs
        for _ in range(n):
            k1 = f(x1, x2, x3, u)
            k2 = f(x1 + h / 2 * k1[0], x2 + h / 2 * k1[1], x3 + h / 2 * k1[2], u)
            k3 = f(x1 + h / 2 * k2[0], x2 + h / 2 * k2[1], x3 + h / 2 * k2[2], u)
            k4 = f(x1 + h * k3[0], x2 + h * k3[1], x3 + h * k3[2], u)
            x1 += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            x2 += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            x3 += h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        self.x = (x1, x2, x3)


def error_matrix(p: dict, x1: float, x2: float) -> np.ndarray:
    """Linearized continuous error dynamics of ESO (2.1) + DOB (2.2) at (x1, x2), y = x1.

    Errors e1 = x1 - x1h, e2 = x2 - x2h, e3 = (x3 + d1) - x3h, e4 = (d2 + G*C_t*d1) - xe1h,
    n1 = z2 - x2, n2 = xe2h (targets derived in test_observers_converge_at_rest).  With
    a = f2'(x2), b = G*D_A^2/J, c = G*C_t, subtracting 2.1 from the model (the g3*u terms cancel):
        e1' = -4w1 e1 + e2,  e2' = -6w1^2 e1 + a e2 + e3,  e3' = -4w1^3 e1 - b e2 - c e3 + e4,
        e4' = -w1^4 e1,  n1' = -(a + 2w2) e2 - e3 - 2w2 n1 + n2,  n2' = -w2^2 (e2 + n1).
    The ESO block (first four) does not depend on the DOB; the DOB block has poles -w2, -w2."""
    J, w1, w2 = p["nom_J_A"], p["omega1"], p["omega2"]
    G = nominal_G(p, x1)
    a = -(p["nom_B"] + p["nom_A_f"] / (p["v_s"] * math.cosh(x2 / p["v_s"]) ** 2)) / J
    b, c = G * p["nom_D_A"] ** 2 / J, G * p["nom_C_t"]
    return np.array([
        [-4 * w1, 1, 0, 0, 0, 0],
        [-6 * w1 ** 2, a, 1, 0, 0, 0],
        [-4 * w1 ** 3, -b, -c, 1, 0, 0],
        [-w1 ** 4, 0, 0, 0, 0, 0],
        [0, -(a + 2 * w2), -1, 0, -2 * w2, 1],
        [0, -w2 ** 2, 0, 0, -w2 ** 2, 0],
    ], dtype=float)


def slowest_mode(A: np.ndarray):
    """(eigenvalue, right eigenvector, left eigenvector) of the eigenvalue nearest 0."""
    lam, V = np.linalg.eig(A)
    i = int(np.argmax(lam.real))
    lamL, W = np.linalg.eig(A.T)
    j = int(np.argmin(abs(lamL - lam[i])))
    return lam[i], V[:, i], W[:, j]


# --------------------------------------------------------------------------- FMU drivers

def fmu_run(p_set: dict, y, x1d, dx1d, div: int = 1, start: float = 0.0,
            accumulate: bool = False, block: int = 1):
    """Outputs after each sample: inputs y[k], x1d[k], dx1d[k] held over [k, k + block)*Ts,
    communication steps h = block*Ts/div; t = start + j*h, or t += h if `accumulate`.  Returns
    one row of OUTPUTS per communication step that ends a block (when div == 1: every
    block*Ts) as an array."""
    inst = Instance("vsphs_controller").init(start_time=start, **{**REFERENCE_ALGORITHM, **p_set})
    Ts = inst.get("Ts")
    h = block * Ts / div
    rows, t = [], start
    for j in range(len(y) // block * div):
        k = (j // div) * block
        inst.set(angle_meas=y[k], angle_ref=x1d[k], angle_ref_der=dx1d[k])
        if not accumulate:
            t = start + j * h
        inst.slave.doStep(t, h)
        t = t + h
        if j % div == div - 1:
            rows.append(inst.get_reals(OUTPUTS))
    inst.free()
    return np.array(rows)


def seeded_inputs(n: int, seed: int, Ts: float = 1e-3, noise: float = 3e-4):
    """A smooth reference inside the travel and a measured angle around it: y - x1d is a
    bounded random walk plus white noise (seeded)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * Ts
    x1d = 0.3 + 0.2 * np.sin(2.0 * t) + 0.05 * np.sin(7.3 * t + 1.0)
    dx1d = 0.4 * np.cos(2.0 * t) + 0.365 * np.cos(7.3 * t + 1.0)
    y = x1d + 1e-3 * np.tanh(np.cumsum(rng.standard_normal(n)) / 10) \
        + noise * rng.standard_normal(n)
    return y, x1d, dx1d


# --------------------------------------------------------------------------- 2. observers

REST = dict(d1=-5.0, d2=100.0, x1=0.0872665, v_s=1.0)


def closed_loop(p_set: dict, d1: float, d2: float, x1_0: float, T: float,
                ref=lambda t: (0.0872665, 0.0), substeps: int = 10):
    """The controller FMU closing the loop around NominalPlant: at each sample t_k the FMU
    reads the exact angle x1(t_k) (no quantization) and the reference; its clipped command is
    held over [t_k, t_k + Ts] while the plant is integrated with `substeps` RK4 steps.
    Returns time, plant states and FMU outputs per sample (before the plant step)."""
    p = {**DEFAULTS, **p_set}
    Ts = p["Ts"]
    inst = Instance("vsphs_controller").init(**{**REFERENCE_ALGORITHM, **p_set})
    plant = NominalPlant(p, d1, d2, x1_0)
    n = int(round(T / Ts))
    t = np.arange(n) * Ts
    X = np.empty((n, 3))
    Y = np.empty((n, len(OUTPUTS)))
    for k in range(n):
        X[k] = plant.x
        r, dr = ref(t[k])
        inst.set(angle_meas=plant.x[0], angle_ref=r, angle_ref_der=dr)
        inst.slave.doStep(t[k], Ts)
        Y[k] = inst.get_reals(OUTPUTS)
        plant.advance(Y[k, 0], Ts, substeps)
    inst.free()
    return p, t, X, Y


def estimate_errors(p, d1, d2, X, Y):
    """Columns: x2 - x2h, (x3 + d1) - x3h, (d2 + G(x1)*C_t*d1) - xe1h, 0 - xe2h, e1 (all
    sampled at the instant whose sample produced the estimate; the ESO output after the
    sample at t_k is its estimate for t_{k+1}, so states are taken one sample later)."""
    x1, x2, x3 = X[1:, 0], X[1:, 1], X[1:, 2]
    Xe = d2 + nominal_G(p, x1) * p["nom_C_t"] * d1
    return np.column_stack([x2 - Y[:-1, 1], x3 + d1 - Y[:-1, 2], Xe - Y[:-1, 3],
                            -Y[:-1, 4], Y[:-1, 5]])


@pytest.fixture(scope="module")
def rest_mode():
    p = {**DEFAULTS, "v_s": REST["v_s"]}
    lam, v, w = slowest_mode(error_matrix(p, REST["x1"], 0.0))
    return p, lam, v, w


def test_error_dynamics_premises(rest_mode):
    """The premises of the convergence tests, from the linearized error dynamics
    (error_matrix): (a) at the default v_s = 0.01 the forward-Euler observer is unstable at
    rest: f2'(0) = -(B + A_f/v_s)/J, Ts*|f2'(0)| = 30.3 >> 2, and I + Ts*A has a spectral
    radius > 1 (the FMU warns about it, see test_warns_when_the_euler_observer_is_unstable);
    at v_s = 1 rad/s, Ts*|f2'(0)| = 0.63 < 2 and the spectral radius is < 1.  (c) The ESO's error
    poles are not at -omega1: the nominal terms G*C_t (about 780 1/s here), G*D_A^2/J and B/J
    enter the error dynamics, and the slowest pole is real and slow (-0.04 to -0.1 1/s)."""
    p, lam, _v, _w = rest_mode
    Ts = p["Ts"]
    for v_s, unstable in ((0.01, True), (1.0, False)):
        A = error_matrix({**p, "v_s": v_s}, REST["x1"], 0.0)
        slope = Ts * (p["nom_B"] + p["nom_A_f"] / v_s) / p["nom_J_A"]
        rho = max(abs(np.linalg.eigvals(np.eye(6) + Ts * A)))
        assert (slope > 2) == unstable and (rho > 1) == unstable, (v_s, slope, rho)
    assert abs(lam.imag) == 0 and -0.1 < lam.real < -0.04, lam
    # (c) the ESO block's four poles (here -0.052, -233 and -690 +- 187j 1/s) lie far from
    # -omega1 = -50: the slowest below omega1/100, the others beyond 4*omega1; the DOB's two
    # are at -omega2 (a double root, computed to about sqrt(eps) times the matrix norm, ~1e3:
    # 1e-4 relative is ample)
    full = error_matrix(p, REST["x1"], 0.0)
    eso = np.sort(np.abs(np.linalg.eigvals(full[:4, :4])))
    assert eso[0] < p["omega1"] / 100 and eso[1] > 4 * p["omega1"], eso
    dob = np.linalg.eigvals(full[4:, 4:])
    assert np.allclose(dob, -p["omega2"], rtol=1e-4, atol=0), dob


def run_rest(T):
    d1, d2 = REST["d1"], REST["d2"]
    x1d = REST["x1"]
    p, t, X, Y = closed_loop({"mode": ControllerMode.DESO_OFRBC, "v_s": REST["v_s"]}, d1, d2, x1d, T,
                             ref=lambda _t: (x1d, 0.0))
    return p, t, estimate_errors(p, d1, d2, X, Y), X, Y


@pytest.fixture(scope="module")
def rest_short():
    return run_rest(13.0)


def test_observer_error_decays_at_the_predicted_rate(rest_mode, rest_short):
    """DESO (mode 1) on docs/controller.md's nominal model at rest, constant setpoint, exact angle, known
    constant d1 = -5 rad/s^2 (mismatched) and d2 = 100 rad/s^3 (matched); v_s = 1 rad/s in both
    the controller and the model (at 0.01 the Euler observer chatters at rest, see
    test_error_dynamics_premises).

    After the fast modes have died (the next-slowest observer pole is about -233 1/s, the DSC
    loop's are set by k1, k2, k3 = 80, 15, 30 1/s: gone after 2 s) every estimation error, and
    the tracking error e1 (0 at the fixed point) with them, decays as exp(lambda*t), lambda the
    slowest eigenvalue of the linearized error dynamics (error_matrix, computed here, about
    -0.052 1/s).  Between t = 2 s and 12 s each error's ratio must be exp(10*lambda) within
    2 %.  Where the 2 % comes from: the forward-Euler map's eigenvalue 1 + Ts*lambda gives the
    rate ln(1 + Ts*lambda)/Ts, a relative shift Ts*|lambda|/2 = 3e-5; the linearization errors
    scale with the excursion (|x2| < 0.01 rad/s against v_s = 1: below 1e-4); the
    one-sample-delayed command u_prev couples the loop to the error by O(Ts*|lambda|).  2 %
    leaves a wide margin over these; a wrong fixed point (a target off by more than 2 % of the
    error at 12 s) or a wrong rate fails it."""
    _p, lam, _v, _w = rest_mode
    _p, t, E, _X, _Y = rest_short
    ka, kb = int(round(2.0 / 1e-3)), int(round(12.0 / 1e-3))
    expected = math.exp(lam.real * (t[kb] - t[ka]))
    for i, name in enumerate(("x2_hat", "x3_hat", "xe1_hat", "xe2_hat", "e1")):
        ratio = E[kb, i] / E[ka, i]
        assert ratio == pytest.approx(expected, rel=0.02), (name, ratio, expected)


@pytest.mark.slow
def test_observers_converge_at_rest(rest_mode):
    """Fixed point of the observers at rest, from docs/controller.md with every derivative set to
    zero (the forward-Euler discretization x+ = x + Ts*F(x) has the same fixed points,
    F(x) = 0), with the model's steady state x2 = 0, x3 = -d1 (from dx2 = 0, f2(0) = 0):
      dxe1h = 0: e_o = 0, x1h = y;   dx1h = 0: x2h = 0 = x2;
      dx2h = 0: x3h = -f2(0) = 0 = x3 + d1 (the ESO's x2 equation has no d1: x3h is the
      lumped x3 + d1);
      dx3h = 0: xe1h = -g3*u - f3(y, 0, x3h) = -g3*u + G*C_t*x3h, and the model's dx3 = 0 gives
      g3*u = G*C_t*x3 - d2, so xe1h = d2 + G(x1)*C_t*d1 (lumped matched disturbance);
      dxe2h = 0: z2 = x2h;  dz2 = 0: xe2h = -x3h - f2(x2h) = 0 (the DOB sees no d1 at all).
    Same setting as test_observer_error_decays_at_the_predicted_rate, run for 8 slowest time
    constants (e^-8 = 3.4e-4).  Bound: the initial error e(0) (x1h = y, every other estimate 0:
    e3(0) = x3(0) + d1 = d1, e4(0) = d2 + G*C_t*d1) projected on the slow mode with the left
    eigenvector w gives its amplitude c = (w.e(0))/(w.v); at T each error must be within
    30*|c*v_i|*exp(lambda*T), the factor 30 for the nonlinear start-up transient (plant
    accelerating, clipping) that the linear projection ignores.  For xe1h this is about 1 % of
    its target d2 + G*C_t*d1 (v_4 = 1, c = e4(0) within a few %)."""
    p, lam, v, w = rest_mode
    lam = lam.real
    T = 8.0 / abs(lam)
    _p, t, E, X, _Y = run_rest(T + 1e-3)
    G0 = nominal_G(p, REST["x1"])
    e0 = np.array([0.0, 0.0, REST["d1"], REST["d2"] + G0 * p["nom_C_t"] * REST["d1"], 0, 0])
    v = (v / v[3]).real
    c = float(np.real(w @ e0 / (w @ v)))
    amplitude = abs(c * v) * math.exp(lam * t[-1])
    # the columns 0..3 of E (errors of x2_hat, x3_hat, xe1_hat, xe2_hat) are e2, e3, e4, -n2
    bound = 30 * amplitude[[1, 2, 3, 5]]
    final = abs(E[-1, :4])
    assert np.all(final <= bound), (final, bound)
    assert abs(c / e0[3] - 1) < 0.1  # the projection is well conditioned: c = e4(0)
    assert bound[2] <= 0.011 * abs(e0[3])  # ~1 % of the target of xe1h


def test_observers_track_mismatched_disturbance_in_constant_velocity_motion():
    """Steady state of the observers while the actuator moves at constant velocity v
    (ramp setpoint x1d = x1(0) + v*t, dx1d = v), with nom_C_t = 0 in the controller and in the
    model: then the lumped matched disturbance d2 + G(x1)*C_t*d1 = d2 stays constant although
    x1 (hence G) moves, and e = 0 is an exact solution of the error dynamics; with C_t != 0
    the target would drift with x1 and the slowest pole would be -0.05 1/s, too slow for the
    travel.  Targets (docs/controller.md with x2h = v, e_o = 0, constant x3h, xe1h, z2, xe2h):
    x2h -> x2 = v;  x3h -> -f2(v) = x3 + d1 (lumped);  xe1h -> d2;  xe2h -> 0, z2 -> x2h.
    The slowest error eigenvalue along the path (error_matrix at each x1(t), x2 = v) is about
    -0.7 1/s; the run lasts 1 s of start-up plus 8 of its time constants.  Bound: every
    estimate starts at 0, so each initial error equals its target (|d1| for xe2h, the size of
    what it would estimate); after 8 time constants 30*e^-8 = 1 % of it, the factor 30 for
    eigenvector conditioning and the start-up transient."""
    d1, d2, vel, x10 = 2.0, -40.0, 0.05, 0.0872665
    p = {**DEFAULTS, "v_s": 1.0, "nom_C_t": 0.0}
    lam = max(slowest_mode(error_matrix(p, x1, vel))[0].real
              for x1 in np.linspace(x10, x10 + vel * 20, 9))
    assert -1.0 < lam < -0.5
    T = 1.0 + 8.0 / abs(lam)
    _p, t, X, Y = closed_loop({"mode": ControllerMode.DESO_OFRBC, "v_s": 1.0, "nom_C_t": 0.0}, d1, d2, x10, T,
                              ref=lambda tt: (x10 + vel * tt, vel))
    x2, x3 = X[-1, 1], X[-1, 2]
    J = p["nom_J_A"]
    f2v = -(p["nom_B"] / J) * vel - (p["nom_A_f"] / J) * math.tanh(vel / p["v_s"])
    assert abs(x2 - vel) < 1e-4 * vel and abs(x3 + d1 + f2v) < 1e-4  # the model moves at v
    targets = {"x2_hat": X[-1, 1], "x3_hat": x3 + d1, "xe1_hat": d2, "xe2_hat": 0.0}
    scales = {"x2_hat": vel, "x3_hat": abs(f2v), "xe1_hat": abs(d2), "xe2_hat": abs(d1)}
    # the output after the sample at t_k is the estimate for t_{k+1}: compare the last but one
    # sample's output with the model's last state
    for name, target in targets.items():
        est = Y[-2, OUTPUTS.index(name)]
        assert abs(est - target) <= 0.01 * scales[name], (name, est, target)


# --------------------------------------------------------------------------- 3./4. algorithm

def spec_run(p: dict, y, x1d, dx1d, wrong=None):
    ctl = SpecController(p, wrong)
    P, M = [], []
    for k in range(len(y)):
        P.append(ctl.sample(y[k], x1d[k], dx1d[k]))
        M.append([ctl.mag[n] for n in OUTPUTS[:5]] + [0.0])
    return np.array(P), np.array(M)


def test_vf_pid_equals_the_formula_at_every_sample():
    """VF-PID (mode 3), docs/controller.md: e = x1d - y; I += Ts*e; D = (e - e_prev)/Ts (0 at the first
    sample); u = KP*e + KI*I + KD*D + KV*dx1d, clipped to [-u_max, u_max]; x2_hat..xe2_hat are
    0 in mode 3 and e1 = y - x1d.  Same operations in double precision on both sides, so the
    outputs should agree exactly; the bound allows another association of the final sum,
    4*eps*(|KP*e| + |KI*I| + |KD*D| + |KV*dx1d|), plus a different rounding of the running
    integral, KI*eps*sum_k |I_k|.  Inputs: a seeded random sequence inside the travel, with
    u_max = 1000 rad/s so that some samples clip and some do not."""
    n = 500
    rng = np.random.default_rng(3)
    x1d = 0.5 + np.cumsum(rng.normal(0.0, 2e-3, n))
    dx1d = rng.normal(0.0, 0.3, n)
    y = x1d + 0.02 * np.sin(np.arange(n) * 0.03) + rng.normal(0.0, 1e-4, n)
    p_set = {"mode": ControllerMode.VF_PID, "u_max": 1000.0}
    p = {**DEFAULTS, **p_set}
    F = fmu_run(p_set, y, x1d, dx1d)
    P, M = spec_run(p, y, x1d, dx1d)
    clipped = np.mean(abs(F[:, 0]) == p["u_max"])
    assert 0.05 < clipped < 0.95, clipped
    I_abs = np.cumsum(abs(np.cumsum(p["Ts"] * (x1d - y))))
    bound = 4 * EPS * M[:, 0] + p["KI"] * EPS * I_abs
    assert np.all(abs(F[:, 0] - P[:, 0]) <= bound)
    assert np.all(F[:, 1:5] == 0.0)
    assert np.array_equal(F[:, 5], y - x1d)


ALGORITHM_CASES = {
    "deso": {"mode": ControllerMode.DESO_OFRBC, "v_s": 1.0, "u_max": 1000.0},
    "seso": {"mode": ControllerMode.SESO_OFRBC, "v_s": 1.0, "u_max": 1000.0},
    "deso_substeps": {"mode": ControllerMode.DESO_OFRBC, "discretization": ObserverDiscretization.EULER_SUBSTEPS, "observer_substeps": 20, "u_max": 1000.0},
}


def algorithm_run(case: str):
    p_set = ALGORITHM_CASES[case]
    p = {**DEFAULTS, **p_set}
    y, x1d, dx1d = seeded_inputs(400, seed=11)
    return p, (y, x1d, dx1d), fmu_run(p_set, y, x1d, dx1d)


@pytest.mark.parametrize("case", sorted(ALGORITHM_CASES))
def test_observer_controller_reproduce_the_spec_sample_algorithm(case):
    """DESO (mode 1) and SESO (mode 2) reproduce docs/controller.md's "One sample, in this order" on 400
    samples of a seeded input sequence: pump_speed_cmd, x2_hat, x3_hat, xe1_hat, xe2_hat, e1
    agree with SpecController to round-off.  This checks the update order: the ESO with the
    clipped u_prev, the DOB with the ESO estimates from before this sample's update, the DSC
    law with the new ones, the first-sample initializations x1h = y, a1f = a1, a2f = a2, and
    clipping fed back (u_max = 1000 rad/s: some samples clip, checked).  observer_substeps = 20
    (the project's extension: n Euler steps of Ts/n, y and u_prev held, the DOB with the
    estimates from before each sub-step) at the default v_s = 0.01.

    Bound per output: 4*eps*N*M, M the largest sum of |terms| of that output's update over the
    run (SpecController.mag), N the number of updates (400 samples times the sub-steps): a different operation order changes each update
    by at most a few eps*M, and the discrete dynamics are stable here (v_s = 1, or sub-steps at
    v_s = 0.01: Euler spectral radius < 1, see test_error_dynamics_premises), so discrepancies
    add up at most linearly.  e1 = y - x1d is one subtraction: exactly equal."""
    p, (y, x1d, dx1d), F = algorithm_run(case)
    P, M = spec_run(p, y, x1d, dx1d)
    clipped = np.mean(abs(F[:, 0]) == p["u_max"])
    assert 0.02 < clipped < 0.9, clipped
    n = len(y) * p["observer_substeps"]  # updates of each observer state
    bound = 4 * EPS * n * M.max(axis=0)
    diff = abs(F - P).max(axis=0)
    assert np.all(diff[:5] <= bound[:5]), dict(zip(OUTPUTS, diff / np.maximum(bound, 1e-300)))
    assert np.array_equal(F[:, 5], y - x1d)
    if p["mode"] == 2:
        assert np.all(F[:, 4] == 0.0)


@pytest.mark.parametrize("wrong", SpecController.WRONG)
def test_the_sample_algorithm_comparison_detects_a_wrong_order(wrong):
    """The comparison of test_observer_controller_reproduce_the_spec_sample_algorithm can fail:
    SpecController with one deliberate deviation from docs/controller.md's order (DOB fed the updated ESO
    estimates, DSC fed the pre-update estimates, DSC fed xe2h before the DOB update, no
    first-sample filter or x1h initialization, unclipped u_prev) differs from the FMU by more
    than 1e6 times that test's round-off bound in at least one output."""
    p, (y, x1d, dx1d), F = algorithm_run("deso")
    P, M = spec_run(p, y, x1d, dx1d, wrong)
    bound = 4 * EPS * len(y) * M.max(axis=0)
    excess = (abs(F - P).max(axis=0)[:5] / np.maximum(bound[:5], 1e-300))
    assert excess.max() > 1e6, excess


# --------------------------------------------------------------------------- 5. step split

@pytest.fixture(scope="module", params=[1, 2, 3], ids=["deso", "seso", "pid"])
def split_case(request):
    mode = request.param
    n = 600
    y, x1d, dx1d = seeded_inputs(n, seed=5)
    ref = fmu_run({"mode": mode}, y, x1d, dx1d)
    return mode, (y, x1d, dx1d), ref


@pytest.mark.parametrize("div", [2, 3, 7])
def test_command_sequence_is_independent_of_a_finer_step(split_case, div):
    """The controller is sampled (docs/controller.md: one sample per Ts, held in between; model.c: a
    doStep executes every sample due in [t, t + h)): with inputs constant over each Ts interval,
    communication steps h = Ts/div give, at every sample instant, the same outputs as h = Ts,
    bit for bit (==).  div = 3 and 7 (Ts/div not a binary fraction) make t = j*h miss the
    sample times by rounding and exercise the sample-time slack.  Default parameters."""
    mode, (y, x1d, dx1d), ref = split_case
    assert np.array_equal(fmu_run({"mode": mode}, y, x1d, dx1d, div=div), ref)


def test_command_sequence_is_independent_of_a_coarser_step(split_case):
    """With inputs constant over blocks of 5 samples, h = 5*Ts executes the 5 samples of each
    block in one doStep: the outputs after each doStep (the full observable state at the
    common times) equal those of h = Ts after every 5th sample, bit for bit."""
    mode, (y, x1d, dx1d), _ = split_case
    yb, rb, drb = (np.repeat(a[::5], 5) for a in (y, x1d, dx1d))
    fine = fmu_run({"mode": mode}, yb, rb, drb)
    coarse = fmu_run({"mode": mode}, yb, rb, drb, div=1, block=5)
    assert np.array_equal(coarse, fine[4::5])


def test_sample_times_survive_the_rounding_of_master_time():
    """The sample schedule t0 + n*Ts must not depend on how a master rounds its time: a master
    that accumulates t += h (h = Ts), and one that starts at t0 = 1e5 s (t = t0 + k*h, whose
    rounding is 1.5e-11 s there), get the same command sequence as t = k*h from 0.  The core
    accepts such rounding (1e-9*max(1, |t|), fmi2DoStep); a sample slack of 1e-9*Ts alone
    executes samples one step early, with stale inputs, from t ~ 8 s (accumulated) and at
    t0 >= ~9e4 s.  9000 samples of VF-PID (the cheapest mode; scheduling is mode-independent)."""
    n = 9000
    y, x1d, dx1d = seeded_inputs(n, seed=7)
    ref = fmu_run({"mode": ControllerMode.VF_PID}, y, x1d, dx1d)
    assert np.array_equal(fmu_run({"mode": ControllerMode.VF_PID}, y, x1d, dx1d, accumulate=True), ref)
    assert np.array_equal(fmu_run({"mode": ControllerMode.VF_PID}, y[:300], x1d[:300], dx1d[:300], start=1e5),
                          ref[:300])


# --------------------------------------------------------------------------- 8. first sample

def test_output_is_zero_before_the_first_sample_and_the_first_step_samples_at_start():
    """docs/controller.md: the output holds u until the next sample and u_prev is 0 at first, so before any
    sample (in initialization mode and after exitInitializationMode, before any doStep) every
    output is 0.  The first doStep from the start time executes the sample at the start time
    itself (docs/cli.md, coupling: the command computed at t_k acts over [t_k, t_k + h]): after doStep(t0, h)
    with h < Ts, e1 = y - x1d of the inputs set at t0, and the command equals SpecController's
    first sample; a second doStep inside the same Ts interval takes no sample (outputs held
    although the inputs changed).  Checked at start times 0 and 2.5 s."""
    y, x1d, dx1d = 0.31, 0.29, 0.05
    for start in (0.0, 2.5):
        inst = Instance("vsphs_controller")
        inst.slave.setupExperiment(startTime=start)
        inst.slave.enterInitializationMode()
        inst.set(mode=ControllerMode.DESO_OFRBC, angle_meas=y, angle_ref=x1d, angle_ref_der=dx1d)
        assert inst.get_reals(OUTPUTS) == [0.0] * len(OUTPUTS)
        inst.slave.exitInitializationMode()
        assert inst.get_reals(OUTPUTS) == [0.0] * len(OUTPUTS)
        inst.slave.doStep(start, 4e-4)
        out = inst.get_reals(OUTPUTS)
        assert out[5] == y - x1d
        first = SpecController(DEFAULTS).sample(y, x1d, dx1d)
        assert out[0] != 0.0 and abs(out[0] - first[0]) <= 4 * EPS * abs(first[0])
        inst.set(angle_meas=0.5, angle_ref=0.1)
        inst.slave.doStep(start + 4e-4, 4e-4)
        assert inst.get_reals(OUTPUTS) == out
        inst.slave.doStep(start + 8e-4, 4e-4)  # [0.8, 1.2) ms: the sample at 1 ms
        assert inst.get("e1") == 0.5 - 0.1
        inst.free()


# --------------------------------------------------------------------------- 7. errors

def fmt(x: float) -> str:
    """A number as the FMU prints it (%.16g)."""
    return "%.16g" % x


BAD_PARAMETERS = [
    # (parameters, fragments of the error message giving the valid range); the message must
    # also start with "<first parameter> = <its value, %.16g>:"
    ({"Ts": 0.0}, ["expected a value in [1e-06, 1] (its declared min and max)"]),
    ({"Ts": -1e-3}, ["expected a value in [1e-06, 1]"]),
    ({"tau1": 5e-4, "discretization": ObserverDiscretization.REFERENCE_EULER}, ["expected a number >= Ts = 0.001"]),
    ({"tau2": 9.99e-4, "discretization": ObserverDiscretization.EULER_SUBSTEPS}, ["expected a number >= Ts = 0.001"]),
    ({"tau1": 0.0}, ["expected a number > 0"]),  # the ZOH filter (default): any tau > 0
    ({"observer_substeps": 2, "discretization": ObserverDiscretization.REFERENCE_EULER}, ["expected 0 (automatic) or 1 with discretization = 1"]),
    # mode, discretization and observer_substeps outside their items or range are refused by
    # fmi2SetInteger already (tests/fmu/test_interface_table.py)
    ({"omega1": 2000.0, "discretization": ObserverDiscretization.REFERENCE_EULER}, ["expected omega1*Ts < 2, i.e. omega1 < 2000",
                                              "forward-Euler ESO stability at Ts = 0.001"]),
    ({"omega2": 2500.0, "discretization": ObserverDiscretization.REFERENCE_EULER}, ["expected omega2*Ts < 2, i.e. omega2 < 2000",
                                              "disturbance observer"]),
    ({"omega1": 4000.0, "observer_substeps": 2, "discretization": ObserverDiscretization.EULER_SUBSTEPS},
     ["i.e. omega1 < 4000", "at Ts = 0.0005"]),
    ({"nom_J_A": 0.0}, ["expected a value in [1e-09, 1000000]"]),
    ({"nom_D_P": 0.0}, ["expected a value in [1e-15, 0.01]"]),
    ({"nom_V01": 0.0}, ["expected a value in [1e-12, 1]"]),
    ({"nom_V01": -1e-5}, ["expected a value in [1e-12, 1]"]),
    ({"u_max": 0.0}, ["expected a value in [1e-06, 1000000000]"]),
]


def recovers(inst: Instance) -> None:
    """After an error the instance still resets, initializes with good values, steps, frees."""
    inst.slave.reset()
    inst.init(mode=ControllerMode.DESO_OFRBC)
    inst.set(angle_meas=0.1, angle_ref=0.1)
    inst.slave.doStep(0.0, 1e-3)
    assert math.isfinite(inst.get("pump_speed_cmd"))
    inst.free()


@pytest.mark.parametrize("params, fragments", BAD_PARAMETERS,
                         ids=[",".join(f"{k}={v}" for k, v in p.items()) for p, _ in BAD_PARAMETERS])
def test_bad_parameter_is_refused_at_exit_initialization(params, fragments):
    """Each invalid parameter of docs/controller.md (the Euler bound omega*Ts/observer_substeps < 2 is the
    code's, for the observers' error polynomial (s + omega)^n) makes exitInitializationMode
    return fmi2Error with a log message naming the parameter, its value and the valid range;
    the instance then still resets and frees."""
    inst = Instance("vsphs_controller")
    inst.slave.setupExperiment(startTime=0.0)
    inst.set(**params)
    inst.slave.enterInitializationMode()
    with pytest.raises(FMICallException):
        inst.slave.exitInitializationMode()
    msg = inst.last_error()
    name, value = next(iter(params.items()))
    shown = str(value) if isinstance(value, int) else fmt(value)
    assert msg.startswith(f"{name} = {shown}: expected"), msg
    for fragment in fragments:
        assert fragment in msg, msg
    recovers(inst)


def test_limits_of_the_checked_ranges_are_accepted():
    """The boundaries just inside each range of test_bad_parameter_is_refused_at_exit_
    initialization are accepted: tau1 = tau2 = Ts (a forward-Euler filter needs tau >= Ts),
    omega1 = omega2 just below 2/Ts, observer_substeps = 1000, nom_B = nom_A_f = nom_C_t = 0."""
    inst = Instance("vsphs_controller").init(discretization=ObserverDiscretization.REFERENCE_EULER, tau1=1e-3, tau2=1e-3,
                                             omega1=1999.0, omega2=1999.0)
    inst.free()
    # the default discretization (linearly implicit, ZOH filters) has no such bounds
    inst = Instance("vsphs_controller").init(tau1=1e-6, tau2=1e-6, omega1=1e5, omega2=1e5)
    inst.free()
    inst = Instance("vsphs_controller").init(observer_substeps=1000, nom_B=0.0, nom_A_f=0.0,
                                             nom_C_t=0.0)
    inst.free()


@pytest.mark.parametrize("name", ["k1", "KP", "omega1", "nom_J_A"])
def test_nan_parameter_is_refused_at_set(name):
    """A NaN gain or parameter never reaches the model: fmi2SetReal refuses it, naming it."""
    inst = Instance("vsphs_controller")
    with pytest.raises(FMICallException):
        inst.set(**{name: math.nan})
    assert f"fmi2SetReal: {name} = nan: expected a finite number" in inst.last_error()
    recovers(inst)


@pytest.mark.parametrize("mode", [1, 2])
@pytest.mark.parametrize("angle", [10.0, -3.0])
def test_angle_outside_the_nominal_travel_is_an_error_at_do_step(mode, angle):
    """g3(y) needs both nominal chamber volumes V01 + D_A*y, V02 - D_A*y positive
    (CONTROLLER_OUTSIDE_TRAVEL): an angle_meas outside -V01/D_A < y < V02/D_A makes doStep
    return fmi2Error, and the log names angle_meas, its value and the range computed from the
    nom_* parameters; the instance then still resets and frees.  An angle inside, near the
    limit, is accepted."""
    p = DEFAULTS
    lo, hi = -p["nom_V01"] / p["nom_D_A"], p["nom_V02"] / p["nom_D_A"]
    inst = Instance("vsphs_controller").init(mode=mode)
    inst.set(angle_meas=0.98 * (hi if angle > 0 else lo), angle_ref=0.0)
    inst.slave.doStep(0.0, 1e-3)
    inst.set(angle_meas=angle)
    with pytest.raises(FMICallException):
        inst.slave.doStep(1e-3, 1e-3)
    msg = inst.last_error()
    assert f"angle_meas = {fmt(angle)}: expected" in msg, msg
    m = re.search(r"expected (\S+) < angle_meas < (\S+) rad", msg)
    assert m, msg
    assert float(m.group(1)) == pytest.approx(lo, rel=1e-15)
    assert float(m.group(2)) == pytest.approx(hi, rel=1e-15)
    assert "sample 1 at t = 0.001" in msg
    recovers(inst)


def test_warns_when_the_euler_observer_is_unstable():
    """model.c: with forward Euler (discretization 1 or 2) and
    Ts/observer_substeps*(nom_B + nom_A_f/v_s)/nom_J_A >= 2 (the forward-Euler observer is
    unstable on the steepest part of the nominal friction, see test_error_dynamics_premises)
    the controller warns at initialization, with the value (30.3 at the defaults) and the
    number of sub-steps that avoids it (ceil(30.33/2) = 16); with v_s = 1, with 16 sub-steps,
    in mode 3 (no observer) or with the default linearly implicit step it does not."""
    p = DEFAULTS
    slope = p["Ts"] * (p["nom_B"] + p["nom_A_f"] / p["v_s"]) / p["nom_J_A"]
    for params, warns in (({"discretization": ObserverDiscretization.REFERENCE_EULER}, True), ({"discretization": ObserverDiscretization.REFERENCE_EULER, "v_s": 1.0}, False),
                          ({"discretization": ObserverDiscretization.EULER_SUBSTEPS, "observer_substeps": 16}, False),
                          ({"discretization": ObserverDiscretization.EULER_SUBSTEPS, "observer_substeps": 15}, True),
                          ({"discretization": ObserverDiscretization.REFERENCE_EULER, "mode": ControllerMode.VF_PID}, False), ({}, False),
                          ({"v_s": 1e-9}, False)):
        inst = Instance("vsphs_controller").init(**{"tau1": 2e-3, "tau2": 2e-3, **params})
        warnings = [m for s, _c, m in inst.messages if s == 1]
        assert bool(warnings) == warns, (params, warnings)
        if params == {"discretization": ObserverDiscretization.REFERENCE_EULER}:
            assert f"= {slope:.3g} >= 2" in warnings[0]
            assert "2 with observer_substeps >= 16, avoids it" in warnings[0]
        inst.free()
