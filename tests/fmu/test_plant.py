"""The plant FMU against docs/model.md: an independent high-accuracy solution, equilibrium,
relief and check valves, energy bookkeeping, and refusal of non-physical parameters."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fmpy import read_model_description

from fmi_harness import FMICallException, Instance, fmu_path
from plant_reference import (ATOL, DEFAULT_PARAMS, ERROR_SCALE, RTOL, HydraulicPlant,
                             simulate_reference)

# The pump-speed profile: reverses direction (800 +- 3000 rad/s), so chamber 2 is sucked below
# the check valve's cracking pressure on the way down; held constant over 10 ms intervals so
# that every communication step size sees the same input.
HOLD = 1e-2
T_END = 3.0
GRID = np.round(np.arange(0.0, T_END + HOLD / 2, HOLD), 12)
U = 3000.0 * np.sin(2 * np.pi * 0.4 * GRID[:-1]) + 800.0
SIGNALS = ("angle", "velocity", "p1", "p2", "pump_energy")
# The tests below reason about docs/model.md without external leakage (its first revision) unless
# they say otherwise: C_e = 0 is set explicitly; the leakage has tests of its own at the end.
NO_CE = {"C_e": 0.0}
# the integrator's error weights and default tolerances (test_default_tolerances holds them to
# the FMU's start values)
SCALE = ERROR_SCALE


@pytest.fixture(scope="module")
def reference():
    """docs/model.md integrated by scipy (LSODA, rtol 1e-10), written independently of the C."""
    return simulate_reference(NO_CE, GRID, U)


def start_plant(**params) -> Instance:
    """The plant FMU initialized with NO_CE and params, at the profile's first command."""
    inst = Instance("vsphs_plant")
    inst.slave.setupExperiment(startTime=0.0)
    inst.set(pump_speed_cmd=U[0], **{**NO_CE, **params})
    inst.slave.enterInitializationMode()
    inst.slave.exitInitializationMode()
    return inst


def run_profile(h: float, **params) -> dict[str, np.ndarray]:
    inst = start_plant(**params)
    n = int(round(HOLD / h))
    rows = [inst.get_reals(SIGNALS)]
    t = 0.0
    for k in range(len(GRID) - 1):
        for j in range(n):
            inst.set(pump_speed_cmd=U[k])
            inst.slave.doStep(t, h)
            t = GRID[k] + (j + 1) * h
        rows.append(inst.get_reals(SIGNALS))
    inst.free()
    out = np.array(rows)
    return {name: out[:, i] for i, name in enumerate(SIGNALS)}


def tolerance(signal: str, ref: np.ndarray, rtol: float, atol: float) -> float:
    """The error weight the integrator controls: atol*scale + rtol*|x| (hydraulics.h)."""
    return atol * SCALE[signal] + rtol * np.abs(ref).max()


def test_default_tolerances():
    md = read_model_description(str(fmu_path("vsphs_plant")))
    start = {v.name: v.start for v in md.modelVariables}
    assert (float(start["rtol"]), float(start["atol"])) == (RTOL, ATOL)
    assert start["valve_regimes"] == "true"


def test_profile_exercises_reversal_and_check_valve(reference):
    """The comparison below is only meaningful if the profile moves both ways and opens V6."""
    w = reference["velocity"]
    assert w.max() > 0.05 and w.min() < -0.05
    assert reference["p2"].min() < DEFAULT_PARAMS["p_tank"] - DEFAULT_PARAMS["p_crack"]


@pytest.mark.parametrize("h", [1e-4, 1e-3, 1e-2])
def test_agrees_with_independent_solution_within_its_tolerance(reference, h):
    """Angle, velocity and pressures of the full valve law (valve_regimes off) agree with the
    reference within the tolerance the FMU was given (its defaults RTOL, ATOL on the scaled
    states), at every step size; the default with the valve regimes has its own test below."""
    fmu = run_profile(h, valve_regimes=False)
    for signal in SCALE:
        err = np.abs(fmu[signal] - reference[signal]).max()
        assert err <= tolerance(signal, reference[signal], RTOL, ATOL), (signal, err)
    # docs/model.md's requirement on the defaults: the angle right to 1e-7 rad
    assert np.abs(fmu["angle"] - reference["angle"]).max() < 1e-7


def test_error_shrinks_with_the_tolerance(reference):
    """At rtol 1e-9 the errors fall below that tolerance too: the agreement above is limited by
    the FMU's tolerance, not by a modelling difference (the full valve law: the held regime's
    quasi-steady pressure is a model of its own, bounded in its test below)."""
    fmu = run_profile(1e-3, rtol=1e-9, atol=1e-10, valve_regimes=False)
    for signal in SCALE:
        err = np.abs(fmu[signal] - reference[signal]).max()
        assert err <= tolerance(signal, reference[signal], 1e-9, 1e-10), (signal, err)


