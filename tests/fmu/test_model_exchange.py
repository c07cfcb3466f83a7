"""Model Exchange of the plant and the reference (FMI 2.0 and 3.0, the same FMUs as for
co-simulation): the host's solver (fmpy's CVode) integrates the plant's derivatives, and the
result agrees with the independent scipy solution of tests/plant_reference.py for a pump profile
that opens the check valve V6; the reference's outputs are its analytic trajectory, with time
events at its corners."""
from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model

from plant_reference import ATOL, DEFAULT_PARAMS, ERROR_SCALE, RTOL, simulate_reference

# The profile of tests/fmu/test_plant.py: reverses (800 +- 3000 rad/s), held over 10 ms intervals,
# sucks chamber 2 below the check valve's cracking pressure on the way down.
HOLD = 1e-2
T_END = 3.0
GRID = np.round(np.arange(0.0, T_END + HOLD / 2, HOLD), 12)
U = 3000.0 * np.sin(2 * np.pi * 0.4 * GRID[:-1]) + 800.0
SIGNALS = ("angle", "velocity", "p1", "p2", "pump_energy")
# the plant's nominal state magnitudes (fmu/plant/me.def): fmpy's CVode uses
# atol_i = rtol*nominal_i, so its error weight is rtol*(|x_i| + nominal_i)
NOMINAL = {"angle": 1.0, "velocity": 1.0, "p1": 1e6, "p2": 1e6, "pump_energy": 1e3}
VERSIONS = {"2.0": Path("."), "3.0": Path("fmi3")}


@pytest.fixture(scope="module")
def reference():
    return simulate_reference({}, GRID, U)


def zoh_input() -> np.ndarray:
    """The profile as fmpy input: each value at the start and at the end of its interval, so
    that the repeated times make fmpy hold it and stop the solver at every change (time
    events) instead of interpolating."""
    t = np.repeat(GRID, 2)[1:-1]
    return np.array(list(zip(t, np.repeat(U, 2))), dtype=[("time", float), ("pump_speed_cmd", float)])


def simulate_me(path: Path, rtol: float) -> dict[str, np.ndarray]:
    r = simulate_fmu(str(path), fmi_type="ModelExchange", solver="CVode", input=zoh_input(),
                     stop_time=T_END, output_interval=HOLD, relative_tolerance=rtol,
                     output=list(SIGNALS) + ["z_check_2"])
    # the row after the events at each grid point (states are continuous across them)
    rows = [np.nonzero(np.abs(r["time"] - t) <= 1e-12)[0][-1] for t in GRID]
    return {s: r[s][rows] for s in SIGNALS + ("z_check_2",)}


def errors(me, reference):
    return {s: float(np.abs(me[s] - reference[s]).max()) for s in SIGNALS}


@pytest.fixture(scope="module", params=list(VERSIONS))
def plant(request, fmu_dir):
    path = fmu_dir / VERSIONS[request.param] / "vsphs_plant.fmu"
    if not path.is_file():
        pytest.skip(f"{path} not built (make fmus)")
    return path


def test_profile_opens_the_check_valve(reference, plant):
    """The comparison is only meaningful if V6 opens: p2 falls below p_tank - p_crack, and the
    plant's event indicator z_check_2 changes sign there."""
    assert reference["p2"].min() < DEFAULT_PARAMS["p_tank"] - DEFAULT_PARAMS["p_crack"]
    me = simulate_me(plant, 1e-8)
    assert me["z_check_2"].max() > 0.0 > me["z_check_2"].min()


def test_cvode_agrees_with_independent_solution(reference, plant):
    """At CVode rtol 1e-8 every signal agrees with the scipy solution (rtol 1e-10) within the
    tolerance the co-simulation plant is held to in tests/fmu/test_plant.py (its default rtol and
    atol on the scaled states, tests/plant_reference.py), and within 100 times CVode's own local
    error weight rtol*(max|x| + nominal): a global error over the ~2000 steps of 3 s stays within two orders
    of the local one for a stable system."""
    me = simulate_me(plant, 1e-8)
    err = errors(me, reference)
    for s in ("angle", "velocity", "p1", "p2"):
        bound = ATOL * ERROR_SCALE[s] + RTOL * np.abs(reference[s]).max()
        assert err[s] <= bound, (s, err[s])
    for s in SIGNALS:
        assert err[s] <= 100 * 1e-8 * (np.abs(reference[s]).max() + NOMINAL[s]), (s, err[s])


def test_error_follows_the_host_solver_tolerance(reference, plant):
    """A hundredfold tighter CVode tolerance gives at least a tenfold smaller error: the
    agreement is limited by the host's solver, not by a difference between the FMU's
    derivatives and the equations of docs/model.md."""
    loose, tight = (errors(simulate_me(plant, rtol), reference) for rtol in (1e-8, 1e-10))
    for s in SIGNALS:
        assert tight[s] <= 0.1 * loose[s], (s, loose[s], tight[s])


