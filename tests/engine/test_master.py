"""The master with the real FMUs: closed loops, coupling semantics, CSV, errors, reuse."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from fmpy import extract
from fmpy.fmi2 import FMU2Slave
from fmpy.util import read_csv

from conftest import SCENARIOS, shortened
from vsphs.engine.execution import SimulationError
from vsphs.study.master import System
from vsphs.study.metrics import metrics_of
from vsphs.study.scenario import load_scenario
from vsphs.engine import Event
from vsphs.study.enumerations import ControllerMode

CONTROLLERS = ("deso", "seso", "pid")
CASES = ("case1_slow", "case2_fast")


@pytest.fixture
def short_case1(tmp_path, fmu_dir):
    """Case 1 cut to 2 s (metric window 1-2 s)."""
    return shortened(SCENARIOS / "case1_slow.toml", tmp_path, 2.0, (1.0, 2.0))


def run(path, fmu_dir, controller="deso", **kw):
    sc = load_scenario(path, controller=controller, fmu_dir=fmu_dir)
    with System(sc) as system:
        return system.run(progress=False, **kw)


# M_e [deg] over [1 s, 3 s] of the first 3 s, measured (deterministic runs): case 1 DESO 0.69,
# SESO 1.18, VF-PID 4.10; case 2 DESO 0.99, SESO 1.70, VF-PID 4.82. The bounds are 1.3 times
# these: room for a sound change of the observer or integrator numerics, none for a controller
# that tracks like the next worse one (DESO at SESO's error, SESO at VF-PID's).
M_E_BOUND = {"case1_slow": {"deso": 0.9, "seso": 1.55, "pid": 5.3},
             "case2_fast": {"deso": 1.3, "seso": 2.2, "pid": 6.3}}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_short_closed_loop_tracks(tmp_path, fmu_dir, case, controller):
    """Each controller closes the loop on each case: the angle follows the reference over the
    first 3 s within 1.3 times its measured maximum error (M_E_BOUND) and the metrics are
    finite."""
    path = shortened(SCENARIOS / f"{case}.toml", tmp_path, 3.0, (1.0, 3.0))
    res = run(path, fmu_dir, controller)
    assert res.completed and len(res.data) == 3001
    assert res.controller == controller
    m = metrics_of(res)
    assert all(math.isfinite(x) for x in (m.M_e, m.mu_e, m.sigma_e, m.energy))
    assert m.M_e < M_E_BOUND[case][controller], f"{controller} on {case}: M_e = {m.M_e} deg"


@pytest.fixture(scope="module")
def full_cases(fmu_dir):
    """Full-length results of both case studies for all controllers, computed once."""
    cache = {}

    def get(case):
        if case not in cache:
            sc = load_scenario(SCENARIOS / f"{case}.toml", fmu_dir=fmu_dir)
            with System(sc) as system:
                cache[case] = {c: system.run(progress=False,
                                             parameters={"controller.mode": m})
                               for c, m in zip(CONTROLLERS, (1, 2, 3))}
        return cache[case]
    return get


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_full_case_studies(full_cases, case):
    """The paper's case studies, full length, every controller: the run completes, the
    metrics are finite and the error stays bounded (a sanity bound, not the paper's figure)."""
    for controller, res in full_cases(case).items():
        m = metrics_of(res)
        assert res.completed and res.controller == controller
        assert all(math.isfinite(x) for x in (m.M_e, m.mu_e, m.sigma_e, m.energy))
        assert m.M_e < 10.0, f"{controller} on {case}: M_e = {m.M_e} deg"


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_ranking_of_the_controllers(full_cases, case):
    """What the default closed loop shows against the paper's Tables 2 and 3 (README,
    "Results"): both OFRBC controllers track far better than VF-PID; the disturbance observer
    lowers the error's spread sigma_e below SESO-OFRBC's (by 19 % and 12 %), as on the rig; the
    two peak errors M_e agree within 1 % (0.2 % and 0.3 %, below the discretization's own 0.4 %),
    which is a tie, not the rig's lead for DESO-OFRBC."""
    m = {c: metrics_of(r) for c, r in full_cases(case).items()}
    for c in ("deso", "seso"):
        assert 3.0 * m[c].M_e < m["pid"].M_e and 3.0 * m[c].sigma_e < m["pid"].sigma_e, c
    assert m["deso"].sigma_e < 0.95 * m["seso"].sigma_e
    assert abs(m["deso"].M_e - m["seso"].M_e) < 0.01 * m["seso"].M_e


def test_time_grid_and_row_zero(short_case1, fmu_dir):
    """t_k is the double nearest to k*h (k ms: k/1000 correctly rounded, as libcosim's integer
    nanoseconds give it), not accumulated; row 0 is the state after initialization."""
    res = run(short_case1, fmu_dir)
    assert np.array_equal(res.time, np.arange(2001) / 1000.0)
    assert res["plant.angle"][0] == pytest.approx(5 * math.pi / 180, abs=1e-12)
    assert res["reference.angle_ref"][0] == pytest.approx(5 * math.pi / 180, abs=1e-12)


def test_csv_round_trip(short_case1, fmu_dir, tmp_path):
    """The CSV written by the master reads back with fmpy.util.read_csv to the same array."""
    csv = tmp_path / "out.csv"
    res = run(short_case1, fmu_dir, csv=csv)
    back = read_csv(csv)
    assert back.dtype.names == res.data.dtype.names
    for name in res.data.dtype.names:
        assert np.array_equal(back[name], res.data[name]), name


def plain_loop(scenario, order=("controller", "plant", "reference"), jacobi=False):
    """A direct fmpy loop over the same FMUs, written independently of the master."""
    slaves = {}
    dirs = []
    for name, spec in scenario.fmus.items():
        d = extract(spec.path)
        dirs.append(d)
        md = spec.model
        s = FMU2Slave(guid=md.guid, unzipDirectory=d,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate()
        s.setupExperiment(startTime=scenario.start_time, stopTime=scenario.stop_time)
        for pname, value in spec.parameters.items():
            vr = [spec.variables[pname].valueReference]
            {"Real": lambda: s.setReal(vr, [value]),
             "Integer": lambda: s.setInteger(vr, [value]),
             "Boolean": lambda: s.setBoolean(vr, [value])}[spec.variables[pname].type]()
        slaves[name] = s
    vr = {q: scenario.variable(q).valueReference for q in
          [c.src for c in scenario.connections] + [c.dst for c in scenario.connections]
          + [r for r in scenario.record if scenario.variable(r).type == "Real"]}

    def get(q):
        return slaves[q.split(".")[0]].getReal([vr[q]])[0]

    def set_inputs(fmu):
        for c in scenario.connections:
            if c.dst_fmu == fmu:
                slaves[fmu].setReal([vr[c.dst]], [get(c.src)])

    for s in slaves.values():
        s.enterInitializationMode()
    snapshot = {c.src: get(c.src) for c in scenario.connections}
    for c in scenario.connections:
        slaves[c.dst_fmu].setReal([vr[c.dst]], [snapshot[c.src]])
    for s in slaves.values():
        s.exitInitializationMode()
    reals = [r for r in scenario.record if scenario.variable(r).type == "Real"]
    rows = [[get(q) for q in reals]]
    t0_ns, h_ns = round(scenario.start_time * 1e9), round(scenario.step * 1e9)
    for k in range(scenario.n_steps):
        # communication points: exact nanoseconds; each step ends where the next begins
        t = (t0_ns + k * h_ns) / 1e9
        h = (t0_ns + (k + 1) * h_ns) / 1e9 - t
        if jacobi:
            snapshot = {c.src: get(c.src) for c in scenario.connections}
            for c in scenario.connections:
                slaves[c.dst_fmu].setReal([vr[c.dst]], [snapshot[c.src]])
            for name in order:
                slaves[name].doStep(t, h)
        else:
            for name in order:
                set_inputs(name)
                slaves[name].doStep(t, h)
        rows.append([get(q) for q in reals])
    for s in slaves.values():
        s.terminate()
        s.freeInstance()
    return reals, np.array(rows)


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_master_equals_plain_loop(tmp_path, fmu_dir, coupling):
    """The master's closed loop is bit-identical to a plain fmpy loop with the same coupling."""
    path = shortened(SCENARIOS / "case2_fast.toml", tmp_path, 0.5, (0.0, 0.5))
    sc = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    with System(sc) as system:
        res = system.run(progress=False, coupling=coupling)
    names, ref = plain_loop(sc, jacobi=coupling == "jacobi")
    for j, name in enumerate(names):
        assert np.array_equal(res[name], ref[:, j]), name


def test_jacobi_delays_the_command_by_one_step(short_case1, fmu_dir):
    """Gauss-Seidel: the command computed at t_k drives the plant over [t_k, t_k+h], so the
    pump speed (ideal motor, tau_m = 0) at t_{k+1} equals the command recorded at t_{k+1}.
    Jacobi: the plant steps on the command of the previous communication point."""
    sc = load_scenario(short_case1, controller="pid", fmu_dir=fmu_dir)
    with System(sc) as system:
        gs = system.run(progress=False)
        ja = system.run(progress=False, coupling="jacobi")
    u_gs, w_gs = gs["controller.pump_speed_cmd"], gs["plant.pump_speed"]
    u_ja, w_ja = ja["controller.pump_speed_cmd"], ja["plant.pump_speed"]
    assert np.array_equal(w_gs[1:], u_gs[1:])
    assert np.array_equal(w_ja[1:], u_ja[:-1])
    assert u_ja[1] == u_gs[1]            # the first sample sees the same plant state
    assert not np.array_equal(u_ja, u_gs)


def test_rerun_after_reset_is_identical(short_case1, fmu_dir):
    """One System, reset between runs: the same run gives the same bits; other parameters
    give another result without re-extracting."""
    sc = load_scenario(short_case1, controller="deso", fmu_dir=fmu_dir)
    with System(sc) as system:
        a = system.run(progress=False)
        b = system.run(progress=False, parameters={"controller.mode": ControllerMode.VF_PID,
                                                   "plant.load_mass": 15.0})
        c = system.run(progress=False)
    assert b.controller == "pid" and b.parameter("plant.load_mass") == 15.0
    assert not np.array_equal(a["plant.angle"], b["plant.angle"])
    for name in a.columns:
        assert np.array_equal(a[name], c[name]), name


def test_event_changes_input_at_its_time(tmp_path, fmu_dir):
    """A timed event sets plant.tau_ext at the first t_k >= its time, before the step from t_k:
    the angle is unchanged up to t_k and differs from t_k + h on; the row of t_k + h (values
    read after the step ending there) is the first to show the new input."""
    path = shortened(SCENARIOS / "case1_load_step.toml", tmp_path, 2.0, (1.0, 2.0))
    text = path.read_text().replace("time = 15.0", "time = 0.9999999999999")
    path.write_text(text)
    with_event = run(path, fmu_dir)
    path.write_text(text.replace('"plant.tau_ext" = 5.0', '"plant.tau_ext" = 0.0'))
    without = run(path, fmu_dir)
    k = 1000                                             # t_k = 1.0
    assert with_event.time[k] == 1.0
    assert np.array_equal(with_event["plant.angle"][:k + 1], without["plant.angle"][:k + 1])
    assert with_event["plant.angle"][k + 1] < without["plant.angle"][k + 1]
    assert with_event["plant.p1"][k + 1] != without["plant.p1"][k + 1]


@pytest.mark.parametrize("variable, value, fragment", [
    ("plant.load_mass", -1.0, "load_mass"),
    ("plant.tau_ext", math.nan, "tau_ext"),
])
def test_fmu_error_mid_run(tmp_path, fmu_dir, variable, value, fragment):
    """An FMU that rejects a value mid-run stops the run with SimulationError naming the FMU,
    the time and its log message; the rows up to that time are kept and written. (The
    scenario loader refuses such values already; the event is built in code to reach the FMU.)"""
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 2.0, (1.0, 2.0))
    sc = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    sc = dataclasses.replace(sc, events=[Event(0.5, variable, value)])
    csv = tmp_path / "partial.csv"
    with System(sc) as system:
        for _ in range(2):                       # the system can be reset after an error
            with pytest.raises(SimulationError) as info:
                system.run(progress=False, csv=csv)
            err = info.value
            assert err.fmu == "plant" and err.time == 0.5
            assert err.status in ("error", "discard")
            assert fragment in str(err) and "plant" in str(err) and "0.5" in str(err)
            assert err.result is not None and not err.result.completed
            assert len(err.result.data) == 501 and err.result.time[-1] == 0.5
            assert np.all(np.isfinite(err.result["plant.angle"]))
            assert not any(fragment in m for _, _, m in system.units["controller"].log.messages)
    back = read_csv(csv)
    assert len(back) == 501


def test_a_unit_instantiated_anew_after_a_fatal_error_is_stepped(tmp_path, fmu_dir):
    """After a fatal error the unit is freed and instantiated anew at the next run: the
    algorithm and the timed events must call the new instance, giving the same bits as a
    fresh System (the load step scenario: an event on plant.tau_ext at 15 s, cut to 16 s)."""
    path = shortened(SCENARIOS / "case1_load_step.toml", tmp_path, 16.0, (10.0, 16.0))
    sc = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    assert sc.events
    with System(sc) as fresh:
        want = fresh.run(progress=False)
    with System(sc) as system:
        system.run(progress=False)
        for unit in system.units.values():
            unit.state = "fatal"          # as after fmi2Fatal: must not be reset, but remade
        got = system.run(progress=False)
    for col in want.columns:
        assert np.array_equal(want[col], got[col]), col