def test_pump_energy_is_the_integral_of_pump_power(reference):
    """pump_energy is integrated as a state; it matches the reference's integral of
    w_p*D_P*(p1 - p2) to the relative tolerance times the work done on the way."""
    fmu = run_profile(1e-3)
    work = np.abs(np.diff(reference["pump_energy"])).sum()
    assert np.abs(fmu["pump_energy"] - reference["pump_energy"]).max() <= 1e-6 * work


def test_step_size_invariance(reference):
    """Results at h = 1e-4 and h = 1e-2 differ by no more than the tolerance (docs/model.md:
    the answer must not depend on the communication step beyond the tolerance), with the
    default valve regimes, which start each step from the state it is in."""
    fine, coarse = run_profile(1e-4), run_profile(1e-2)
    for signal in SCALE:
        diff = np.abs(fine[signal] - coarse[signal]).max()
        assert diff <= tolerance(signal, reference[signal], RTOL, ATOL), (signal, diff)


def equilibrium_speed(load_mass: float) -> float:
    p = DEFAULT_PARAMS
    dp = load_mass * p["g"] * p["drum_radius"] / p["D_A"]
    return p["C_t"] * dp / p["D_P"]


def hold(u: float, seconds: float, **params) -> np.ndarray:
    params = {**NO_CE, **params}
    inst = Instance("vsphs_plant")
    inst.slave.setupExperiment(startTime=0.0)
    inst.set(pump_speed_cmd=u, **params)
    inst.slave.enterInitializationMode()
    inst.slave.exitInitializationMode()
    rows = [inst.get_reals(["angle", "p1", "p2", "velocity", "angle_meas"])]
    n = int(round(seconds / 1e-3))
    for k in range(n):
        inst.slave.doStep(k * 1e-3, 1e-3)
        rows.append(inst.get_reals(["angle", "p1", "p2", "velocity", "angle_meas"]))
    inst.free()
    return np.array(rows)


@pytest.mark.parametrize("load_mass", [10.0, 15.0])
def test_equilibrium_holds_the_load(load_mass):
    """Started with init_equilibrium and the pump replacing exactly the leakage
    C_t*(p1 - p2), every derivative of docs/model.md is zero: the load stays put. Round-off
    in the right-hand side (terms of ~5 N*m cancelling at 1e-16 relative) can move it by far
    less than 1e-9 rad in 5 s."""
    x = hold(equilibrium_speed(load_mass), 5.0, load_mass=load_mass)
    assert np.abs(x[:, 0] - DEFAULT_PARAMS["phi0"]).max() < 1e-9
    assert np.abs(x[:, 1] - x[0, 1]).max() < 1e-3  # Pa
    assert np.all(x[:, 4] == x[0, 4])  # the encoder sees no motion


def test_without_the_leakage_flow_the_load_sinks():
    """The counter-check of the equilibrium test: with the pump stopped, leakage lets the
    load sink, by much more than the 1e-9 rad bound used above."""
    x = hold(0.0, 2.0, load_mass=10.0)
    assert x[-1, 0] < DEFAULT_PARAMS["phi0"] - 1e-3


def test_relief_valve_limits_chamber_pressure():
    """Pumping into chamber 1 against a load too heavy to lift (300 kg needs 25 MPa, relief at
    16 MPa) at a speed whose flow exceeds the leakage at the relief setting (C_t*p_relief =
    6.8e-5 m^3/s < D_P*8000 = 1.2e-4 m^3/s): the load sinks and V3 vents chamber 1. The relief
    flow is at most the flow into the chamber, Q_in <= D_P*w_p + D_A*|w|, so p1 stays within
    Q_in/K_rv + dp_smooth/2 of p_relief (the C1 corner adds at most dp_smooth/2)."""
    p = DEFAULT_PARAMS
    u = 8000.0
    x = hold(u, 2.0, load_mass=300.0, init_equilibrium=False)
    assert x[-1, 0] < p["phi0"] - 0.05  # the load sinks
    settled = x[500:]
    q_in = p["D_P"] * u + p["D_A"] * np.abs(settled[:, 3]).max()
    margin = q_in / p["K_rv"] + p["dp_smooth"] / 2
    assert settled[:, 1].max() <= p["p_relief"] + margin
    assert settled[:, 1].min() >= p["p_relief"]  # the valve, not something else, holds it


