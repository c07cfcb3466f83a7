"""Scenario loading and validation (no FMU binaries needed: interface-only FMUs)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from conftest import CLOSED_LOOP, SCENARIOS
from fakefmu import write_fake_fmus
from vsphs.engine.ordering import implied_order
from vsphs.study.paper import controller_mode
from vsphs.study.scenario import ScenarioError, load_scenario

SHIPPED = sorted(SCENARIOS.glob("*.toml"))

BASE = ('''
name = "t"
stop_time = 1.0
step = 1e-3
''' + CLOSED_LOOP + '''parameters = { load_mass = 10.0 }
''')


def write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def expect_error(path: Path, fmu_dir: Path, *fragments: str) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, fmu_dir=fmu_dir)
    msg = str(info.value)
    assert str(path) in msg, f"message does not name the file: {msg}"
    for f in fragments:
        assert f in msg, f"message lacks {f!r}: {msg}"
    return msg


def test_base_loads(tmp_path, fake_fmu_dir):
    sc = load_scenario(write(tmp_path, BASE, "ok.toml"), fmu_dir=fake_fmu_dir)
    assert sc.n_steps == 1000 and sc.coupling == "gauss-seidel"
    assert sc.fmus["plant"].parameters == {"load_mass": 10.0}


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenarios_load(path, fake_fmu_dir):
    """Every shipped scenario is valid against the FMUs' interfaces, for every controller (a
    plant-only scenario, without a controller, as it stands)."""
    alone = load_scenario(path, fmu_dir=fake_fmu_dir)
    if "controller" not in alone.fmus:
        assert alone.step == 1e-3 and alone.metrics.error is None and alone.signals
        return
    for ctrl, mode in (("deso", 1), ("seso", 2), ("pid", 3)):
        sc = load_scenario(path, fmu_dir=fake_fmu_dir, controller=ctrl)
        assert sc.fmus["controller"].parameters["mode"] == mode
        assert sc.controller == ctrl
        assert sc.step == 1e-3
        a, b = sc.metrics.window
        assert sc.start_time <= a < b <= sc.stop_time
        assert sc.metrics.error == ("reference.angle_ref", "plant.angle")


def test_paper_cases_match_spec_section_5(fake_fmu_dir):
    """The two case studies are docs/metrics.md (trajectory in radians, load, times)."""
    deg = math.pi / 180
    for name, amp, omega, mass, stop, window in (
            ("case1_slow", 30 * deg, 0.1 * math.pi, 10.0, 40.0, (10.0, 40.0)),
            ("case2_fast", 20 * deg, 0.4 * math.pi, 15.0, 20.0, (5.0, 20.0))):
        sc = load_scenario(SCENARIOS / f"{name}.toml", fmu_dir=fake_fmu_dir)
        ref = sc.fmus["reference"].parameters
        assert ref["shape"] == 1
        assert ref["offset"] == pytest.approx(5 * deg, rel=1e-15)
        assert ref["amplitude"] == pytest.approx(amp, rel=1e-15)
        assert ref["omega"] == pytest.approx(omega, rel=1e-15)
        assert ref["t_rise"] == 1.0
        assert sc.fmus["plant"].parameters["load_mass"] == mass
        assert (sc.stop_time, sc.metrics.window, sc.step) == (stop, window, 1e-3)
        assert sc.metrics.paper_case == int(name[4])


def test_dp10_changes_plant_and_nominal(fake_fmu_dir):
    sc = load_scenario(SCENARIOS / "case1_dp10.toml", fmu_dir=fake_fmu_dir)
    assert sc.fmus["plant"].parameters["D_P"] == 1.544e-7
    assert sc.fmus["controller"].parameters["nom_D_P"] == 1.544e-7


def test_load_step_event(fake_fmu_dir):
    sc = load_scenario(SCENARIOS / "case1_load_step.toml", fmu_dir=fake_fmu_dir)
    assert [(e.time, e.variable, e.value) for e in sc.events] == [(15.0, "plant.tau_ext", 5.0)]


def test_implied_order_controller_then_plant_reference_after_controller(fake_fmu_dir):
    """docs/cli.md, coupling: the controller reads angle_meas(t_k) and the reference at t_k, then its held
    command drives the plant over [t_k, t_k + h]."""
    sc = load_scenario(SCENARIOS / "case1_slow.toml", fmu_dir=fake_fmu_dir)
    assert not sc.order_explicit
    pos = {n: i for i, n in enumerate(sc.order)}
    assert pos["controller"] < pos["plant"]
    assert pos["controller"] < pos["reference"]


def test_cycle_is_an_error_naming_the_fmus(tmp_path):
    """If the plant declared angle_meas discrete, the constraints would form a cycle."""
    d = write_fake_fmus(tmp_path / "fmus", {"plant.angle_meas": {"variability": "discrete"}})
    msg = expect_error(write(tmp_path, BASE), d, "connections", "cycle", "controller", "plant")
    assert "order" in msg
    # an explicit order resolves it, and notes what it overrides
    ordered = BASE.replace("step = 1e-3\n",
                           'step = 1e-3\norder = ["controller", "plant", "reference"]\n')
    sc = load_scenario(write(tmp_path, ordered, "ordered.toml"), fmu_dir=d)
    assert sc.order == ["controller", "plant", "reference"] and sc.order_explicit
    assert any("plant.angle_meas" in n for n in sc.order_notes)


def test_implied_order_unit():
    assert implied_order(["a", "b", "c"], [("c", "a", ""), ("b", "a", "")]) == ["b", "c", "a"]
    with pytest.raises(ValueError, match="a, b"):
        implied_order(["a", "b", "c"], [("a", "b", "x"), ("b", "a", "y")])


def test_controller_mapping():
    assert [controller_mode(x) for x in ("deso", "SESO", "pid", 1, 2, 3, "3", "VF-PID")] == \
        [1, 2, 3, 1, 2, 3, 3, 3]
    for bad in ("lqr", 0, 4, True):
        with pytest.raises(ValueError):
            controller_mode(bad)


def test_bad_controller_argument(tmp_path, fake_fmu_dir):
    with pytest.raises(ScenarioError, match="controller"):
        load_scenario(write(tmp_path, BASE), fmu_dir=fake_fmu_dir, controller="lqr")


def test_default_step_is_controller_Ts(tmp_path, fake_fmu_dir):
    text = BASE.replace("step = 1e-3\n", "").replace(
        'fmu = "vsphs_controller.fmu"', 'fmu = "vsphs_controller.fmu"\nparameters = { Ts = 2e-3 }')
    sc = load_scenario(write(tmp_path, text, "ts.toml"), fmu_dir=fake_fmu_dir)
    assert sc.step == 2e-3 and sc.n_steps == 500


@pytest.mark.parametrize("edit, fragments", [
    # unknown keys
    (lambda t: t.replace('name = "t"', 'name = "t"\nstoptime = 3.0'), ["stoptime", "unknown key"]),
    (lambda t: t.replace('fmu = "vsphs_plant.fmu"', 'fmu = "vsphs_plant.fmu"\nparams = {}'),
     ["fmus.plant.params", "unknown key"]),
    (lambda t: t + '[[events]]\ntime = 0.5\nvalue = 1\n', ["events[0].value", "unknown key"]),
    (lambda t: t + 'connections = []\n', ["fmus.plant.connections", "top-level"]),
    # wrong types
    (lambda t: t.replace("stop_time = 1.0", 'stop_time = "1.0"'), ["stop_time", "number"]),
    (lambda t: t.replace("load_mass = 10.0", 'load_mass = "ten"'),
     ["fmus.plant.parameters.load_mass", "Real"]),
    (lambda t: t.replace("load_mass = 10.0", "encoder_ppr = 5000.5"),
     ["fmus.plant.parameters.encoder_ppr", "Integer"]),
    (lambda t: t.replace("load_mass = 10.0", "init_equilibrium = 1"),
     ["fmus.plant.parameters.init_equilibrium", "Boolean"]),
    (lambda t: t.replace('step = 1e-3', 'step = 1e-3\ncoupling = "Jacobi"'), None),
    (lambda t: t.replace('step = 1e-3', 'step = 1e-3\ncoupling = "newton"'), ["coupling", "jacobi"]),
    (lambda t: t.replace("stop_time = 1.0", "stop_time = 1.0005"), ["stop_time", "multiple"]),
    # missing FMU / bad names
    (lambda t: t.replace("vsphs_plant.fmu", "nonexistent.fmu"), ["fmus.plant.fmu", "not found"]),
    (lambda t: t.replace("load_mass = 10.0", "mass = 10.0"),
     ["fmus.plant.parameters.mass", "no variable"]),
    (lambda t: t.replace("load_mass = 10.0", "angle = 0.1"),
     ["fmus.plant.parameters.angle", "output"]),
    (lambda t: t.replace('"plant.angle_meas"', '"plant.angle_mes"'),
     ["connections[2]", "angle_mes"]),
    (lambda t: t.replace('"plant.angle_meas"', '"plnt.angle_meas"'),
     ["connections[2]", "unknown FMU"]),
    # bad connections
    (lambda t: t.replace('["plant.angle_meas", "controller.angle_meas"]',
                         '["plant.angle_meas", "controller.angle_ref"]'),
     ["connections[2]", "controller.angle_ref", "already connected"]),
    (lambda t: t.replace('["plant.angle_meas", "controller.angle_meas"]',
                         '["plant.angle_meas", "controller.x2_hat"]'),
     ["connections[2]", "plant.angle_meas -> controller.x2_hat", "expected an input"]),
    (lambda t: t.replace('["plant.angle_meas", "controller.angle_meas"]',
                         '["controller.angle_meas", "plant.tau_ext"]'),
     ["connections[2]", "expected an output"]),
    (lambda t: t.replace('["plant.angle_meas", "controller.angle_meas"]',
                         '["plant.velocity", "controller.angle_meas"]'),
     ["connections[2]", "units differ"]),
    # events
    (lambda t: t + '[[events]]\ntime = 0.5\nset = { "plant.J_A" = 0.2 }\n',
     ["events[0].set.plant.J_A", "fixed parameter"]),
    (lambda t: t + '[[events]]\ntime = 0.5\nset = { "plant.pump_speed_cmd" = 1.0 }\n',
     ["events[0].set.plant.pump_speed_cmd", "connected input"]),
    (lambda t: t + '[[events]]\ntime = 0.5\nset = { "plant.angle" = 1.0 }\n',
     ["events[0].set.plant.angle", "output"]),
    (lambda t: t + '[[events]]\ntime = 5.0\nset = { "plant.tau_ext" = 1.0 }\n',
     ["events[0].time"]),
    (lambda t: t + '[[events]]\ntime = 0.5\nset = { "plant.tau_ext" = true }\n',
     ["events[0].set.plant.tau_ext", "Real"]),
    # record / metrics / order
    (lambda t: t + '[record]\nvariables = ["plant.nothing"]\n', ["record.variables[0]"]),
    (lambda t: t + '[metrics]\nerror = ["plant.angle"]\n', ["metrics.error"]),
    (lambda t: t.replace('step = 1e-3', 'step = 1e-3\norder = ["plant", "controller"]'),
     ["order", "exactly once"]),
    (lambda t: t.replace('step = 1e-3', 'step = 1e-3\nmetric_window = [0.5, 2.0]'),
     ["metric_window"]),
    (lambda t: t.replace('name = "t"\n', ''), ["name", "missing"]),
    (lambda t: t + "[fmus.broken\n", ["not valid TOML"]),
])
def test_malformed_scenarios(tmp_path, fake_fmu_dir, edit, fragments):
    text = edit(BASE)
    if fragments is None:       # an edit that keeps the file valid
        load_scenario(write(tmp_path, text), fmu_dir=fake_fmu_dir)
        return
    expect_error(write(tmp_path, text), fake_fmu_dir, *fragments)


def test_missing_file(tmp_path, fake_fmu_dir):
    expect_error(tmp_path / "none.toml", fake_fmu_dir, "cannot read")


def test_parameter_override_checked(tmp_path, fake_fmu_dir):
    p = write(tmp_path, BASE, "ok.toml")
    sc = load_scenario(p, fmu_dir=fake_fmu_dir, parameters={"plant.load_mass": 15})
    assert sc.fmus["plant"].parameters["load_mass"] == 15.0
    with pytest.raises(ScenarioError, match="plant.angle"):
        load_scenario(p, fmu_dir=fake_fmu_dir, parameters={"plant.angle": 1.0})


def test_default_record_is_every_output(tmp_path, fake_fmu_dir):
    sc = load_scenario(write(tmp_path, BASE, "ok.toml"), fmu_dir=fake_fmu_dir)
    for f in sc.fmus.values():
        for out in f.outputs():
            assert f"{f.name}.{out}" in sc.record
    assert len(sc.record) == len(set(sc.record))


def test_fmu_dir_from_environment(tmp_path, fake_fmu_dir, monkeypatch):
    monkeypatch.setenv("VSPHS_FMU_DIR", str(fake_fmu_dir))
    sc = load_scenario(write(tmp_path, BASE, "ok.toml"))
    assert sc.fmus["plant"].path.parent == fake_fmu_dir
