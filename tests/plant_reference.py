"""Independent high-accuracy solution of the plant of docs/model.md, for checking the plant FMU.

Written from docs/model.md, not from the C code: numpy right-hand side and analytic Jacobian,
integrated with scipy's ``solve_ivp`` (LSODA or Radau, rtol 1e-10) piece by piece between the
points of a time grid on which the inputs are held (zero-order hold), restarting the integrator
at every piece so that no step straddles an input jump.

State layout (the same as fmu/plant/hydraulics.h): phi [rad], w [rad/s], p1, p2 [Pa gauge],
w_p [rad/s] (held at sat(u, w_max) when tau_m = 0), E [J] (integral of w_p*D_P*(p1 - p2)).
Parameter keys are the FMU variable names.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence, Union

import numpy as np
from scipy.integrate import solve_ivp

STATE_NAMES = ("phi", "w", "p1", "p2", "wp", "E")

# The plant FMU's default integrator tolerances (fmu/plant/variables.def; tests/fmu/test_plant.py
# holds them to the FMU's start values) and the nominal magnitudes of its error weights
# (hydraulics.h): the error weight of a state x is ATOL*scale + RTOL*|x|.
RTOL, ATOL = 3e-6, 3e-7
ERROR_SCALE = {"angle": 1.0, "velocity": 1.0, "p1": 1e6, "p2": 1e6}

# docs/model.md, "Parameters and defaults"; dp_smooth is the width of the C1 valve corner.
DEFAULT_PARAMS: dict[str, float] = {
    "J_A": 0.15, "D_A": 5.8442e-6, "B": 50.0, "A_f": 45.0, "beta_e": 1.5e9, "C_t": 4.267e-12,
    "V01": 1.25e-5, "V02": 2.27e-5, "D_P": 0.1544e-7, "v_s": 0.01, "load_mass": 10.0,
    "drum_radius": 0.05, "g": 9.81, "p_tank": 0.0, "p_crack": 2e4, "p_relief": 16e6,
    "K_cv": 1e-9, "K_rv": 1e-10, "dp_smooth": 1e3, "tau_m": 0.0, "w_max": 1e4,
    "encoder_ppr": 5000, "phi0": np.deg2rad(5.0), "p_base": 1e5, "init_equilibrium": 1,
    # beyond the paper (README, "Modelling assumptions"): end stops and cavitation
    "phi_min": -1.6, "phi_max": 2.9, "K_stop": 1e6, "C_stop": 1e3, "stop_smooth": 1e-3,
    "p_cav": -1e5, "K_cav": 1e-6,
    # docs/model.md: external leakage Q_e,i = C_e*(p_i - p_tank) to tank, part of the total
    # C_t (internal leakage C_t - C_e/2); the drain rule's 0.011*C_t
    "C_e": 4.69e-14,
}

Signal = Union[float, Sequence[float], np.ndarray, Callable[[float], float]]


def _sample(signal: Signal, t_grid: np.ndarray) -> np.ndarray:
    """Value of an input on each grid interval [t_k, t_k+1): callable, scalar or array."""
    n = len(t_grid) - 1
    if callable(signal):
        return np.array([float(signal(t)) for t in t_grid[:-1]])
    arr = np.broadcast_to(np.asarray(signal, dtype=float), (n,)) if np.ndim(signal) == 0 \
        else np.asarray(signal, dtype=float)[:n]
    if len(arr) != n:
        raise ValueError(f"input has {len(arr)} values, the grid has {n} intervals")
    return np.array(arr)


def _ramp(x: float, width: float) -> tuple[float, float]:
    """C1 version of max(0, x) that is exactly 0 for x <= 0, and its slope."""
    if x <= 0.0:
        return 0.0, 0.0
    if x < width:
        return 0.5 * x * x / width, x / width
    return x - 0.5 * width, 1.0


def _onset(d: float, width: float) -> tuple[float, float]:
    """C1 step from 0 (d <= 0) to 1 (d >= width), 3z^2 - 2z^3 with z = d/width, and its slope."""
    z = d / width
    if z <= 0.0:
        return 0.0, 0.0
    if z >= 1.0:
        return 1.0, 0.0
    return z * z * (3.0 - 2.0 * z), 6.0 * z * (1.0 - z) / width


@dataclass
class HydraulicPlant:
    """docs/model.md with the inputs of one hold interval (u, tau_ext) fixed."""

    p: Mapping[str, float]
    u: float = 0.0
    tau_ext: float = 0.0

    @property
    def inertia(self) -> float:
        return self.p["J_A"] + self.p["load_mass"] * self.p["drum_radius"] ** 2

    @property
    def load_torque(self) -> float:
        return self.p["load_mass"] * self.p["g"] * self.p["drum_radius"] + self.tau_ext

    @property
    def C_i(self) -> float:
        """The internal (cross-port) leakage: Table 1's total C_t less the external C_e/2
        (docs/model.md)."""
        return self.p["C_t"] - 0.5 * self.p["C_e"]

    @property
    def u_sat(self) -> float:
        return float(np.clip(self.u, -self.p["w_max"], self.p["w_max"]))

    def volumes(self, phi: float) -> tuple[float, float]:
        V1 = self.p["V01"] + self.p["D_A"] * phi
        V2 = self.p["V02"] - self.p["D_A"] * phi
        if V1 <= 0.0 or V2 <= 0.0:
            raise FloatingPointError(f"chamber volume <= 0 at phi = {phi!r} rad (V1 = {V1}, V2 = {V2})")
        return V1, V2

    def valve_flows(self, p1: float, p2: float) -> tuple[float, float, float, float]:
        """(net valve inflow to chamber 1, to chamber 2, and their slopes d/dp1, d/dp2).
        Besides V3..V6: the vapour-release inflow K_cav*ramp(p_cav - p) below p_cav, and the
        external leakage C_e*(p - p_tank) out of the chamber (docs/model.md)."""
        P = self.p
        open_below = P["p_tank"] - P["p_crack"]
        w = P["dp_smooth"]
        out = []
        for p in (p1, p2):
            q_cv, s_cv = _ramp(open_below - p, w)       # check valve, tank -> chamber
            q_rv, s_rv = _ramp(p - P["p_relief"], w)    # relief valve, chamber -> tank
            q_cav, s_cav = _ramp(P["p_cav"] - p, w)     # vapour release, into the chamber
            q_e = P["C_e"] * (p - P["p_tank"])            # external leakage, chamber -> tank
            inflow = P["K_cv"] * q_cv - P["K_rv"] * q_rv + P["K_cav"] * q_cav - q_e
            slope = -P["K_cv"] * s_cv - P["K_rv"] * s_rv - P["K_cav"] * s_cav - P["C_e"]
            out.append((inflow, slope))
        (in1, d1), (in2, d2) = out
        return in1, in2, d1, d2

    def stop_torque(self, phi: float, w: float) -> tuple[float, float, float]:
        """End-stop torque on the vane (positive opens) and its derivatives d/dphi, d/dw:
        K_stop*ramp(d) + C_stop*onset(d)*ramp(speed into the stop) at penetration d."""
        P = self.p
        if P["phi_min"] <= phi <= P["phi_max"]:
            return 0.0, 0.0, 0.0
        lower = phi < P["phi_min"]
        d = P["phi_min"] - phi if lower else phi - P["phi_max"]
        v = -w if lower else w
        r, sr = _ramp(d, P["stop_smooth"])
        o, so = _onset(d, P["stop_smooth"])
        rv, sv = _ramp(v, P["v_s"])
        tau = P["K_stop"] * r + P["C_stop"] * o * rv
        dd = P["K_stop"] * sr + P["C_stop"] * so * rv
        dv = P["C_stop"] * o * sv
        # d/dphi = -dd at both stops (d grows away from the travel); d/dw = -dv at both
        return (tau if lower else -tau), -dd, -dv

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        P = self.p
        phi, w, p1, p2, wp, _ = x
        V1, V2 = self.volumes(phi)
        in1, in2, _, _ = self.valve_flows(p1, p2)
        tau_s, _, _ = self.stop_torque(phi, w)
        q_p = P["D_P"] * wp - self.C_i * (p1 - p2)
        dw = (P["D_A"] * (p1 - p2) - P["B"] * w - P["A_f"] * np.tanh(w / P["v_s"])
              - self.load_torque + tau_s) / self.inertia
        dp1 = P["beta_e"] / V1 * (q_p + in1 - P["D_A"] * w)
        dp2 = P["beta_e"] / V2 * (-q_p + in2 + P["D_A"] * w)
        dwp = (self.u_sat - wp) / P["tau_m"] if P["tau_m"] > 0.0 else 0.0
        return np.array([w, dw, dp1, dp2, dwp, wp * P["D_P"] * (p1 - p2)])

    def jac(self, t: float, x: np.ndarray) -> np.ndarray:
        P = self.p
        phi, w, p1, p2, wp, _ = x
        V1, V2 = self.volumes(phi)
        in1, in2, d1, d2 = self.valve_flows(p1, p2)
        q_p = P["D_P"] * wp - self.C_i * (p1 - p2)
        J = self.inertia
        b1, b2 = P["beta_e"] / V1, P["beta_e"] / V2
        sech2 = 1.0 - np.tanh(w / P["v_s"]) ** 2
        out = np.zeros((6, 6))
        _, ts_phi, ts_w = self.stop_torque(phi, w)
        out[0, 1] = 1.0
        out[1, 0] = ts_phi / J
        out[1, 1] = (ts_w - P["B"] - P["A_f"] * sech2 / P["v_s"]) / J
        out[1, 2], out[1, 3] = P["D_A"] / J, -P["D_A"] / J
        # d(beta_e/V1)/dphi = -beta_e*D_A/V1^2, d(beta_e/V2)/dphi = +beta_e*D_A/V2^2
        out[2, 0] = -b1 * P["D_A"] / V1 * (q_p + in1 - P["D_A"] * w)
        out[2, 1] = -b1 * P["D_A"]
        out[2, 2] = b1 * (-self.C_i + d1)
        out[2, 3] = b1 * self.C_i
        out[2, 4] = b1 * P["D_P"]
        out[3, 0] = b2 * P["D_A"] / V2 * (-q_p + in2 + P["D_A"] * w)
        out[3, 1] = b2 * P["D_A"]
        out[3, 2] = b2 * self.C_i
        out[3, 3] = b2 * (-self.C_i + d2)
        out[3, 4] = -b2 * P["D_P"]
        out[4, 4] = -1.0 / P["tau_m"] if P["tau_m"] > 0.0 else 0.0
        out[5, 2], out[5, 3], out[5, 4] = wp * P["D_P"], -wp * P["D_P"], P["D_P"] * (p1 - p2)
        return out


def initial_state(params: Mapping[str, float], u0: float = 0.0, tau_ext: float = 0.0) -> np.ndarray:
    """docs/model.md "Initial state" (p2 = p_base, p1 = p_base + tau_l/D_A), mirrored for a
    negative load and each pressure capped at p_relief (README, "Modelling assumptions");
    w_p starts at sat(u0) for an ideal motor, else at rest."""
    plant = HydraulicPlant(params, u0, tau_ext)
    p_base = params["p_base"]
    dp = plant.load_torque / params["D_A"] if params["init_equilibrium"] else 0.0
    p1 = min(p_base + max(dp, 0.0), params["p_relief"])
    p2 = min(p_base + max(-dp, 0.0), params["p_relief"])
    wp = plant.u_sat if params["tau_m"] <= 0.0 else 0.0
    return np.array([params["phi0"], 0.0, p1, p2, wp, 0.0])


def encoder(phi: np.ndarray, ppr: int) -> np.ndarray:
    """docs/model.md: phi_meas = q*floor(phi/q + 0.5), q = 2*pi/(4*ppr); ppr = 0: no quantization."""
    if ppr <= 0:
        return np.asarray(phi, dtype=float).copy()
    q = 2.0 * np.pi / (4.0 * ppr)
    return q * np.floor(np.asarray(phi) / q + 0.5)


def simulate_reference(params: Mapping[str, float], t_grid: Sequence[float], u_of_t: Signal,
                       tau_ext: Signal = 0.0, method: str = "LSODA", rtol: float = 1e-10,
                       atol: Sequence[float] | None = None, x0: Sequence[float] | None = None
                       ) -> dict[str, np.ndarray]:
    """States and FMU outputs at the points of t_grid.

    u_of_t and tau_ext are held over each interval [t_k, t_k+1) (ZOH): a callable is sampled
    at t_k, an array gives one value per interval (len(t_grid) - 1 values; one more is ignored),
    a scalar holds for all.  Missing params take DEFAULT_PARAMS.  LSODA at rtol 1e-10 agrees with
    Radau at rtol 1e-10 and 1e-11 to about 1e-12 rad and 0.02 Pa on valve-heavy profiles and is 5
    to 25 times faster; pass method="Radau" for the fully implicit L-stable solver.  Returns arrays keyed by "time", the state names and the
    plant's output variable names.  The state at t_k (k > 0) is the one reached at the end of
    [t_(k-1), t_k], as a plant FMU reports it after fmi2DoStep: with tau_m = 0 its w_p is still
    sat(u_(k-1)), not yet the new command.
    """
    P = {**DEFAULT_PARAMS, **params}
    t = np.asarray(t_grid, dtype=float)
    if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0.0):
        raise ValueError("t_grid must be increasing with at least two points")
    u = _sample(u_of_t, t)
    tau = _sample(tau_ext, t)
    if atol is None:
        atol = [1e-12, 1e-12, 1e-4, 1e-4, 1e-9, 1e-9]
    x = np.array(x0, dtype=float) if x0 is not None else initial_state(P, u[0], tau[0])
    X = np.empty((len(t), 6))
    X[0] = x
    for k in range(len(t) - 1):
        plant = HydraulicPlant(P, u[k], tau[k])
        if P["tau_m"] <= 0.0:
            x[4] = plant.u_sat
        sol = solve_ivp(plant.rhs, (t[k], t[k + 1]), x, method=method, rtol=rtol, atol=atol,
                        jac=plant.jac)
        if not sol.success:
            raise RuntimeError(f"reference integration failed on [{t[k]}, {t[k + 1]}]: {sol.message}")
        x = sol.y[:, -1].copy()
        X[k + 1] = x
    return _results(P, t, X)


def _results(P: Mapping[str, float], t: np.ndarray, X: np.ndarray) -> dict[str, np.ndarray]:
    res = {"time": t}
    res.update({name: X[:, i] for i, name in enumerate(STATE_NAMES)})
    dp = X[:, 2] - X[:, 3]
    res.update({
        "angle": X[:, 0], "angle_meas": encoder(X[:, 0], int(P["encoder_ppr"])), "velocity": X[:, 1],
        "pump_speed": X[:, 4], "q_pump": P["D_P"] * X[:, 4] - (P["C_t"] - 0.5 * P["C_e"]) * dp,
        "pump_power": X[:, 4] * P["D_P"] * dp, "pump_energy": X[:, 5],
    })
    return res


if __name__ == "__main__":
    import argparse
    import sys
    import time

    ap = argparse.ArgumentParser(description="Replay a command profile (CSV with columns time,u) "
                                 "through the reference plant and compare with the CSV's states.")
    ap.add_argument("csv")
    ap.add_argument("--t-end", type=float, default=None, help="stop at this time")
    ap.add_argument("--method", default="LSODA")
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--save", default=None, help="write the reference states to this .npz")
    a = ap.parse_args()
    data = np.genfromtxt(a.csv, delimiter=",", names=True)
    if a.t_end is not None:
        data = data[data["time"] <= a.t_end + 1e-12]
    t0 = time.perf_counter()
    ref = simulate_reference({}, data["time"], data["u"][:-1], method=a.method, rtol=a.rtol)
    dt = time.perf_counter() - t0
    if a.save:
        np.savez(a.save, **ref)
    print(f"{len(data) - 1} intervals to t = {data['time'][-1]:g} s in {dt:.1f} s ({a.method}, rtol {a.rtol:g})")
    for name in STATE_NAMES:
        err = np.abs(data[name] - ref[name])
        print(f"  {name:>3}: max |C - ref| = {err.max():.3e} at t = {data['time'][err.argmax()]:.4f} s,"
              f" max |ref| = {np.abs(ref[name]).max():.4g}")
    sys.exit(0)