def test_check_valve_limits_suction():
    """The pump lifting the load sucks chamber 2 (u = +3000 rad/s): V6 opens below
    p_cv = p_tank - p_crack and refills it.  Where p2 is lowest, dp2/dt = 0, so V6's inflow
    K_cv*(p_cv - p2 - dp_smooth/2) equals what leaves the chamber there,
    Q_out = D_P*u - C_t*(p1 - p2) - D_A*w: the floor p_cv - dp_smooth/2 - Q_out/K_cv follows
    from the valve data and the state at that instant.  The sampled minimum is within 1 ms of
    the true one, where p2 moves by under 1 % of the valve's pressure drop (its time constant
    V2/(beta_e*K_cv) ~ 15 us is far shorter, so p2 follows the quasi-steady value).  A valve
    reversed, too weak or too strong misses the floor by far more."""
    p = DEFAULT_PARAMS
    u = 3000.0
    x = hold(u, 1.0, load_mass=10.0)   # columns angle, p1, p2, velocity, angle_meas
    i = int(np.argmin(x[:, 2]))
    p_cv = p["p_tank"] - p["p_crack"]
    q_out = p["D_P"] * u - p["C_t"] * (x[i, 1] - x[i, 2]) - p["D_A"] * x[i, 3]
    floor = p_cv - p["dp_smooth"] / 2 - q_out / p["K_cv"]
    assert x[i, 2] < p_cv - p["dp_smooth"]  # the valve was needed, beyond its corner
    assert abs(x[i, 2] - floor) <= 0.01 * (p_cv - floor), (x[i, 2], floor)


def test_external_leakage_agrees_with_independent_solution(reference):
    """docs/model.md's external leakage Q_e,i = C_e*(p_i - p_tank) out of each chamber: the FMU
    (with its analytic Jacobian entries -beta_e/V_i*C_e) against the scipy solution, at the
    default C_e = 0.011*C_t and at C_e = C_t, within the FMU's tolerance as above (the full
    valve law; with the valve regimes below)."""
    for c_e in (DEFAULT_PARAMS["C_e"], 4.267e-12):
        ref = simulate_reference({"C_e": c_e}, GRID, U)
        fmu = run_profile(1e-3, C_e=c_e, valve_regimes=False)
        for signal in SCALE:
            err = np.abs(fmu[signal] - ref[signal]).max()
            assert err <= tolerance(signal, ref[signal], RTOL, ATOL), (c_e, signal, err)
        # and the leakage is not negligible on this profile: C_e = 0 differs by far more
        diff = np.abs(ref["p2"] - reference["p2"]).max()
        assert diff > 100 * tolerance("p2", ref["p2"], RTOL, ATOL), (c_e, diff)


@pytest.mark.parametrize("c_e, tau_m", [(DEFAULT_PARAMS["C_e"], 0.0), (0.1 * 4.267e-12, 0.0),
                                        (4.267e-12, 0.0), (0.1 * 4.267e-12, 5e-3)])
def test_valve_regimes_agree_with_the_independent_solution(c_e, tau_m):
    """valve_regimes = true (the default; docs/model.md, "Valve regimes"): a chamber held open by its check
    valve has its pressure quasi-steady, where the full model (the independent solution)
    follows that value with the valve's time constant tau = V/(beta_e*(K_cv*s + C_i + C_e)).
    The held pressure therefore differs from the full model's by about tau times the pressure's
    rate while the valve is open, and a chamber whose valve closes keeps that difference (its
    own leakage time constant is seconds). Bound for p1, p2: the full model's tolerance
    atol*scale + rtol*|x| plus tau at the regime's smallest slope 0.1 and the largest chamber
    volume (205 us), times the largest |dp/dt| of the reference at a sample with that valve
    open. Angle and velocity: the full model's tolerance alone (the torque of a few pascals is
    far below it). And the regime is taken: fewer integrator steps than the full model on the
    same profile with the ideal motor; with the motor lag (whose state w_p enters the held
    pressure) the pump speed does not jump, and the regime saves nothing."""
    P = {**DEFAULT_PARAMS, "C_e": c_e, "tau_m": tau_m}
    ref = simulate_reference(P, GRID, U)
    fmu = run_profile(1e-3, C_e=c_e, tau_m=tau_m, valve_regimes=True)
    p_cv = P["p_tank"] - P["p_crack"]
    v_max = max(P["V01"] + P["D_A"] * P["phi_max"], P["V02"] - P["D_A"] * P["phi_min"])
    tau = v_max / (P["beta_e"] * (P["K_cv"] * 0.1 + P["C_t"] + 0.5 * P["C_e"]))
    rate = 0.0
    for k in range(1, len(GRID)):
        x = np.array([ref[n][k] for n in ("phi", "w", "p1", "p2", "wp", "E")])
        dx = HydraulicPlant(P, U[k - 1], 0.0).rhs(GRID[k], x)
        for i in (2, 3):
            if x[i] < p_cv:
                rate = max(rate, abs(dx[i]))
    for signal in SCALE:
        err = np.abs(fmu[signal] - ref[signal]).max()
        bound = tolerance(signal, ref[signal], RTOL, ATOL) + (tau * rate if signal[0] == "p"
                                                              else 0.0)
        assert err <= bound, (c_e, tau_m, signal, err, bound)
    held = steps_on_profile(C_e=c_e, tau_m=tau_m, valve_regimes=True)
    full = steps_on_profile(C_e=c_e, tau_m=tau_m, valve_regimes=False)
    if tau_m == 0.0:
        assert held < 0.9 * full, (held, full)
    else:  # the motor lag smooths the pump speed: no jump, no transient to save (8002 vs 7816)
        assert held < 1.1 * full, (held, full)


