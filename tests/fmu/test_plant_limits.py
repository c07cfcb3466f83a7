"""The plant at and beyond its limits: end stops, loads the relief valve cannot hold, the pump
at its speed limit for long, the command reversing at full speed every sample, a relief valve
open for seconds, suction down to cavitation. Each runs on without an error, without NaN, with
pressures inside stated bounds and with the integrator's work per step bounded.

The bound on the integrator (fmu/plant/hydraulics.h): one fmi2DoStep may take at most
1e5 + 1e6*min(h, 1 s) step attempts, so no call can run away; the tests below state what the
plant actually needs in each case (accepted internal steps per 1 ms communication step)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fmi_harness import Instance
from plant_reference import DEFAULT_PARAMS as P
from plant_reference import simulate_reference

SIGNALS = ("angle", "velocity", "p1", "p2", "pump_speed", "pump_power", "pump_energy")
P_VACUUM = -101325.0  # Pa gauge


def run(u, seconds: float, h: float = 1e-3, **params) -> dict[str, np.ndarray]:
    """The plant alone, command u(t) (a number or a function of t) held over each step;
    outputs at every communication point and the accepted integrator steps of each step."""
    inst = Instance("vsphs_plant")
    inst.slave.setupExperiment(startTime=0.0)
    u0 = u(0.0) if callable(u) else u
    inst.set(pump_speed_cmd=u0, **params)
    inst.slave.enterInitializationMode()
    inst.slave.exitInitializationMode()
    rows, steps = [inst.get_reals(SIGNALS)], [inst.get("integrator_steps")]
    n = int(round(seconds / h))
    for k in range(n):
        inst.set(pump_speed_cmd=u(k * h) if callable(u) else u)
        inst.slave.doStep(k * h, h)
        rows.append(inst.get_reals(SIGNALS))
        steps.append(inst.get("integrator_steps"))
    inst.free()
    out = np.array(rows)
    res = {name: out[:, i] for i, name in enumerate(SIGNALS)}
    res["steps"] = np.diff(np.array(steps, dtype=float))
    res["time"] = np.arange(n + 1) * h
    assert np.all(np.isfinite(out))
    return res


def param(name: str, params: dict) -> float:
    return params.get(name, P[name])


def relief_bound(x: dict, params: dict, u_max: float) -> float:
    """Highest pressure the valves allow: the relief valve passes all inflow, pump and vane,
    at p_relief + Q/K_rv, plus at most dp_smooth/2 from the C1 corner."""
    q_in = param("D_P", params) * u_max + param("D_A", params) * np.abs(x["velocity"]).max()
    return param("p_relief", params) + q_in / param("K_rv", params) + param("dp_smooth", params) / 2


def cavitation_bound(x: dict, params: dict, u_max: float) -> float:
    """Lowest pressure: the vapour-release flow alone (the check valves help too) replaces
    what pump, leakage and vane take, at p_cav - Q/K_cav, less dp_smooth/2 from the corner."""
    dp = np.abs(x["p1"] - x["p2"]).max()
    q_out = (param("D_P", params) * u_max + param("C_t", params) * dp
             + param("D_A", params) * np.abs(x["velocity"]).max())
    return param("p_cav", params) - q_out / param("K_cav", params) - param("dp_smooth", params) / 2


def volumes(phi: np.ndarray, params: dict) -> tuple[np.ndarray, np.ndarray]:
    return (param("V01", params) + param("D_A", params) * phi,
            param("V02", params) - param("D_A", params) * phi)


def test_default_end_stops_keep_a_quarter_of_each_chamber():
    V1, V2 = volumes(np.array([P["phi_min"], P["phi_max"]]), {})
    assert V1[0] >= 0.25 * P["V01"] and V2[1] >= 0.25 * P["V02"]
    assert P["phi_min"] < P["phi0"] < P["phi_max"]


@pytest.mark.parametrize("u", [1e4, -1e4])
def test_pump_at_its_speed_limit_drives_the_vane_into_the_stop_and_holds_it(u):
    """30 s at +-w_max: the relief valve opens at once (the viscous friction B = 50 N*m*s/rad
    keeps the vane near 1 rad/s), the vane reaches its stop within 5 s and is held there
    against the relief pressure; no chamber volume comes near zero, the pressures stay between
    the cavitation and relief bounds, and the integrator is not stalled: at most 20 internal
    steps per 1 ms step while held, at most 200 in any step."""
    x = run(u, 30.0)
    stop = P["phi_max"] if u > 0 else P["phi_min"]
    held = slice(5000, None)
    assert np.abs(x["angle"][held] - stop).max() < 1e-3  # the contact's penetration
    V1, V2 = volumes(x["angle"], {})
    assert V1.min() > 0.2 * P["V01"] and V2.min() > 0.2 * P["V02"]
    p = np.concatenate([x["p1"], x["p2"]])
    assert p.max() <= relief_bound(x, {}, 1e4)
    assert p.min() >= cavitation_bound(x, {}, 1e4) and p.min() >= P_VACUUM
    loaded = x["p1"] if u > 0 else x["p2"]
    assert loaded[100:].min() > P["p_relief"]  # the pump delivers into the relief valve
    assert x["steps"][held].max() <= 20 and x["steps"].max() <= 200, x["steps"].max()


# One bound per case: (angle [rad], velocity [rad/s], pressure [Pa]).  Measured with the FMU at
# its defaults (rtol 3e-6, atol 3e-7, valve regimes) against scipy at rtol 1e-10: pumped into a
# stop 1.8e-9 / 3.2e-9 rad, 3.5e-7 / 1.7e-6 rad/s, 8.7 / 26 Pa; the falling load, whose impact at
# 8 rad/s is far harder for the step control, 2.6e-7 rad, 9.3e-5 rad/s, 335 Pa (the chamber held
# at its check valve during the fall; 100 Pa with the full valve law).  Each bound is about 3
# times its own case's error: a change of the plant's numerics by that factor fails.
STOP_BOUNDS = {"upper": (6e-9, 1.5e-6, 30.0), "lower": (1e-8, 5e-6, 80.0),
               "falling-load": (8e-7, 3e-4, 1000.0)}


@pytest.mark.parametrize("params, u, case", [
    ({"phi0": 2.8}, 1e4, "upper"),                          # pumped into the upper stop
    ({"phi0": -1.5}, -1e4, "lower"),                        # pumped into the lower stop
    ({"phi0": -1.3, "load_mass": 2000.0}, 0.0, "falling-load"),  # a heavy load falling: 8 rad/s
], ids=("upper", "lower", "falling-load"))
def test_stop_contact_agrees_with_the_independent_model(params, u, case):
    """Impact, rebound and rest on a stop: the FMU against scipy (LSODA, rtol 1e-10) on
    the plant of docs/model.md plus the stop and cavitation terms, written independently in
    tests/plant_reference.py, within the bounds of STOP_BOUNDS for this case."""
    grid = np.round(np.arange(0.0, 0.4 + 5e-4, 1e-3), 12)
    ref = simulate_reference(params, grid, u)
    fmu = run(u, 0.4, **params)
    b_angle, b_w, b_p = STOP_BOUNDS[case]
    assert ref["phi"].max() > P["phi_max"] or ref["phi"].min() < P["phi_min"]  # contact
    assert np.abs(fmu["angle"] - ref["phi"]).max() < b_angle
    assert np.abs(fmu["velocity"] - ref["w"]).max() < b_w
    for name in ("p1", "p2"):
        assert np.abs(fmu[name] - ref[name]).max() < b_p, name


@pytest.mark.parametrize("mass", [200.0, 2000.0])
def test_load_heavier_than_the_relief_setting_sinks_and_the_run_goes_on(mass):
    """D_A*p_relief = 93.5 N*m holds 190 kg on the 5 cm drum. The pump lifts with all it has
    (u = w_max): p1 rides the relief valve at p_relief + D_P*w_max/K_rv = 17.5 MPa, which with
    the Coulomb friction (45 N*m) still holds 200 kg (98 N*m): it creeps by under 2 mrad in
    10 s; 2000 kg (981 N*m) sinks at about 15 rad/s onto the lower end stop, bounces and rests
    there. The initial p1 is capped at p_relief. The pressures stay within the relief and
    cavitation bounds and 10 s run without an error."""
    x = run(1e4, 10.0, load_mass=mass)
    phi = x["angle"]
    p = np.concatenate([x["p1"], x["p2"]])
    assert p.max() <= relief_bound(x, {}, 1e4)
    assert p.min() >= cavitation_bound(x, {}, 1e4) and p.min() >= P_VACUUM
    assert x["p1"][1:].min() > P["p_relief"] - 1e5
    if mass == 200.0:
        assert np.abs(phi - P["phi0"]).max() < 5e-3  # held within the friction band
    else:
        contact = int(np.argmax(phi <= P["phi_min"]))
        assert contact > 0 and np.all(np.diff(phi[:contact + 1]) <= 0.0)  # sinks till the stop
        assert np.abs(phi[2000:] - P["phi_min"]).max() < 2e-3  # resting on the stop
        V1, _ = volumes(phi, {})
        assert V1.min() > 0.2 * P["V01"]
    assert x["steps"].max() <= 300, x["steps"].max()


@pytest.mark.parametrize("mass", [200.0, 2000.0])
def test_with_the_pump_stopped_the_leakage_lets_the_load_down_onto_the_stop(mass):
    """u = 0: the pump's leakage C_t*(p1 - p2) equalizes the chambers within milliseconds
    (docs/model.md models no lock valve), so a load above the Coulomb friction goes down at
    (m*g*r_d - A_f)/(B + D_A^2/C_t), 0.9 rad/s for 200 kg, onto the lower stop and rests."""
    x = run(0.0, 10.0, load_mass=mass)
    assert np.abs(x["angle"][-1000:] - P["phi_min"]).max() < 2e-3
    assert np.abs(x["velocity"][-1000:]).max() < 1e-6
    p = np.concatenate([x["p1"], x["p2"]])
    assert p.max() <= relief_bound(x, {}, 0.0) and p.min() >= P_VACUUM


def test_command_reversing_at_full_speed_every_sample():
    """u = +-w_max alternating every 1 ms for 5 s with the ideal motor: every valve opens, the
    pressures swing between cavitation and relief, and the plant keeps up, with at most a few
    hundred internal steps per 1 ms step (the tolerance 0.1 Pa absolute on the pressures asks
    for them), far from the per-call bound of 1.01e5.  Without the external leakage (C_e = 0)
    the check valves ratchet the mean pressure up until the relief valves open too; with the
    default C_e = 0.1*C_t the swing stays just under p_relief (15.95 MPa) and V3/V4 are not
    exercised, hence C_e = 0 here."""
    x = run(lambda t: 1e4 if int(round(t * 1e3)) % 2 == 0 else -1e4, 5.0, C_e=0.0)
    p = np.concatenate([x["p1"], x["p2"]])
    assert p.max() > P["p_relief"] and p.min() < P["p_tank"] - P["p_crack"]
    assert p.max() <= relief_bound(x, {"C_e": 0.0}, 1e4)
    assert p.min() >= cavitation_bound(x, {"C_e": 0.0}, 1e4) and p.min() >= P_VACUUM
    assert x["steps"].mean() < 250 and x["steps"].max() < 1000, (x["steps"].mean(), x["steps"].max())


def test_command_reversing_with_motor_lag():
    x = run(lambda t: 1e4 if int(round(t * 1e3)) % 2 == 0 else -1e4, 5.0, tau_m=0.005)
    assert x["steps"].mean() < 100 and x["steps"].max() < 500


def test_relief_valve_open_for_seconds():
    """200 kg lifted at u = 5000 rad/s: p1 rides the relief valve for 5 s, no NaN, few steps."""
    x = run(5000.0, 5.0, load_mass=200.0)
    assert (x["p1"][500:] > P["p_relief"]).all()
    assert x["p1"].max() <= relief_bound(x, {}, 5000.0)
    assert x["steps"][500:].max() <= 20


def test_without_the_cavitation_flow_suction_goes_below_vacuum():
    """The counter-check of the cavitation bound: with K_cav = 0 (the equations of docs/model.md alone) the
    check valve cannot refill chamber 2 as fast as the pump empties it at the end stop, and
    p2 falls below absolute vacuum, which the default K_cav prevents."""
    spec = run(1e4, 0.5, K_cav=0.0)
    default = run(1e4, 0.5)
    assert spec["p2"].min() < P_VACUUM
    assert default["p2"].min() >= P_VACUUM


def test_pump_energy_is_the_integral_of_pump_power_at_the_limits():
    """With the relief valve open and the vane at its stop, pump_energy still equals the
    integral of pump_power (trapezoidal rule on 1 ms samples of a smooth steady signal)."""
    x = run(1e4, 2.0)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (x["pump_power"][1:] + x["pump_power"][:-1]) * 1e-3)])
    settled = slice(500, None)
    work = x["pump_energy"][-1] - x["pump_energy"][500]
    assert work > 0
    assert abs((x["pump_energy"][-1] - x["pump_energy"][500]) - (integral[-1] - integral[500])) < 1e-6 * work
    assert math.isfinite(x["pump_energy"][settled].sum())