def test_state_and_derivative_interface(fmu_dir):
    """Six continuous states in me.def's order with their nominals; the derivatives equal the
    right-hand side (der(angle) = velocity, der(pump_energy) = pump_power), and with the ideal
    motor the pump runs at sat(u, w_max) while the motor state stays put."""
    path = fmu_dir / "vsphs_plant.fmu"
    md = read_model_description(str(path))
    assert md.numberOfContinuousStates == 6 and md.numberOfEventIndicators == 8
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Model(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName="p")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal([vr["pump_speed_cmd"]], [2e4])  # beyond w_max = 1e4
    f.exitInitializationMode()
    f.newDiscreteStates()
    f.enterContinuousTimeMode()

    def read(fn, n):
        buf = (ctypes.c_double * n)()
        fn(buf, n)
        return list(buf)

    assert read(f.getNominalsOfContinuousStates, 6) == [1.0, 1.0, 1e6, 1e6, 1e3, 1e3]
    x = read(f.getContinuousStates, 6)
    x[1] = 0.3  # moving
    f.setContinuousStates((ctypes.c_double * 6)(*x), 6)
    dx = read(f.getDerivatives, 6)
    angle, w, p1, p2, ws, power = f.getReal([vr[n] for n in ("angle", "velocity", "p1", "p2",
                                                              "pump_speed", "pump_power")])
    assert dx[0] == w == 0.3
    assert ws == 1e4 and dx[4] == 0.0
    assert dx[5] == power == pytest.approx(1e4 * DEFAULT_PARAMS["D_P"] * (p1 - p2), rel=1e-15)
    z = read(f.getEventIndicators, 8)
    assert z[2] == pytest.approx(DEFAULT_PARAMS["p_relief"] - p1) and z[6] == pytest.approx(angle + 1.6)
    f.terminate()
    f.freeInstance()


@pytest.mark.parametrize("version", list(VERSIONS))
def test_reference_in_model_exchange_has_time_events_at_the_ramp_corners(fmu_dir, version):
    """Shape 3 (ramp over [t_start, t_start + duration]): the outputs at every output point are
    the analytic ramp, and fmpy stops at both corners (they appear as event rows)."""
    path = fmu_dir / VERSIONS[version] / "vsphs_reference.fmu"
    params = {"shape": 3, "offset": 0.1, "amplitude": 0.5, "t_start": 0.25, "duration": 0.5}
    r = simulate_fmu(str(path), fmi_type="ModelExchange", solver="CVode", stop_time=1.0,
                     output_interval=0.1, start_values=params,
                     output=["angle_ref", "angle_ref_der"])
    t = r["time"]
    expect = 0.1 + 0.5 * np.clip((t - 0.25) / 0.5, 0.0, 1.0)
    assert np.allclose(r["angle_ref"], expect, rtol=0, atol=1e-15)
    for corner in (0.25, 0.75):
        assert np.count_nonzero(np.abs(t - corner) < 1e-12) >= 2  # before and after the event
    assert r["angle_ref_der"][np.abs(t - 0.5) < 1e-12][0] == 1.0


def test_mixed_loop_example_matches_the_co_simulation_loop(fmu_dir):
    """docs/examples/mixed_loop.py (ME plant integrated by scipy against the CS controller and
    reference) over case 1's first 0.5 s equals the all-co-simulation loop with the same valve law
    (valve_regimes = false: Model Exchange has no held regime) within the plant's
    accuracy: the plant's own integrator keeps the angle within 1e-7 rad of the exact solution
    (docs/model.md, tests/fmu/test_plant.py) and the host's LSODA at rtol 1e-8 does better, so two
    loops fed the same commands differ by at most 2e-7 rad; the commands themselves agree to
    a part in 1e9 (the encoder quantizes the angle to 3e-4 rad, far above these differences)."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "docs" / "examples"))
    import mixed_loop
    from test_fmi3 import Loop

    me = mixed_loop.run(fmu_dir, 0.5)
    loop = Loop(fmu_dir, False, {"valve_regimes": False})
    cs = loop.run(0.5)
    loop.free()
    assert np.array_equal(cs[:, 0], me["time"])
    assert np.abs(cs[:, 2] - me["angle"]).max() <= 2e-7
    assert np.abs(cs[:, 1] - me["pump_speed_cmd"]).max() <= 1e-9 * np.abs(cs[:, 1]).max()
    for i, p in ((4, "p1"), (5, "p2")):
        assert np.abs(cs[:, i] - me[p]).max() <= 2 * (1e-7 * 1e6 + 1e-6 * np.abs(cs[:, i]).max())