def steps_on_profile(**params) -> int:
    """Accepted integrator steps over the profile at h = 1 ms."""
    inst = start_plant(**params)
    t = 0.0
    for k in range(len(GRID) - 1):
        inst.set(pump_speed_cmd=U[k])
        for j in range(10):
            inst.slave.doStep(t, 1e-3)
            t = GRID[k] + (j + 1) * 1e-3
    n = inst.get("integrator_steps")
    inst.free()
    return n


def test_external_leakage_drains_the_mean_pressure():
    """With the pump stopped and both chambers at 5 MPa, the external leakage alone empties
    them towards the tank: the mean pressure decays with the time constant V_i/(beta_e*C_e),
    about 20 ms for chamber 1 at the default C_e, so 0.5 s leaves under 5 %; without it
    (C_e = 0) p1 + p2 stays within 1 % (the internal leakage only moves oil between the
    chambers, the unloaded vane barely moves)."""
    for c_e, expect_drain in ((4.267e-13, True), (0.0, False)):
        x = hold(0.0, 0.5, load_mass=0.0, init_equilibrium=False, p_base=5e6, C_e=c_e)
        total = x[:, 1] + x[:, 2]
        if expect_drain:
            assert total[-1] < 0.05 * total[0], total[-1]
        else:
            assert abs(total[-1] - total[0]) < 0.01 * total[0], (total[0], total[-1])


@pytest.mark.parametrize("params, expected", [
    ({"V01": 0.0}, "V01 = 0"),
    ({"J_A": -1.0, "load_mass": 0.0}, "J_A"),
    ({"D_A": 0.0}, "D_A = 0"),
    ({"beta_e": -1e9}, "beta_e = -1000000000"),
    ({"phi0": 4.0}, "phi0"),  # V2 = V02 - D_A*phi0 < 0
    ({"rtol": -1e-6}, "rtol = -"),
    ({"atol": 0.0}, "atol = 0"),
    ({"w_max": 0.0}, "w_max = 0"),
])
# (encoder_ppr = -1, outside its declared range, is refused by fmi2SetInteger already:
# tests/fmu/test_interface_table.py)
def test_non_physical_parameters_are_refused_by_name(params, expected):
    inst = Instance("vsphs_plant")
    inst.slave.setupExperiment(startTime=0.0)
    inst.set(**params)
    inst.slave.enterInitializationMode()
    with pytest.raises(FMICallException):
        inst.slave.exitInitializationMode()
    assert expected in inst.last_error(), inst.last_error()
    inst.slave.reset()  # the instance still answers
    inst.init()
    inst.slave.doStep(0.0, 1e-3)
    inst.free()


def test_encoder_quantization():
    """angle_meas = q*floor(angle/q + 0.5), q = 2*pi/(4*ppr); ppr = 0 turns it off."""
    for ppr in (5000, 360, 0):
        inst = Instance("vsphs_plant").init(encoder_ppr=ppr)
        for k in range(300):
            inst.set(pump_speed_cmd=5000.0)
            inst.slave.doStep(k * 1e-3, 1e-3)
        phi, meas = inst.get_reals(["angle", "angle_meas"])
        if ppr:
            q = 2 * math.pi / (4 * ppr)
            assert meas == q * math.floor(phi / q + 0.5)
            assert abs(meas - phi) <= q / 2
        else:
            assert meas == phi
        inst.free()
