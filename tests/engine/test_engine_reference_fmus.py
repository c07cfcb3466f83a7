"""The generic engine with FMUs written by someone else: the Modelica Association's
Reference-FMUs (tests/reference_fmus, FMI 2.0 and 3.0), alone and wired, with no study keys.

Each alone reproduces the result its authors ship (extra/org.fmi-standard.fmi-ls-ref/
<Model>_out.csv, made by their fmusim at the DefaultExperiment step) exactly: the same binary
stepped at the same communication points computes the same numbers, so the comparison is for
equality, not within a tolerance (the time columns differ by rounding only: fmusim accumulates
time, the engine uses the nanosecond grid; both are asserted)."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO
from vsphs.study.scenario import ScenarioError, load_scenario
from vsphs.engine import Simulator, simulate
from vsphs.engine.algorithms import MAX_INITIAL_PASSES

FMUS = Path(__file__).resolve().parents[1] / "reference_fmus"

#: model -> (communication step of its shipped result, stop time)
MODELS = {"VanDerPol": (0.01, 20.0), "BouncingBall": (0.01, 3.0), "Stair": (0.2, 10.0),
          "Feedthrough": (0.1, 2.0)}


def reference(fmu: Path, model: str) -> tuple[list[str], list[list[str]]]:
    with zipfile.ZipFile(fmu) as z:
        text = z.read(f"extra/org.fmi-standard.fmi-ls-ref/{model}_out.csv").decode()
    rows = list(csv.reader(text.splitlines()))
    return rows[0], rows[1:]


def scenario_file(tmp_path: Path, body: str, name: str = "system") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'name = "{name}"\n' + body)
    return path


def alone(tmp_path: Path, version: int, model: str, extra: str = "") -> Path:
    step, stop = MODELS[model]
    return scenario_file(tmp_path, f"stop_time = {stop}\nstep = {step}\n{extra}\n[fmus.m]\n"
                         f'fmu = "{FMUS / f"fmi{version}" / f"{model}.fmu"}"\n', model)


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", list(MODELS))
def test_reference_fmu_alone_reproduces_its_shipped_result(version, model):
    """Through the front door, vsphs.engine.simulate, with no scenario file."""
    fmu = FMUS / f"fmi{version}" / f"{model}.fmu"
    step, stop = MODELS[model]
    res = simulate({"m": fmu}, stop_time=stop, step=step)
    head, rows = reference(fmu, model)
    assert len(res.data) == len(rows)
    t_ref = np.array([float(r[0]) for r in rows])
    assert np.max(np.abs(res.time - t_ref)) <= 4 * np.finfo(float).eps * t_ref[-1]
    compared = 0
    for j, name in enumerate(head[1:], start=1):
        col = f"m.{name}"
        if col not in res.columns:
            # FMI 2.0's Feedthrough ships the FMI 3.0 table (Float32, Int8, ... columns it
            # does not have); String and Binary are not recorded by the engine
            assert version == 2 and model == "Feedthrough" or "String" in name \
                or "Binary" in name, f"{col} missing"
            continue
        ref = np.array([1.0 if r[j] == "true" else 0.0 if r[j] == "false" else float(r[j])
                        for r in rows])
        assert np.array_equal(res[col], ref), f"{col}: {np.max(np.abs(res[col] - ref))}"
        compared += 1
    assert compared >= {"Feedthrough": 5 if version == 2 else 13}.get(model, 1)
    if model == "Stair":
        # the FMU ends the simulation when its counter reaches 10 (FMI 2.0: fmi2Discard with
        # fmi2Terminated; FMI 3.0: terminateSimulation): a clean stop, marked incomplete
        assert not res.completed and res.stopped_at == pytest.approx(9.0)
        assert res.status == ("discarded" if version == 2 else "terminated")
        assert res["m.counter"][-1] == 10 and res.time[-1] == pytest.approx(9.0)
    else:
        assert res.completed and res.status == "completed"


def test_discarded_run_is_written_and_marked_incomplete(tmp_path):
    """`vsphs run` on Stair: the CSV holds the rows up to the last successful time, the meta
    says completed false and why, exit code 1."""
    out = tmp_path / "stair.csv"
    p = subprocess.run([sys.executable, "-m", "vsphs", "run",
                        str(alone(tmp_path, 2, "Stair")), "--out", str(out), "--json"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert p.returncode == 1, p.stderr
    report = json.loads(p.stdout)
    assert report["completed"] is False and report["status"] == "discarded"
    assert report["metrics"] is None and report["stopped_at"] == pytest.approx(9.0)
    meta = json.loads(out.with_name("stair.meta.json").read_text())
    assert meta["completed"] is False and "discard" in meta["error"] and meta["rows"] == 46


def test_wired_fmi2_and_fmi3_units(tmp_path):
    """FMI 2.0 VanDerPol feeds an FMI 3.0 Feedthrough: x0 is continuous, so the consumer
    steps first and reads x0 at the start of each step (its output lags one step)."""
    body = (f"stop_time = 1.0\nstep = 0.01\n"
            'connections = [["vdp.x0", "ft.Float64_continuous_input"]]\n'
            f'[fmus.vdp]\nfmu = "{FMUS / "fmi2" / "VanDerPol.fmu"}"\n'
            f'[fmus.ft]\nfmu = "{FMUS / "fmi3" / "Feedthrough.fmu"}"\n')
    sc = load_scenario(scenario_file(tmp_path, body))
    assert sc.order == ["ft", "vdp"]
    res = simulate(sc, progress=False)
    x0, out = res["vdp.x0"], res["ft.Float64_continuous_output"]
    assert out[0] == x0[0] == 2.0                       # initial value propagated
    assert np.array_equal(out[1:], x0[:-1])
    jac = simulate(sc, coupling="jacobi", progress=False)
    assert np.array_equal(jac["ft.Float64_continuous_output"][1:], jac["vdp.x0"][:-1])


def test_initial_values_propagate_through_a_chain(tmp_path):
    """a -> b -> c Feedthroughs, a's input start value 3: after initialization c's output is
    3 already (three passes: two that change something, one that finds nothing changed)."""
    ft = FMUS / "fmi2" / "Feedthrough.fmu"
    body = ("stop_time = 0.3\nstep = 0.1\n"
            'connections = [["a.Float64_continuous_output", "b.Float64_continuous_input"],\n'
            '  ["b.Float64_continuous_output", "c.Float64_continuous_input"]]\n'
            f'[fmus.a]\nfmu = "{ft}"\nparameters = {{ Float64_continuous_input = 3.0,'
            ' Int32_input = 7, Boolean_input = true, Enumeration_input = 2 }\n'
            f'[fmus.b]\nfmu = "{ft}"\n[fmus.c]\nfmu = "{ft}"\n')
    sc = load_scenario(scenario_file(tmp_path, body))
    with Simulator(sc) as sim:
        ex_res = sim.run(progress=False)
    assert np.all(ex_res["c.Float64_continuous_output"] == 3.0)
    # inputs are set in Initialization Mode (FMI: inputs there, parameters before)
    assert np.all(ex_res["a.Int32_output"] == 7) and np.all(ex_res["a.Boolean_output"] == 1)
    assert np.all(ex_res["a.Enumeration_output"] == 2)
    assert MAX_INITIAL_PASSES >= 3


def test_traced_path_logs_every_call_and_gives_the_same_bits(tmp_path):
    sc = load_scenario(alone(tmp_path, 2, "BouncingBall"))
    lines: list[str] = []
    with Simulator(sc, trace=lines.append) as sim:
        traced = sim.run(progress=False)
    fast = simulate(sc, progress=False)
    assert np.array_equal(traced.data.view(np.float64), fast.data.view(np.float64))
    text = "\n".join(lines)
    for call in ("fmi2Instantiate", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
                 "fmi2ExitInitializationMode", "fmi2DoStep", "fmi2GetReal", "fmi2Terminate"):
        assert call in text, call
    assert sum("fmi2DoStep" in ln for ln in lines) == sc.n_steps
    # the last step: from t_299 = 2.99 to exactly t_300 = 3 (the nanosecond grid)
    assert "[m] fmi2DoStep(2.99, 0.009999999999999787, 1) -> OK" in text


def test_fmi_log_flag_traces_to_stderr(tmp_path):
    p = subprocess.run([sys.executable, "-m", "vsphs", "run",
                        str(alone(tmp_path, 3, "VanDerPol")), "--fmi-log"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert p.returncode == 0, p.stderr
    assert p.stderr.count("fmi3DoStep") == 2000 and "fmi3InstantiateCoSimulation" in p.stderr


def test_substeps_divide_the_macro_step(tmp_path):
    """VanDerPol (a fixed-step Euler FMU) with substeps = 10 at h = 0.1 takes the same steps
    as at h = 0.01: the same states at every 0.1 s (to rounding of the substep times)."""
    fine = simulate(load_scenario(alone(tmp_path, 2, "VanDerPol")), progress=False)
    path = scenario_file(tmp_path, f"stop_time = 20.0\nstep = 0.1\n[fmus.m]\nfmu ="
                         f' "{FMUS / "fmi2" / "VanDerPol.fmu"}"\nsubsteps = 10\n', "coarse")
    coarse = simulate(load_scenario(path), progress=False)
    assert len(coarse.data) == 201
    np.testing.assert_allclose(coarse["m.x0"], fine["m.x0"][::10], rtol=0, atol=1e-12)


@pytest.mark.parametrize("setting, fragments", [
    ("e = nan", ["fmus.m.parameters.e", "finite", "nan", "[0.5, 1.0]"]),
    ("e = inf", ["fmus.m.parameters.e", "inf"]),
    ("e = 0.3", ["fmus.m.parameters.e", "0.3", "outside the declared range [0.5, 1.0]"]),
])
def test_loader_refuses_values_outside_the_declared_range(tmp_path, setting, fragments):
    path = alone(tmp_path, 2, "BouncingBall")
    path.write_text(path.read_text() + f"parameters = {{ {setting} }}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    for f in fragments:
        assert f in str(info.value), str(info.value)
    assert str(path) in str(info.value)


def test_enumeration_accepts_only_its_items(tmp_path):
    body = (f"stop_time = 0.2\nstep = 0.1\n[fmus.f]\nfmu = \"{FMUS / 'fmi2' / 'Feedthrough.fmu'}\""
            "\nparameters = { Enumeration_input = 3 }\n")
    with pytest.raises(ScenarioError, match=r"Enumeration_input: 3 is not an item of Option;"
                       r" expected one of 1 \(Option 1\), 2 \(Option 2\)"):
        load_scenario(scenario_file(tmp_path, body))


@pytest.mark.parametrize("value", ["nan", "inf", "2.0", "0.1"])
def test_cli_set_refuses_bad_values_with_exit_2(tmp_path, value):
    p = subprocess.run([sys.executable, "-m", "vsphs", "run",
                        str(alone(tmp_path, 2, "BouncingBall")), "--set", f"m.e={value}"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert p.returncode == 2, p.stderr
    assert "m.e" in p.stderr and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("time, ok", [(2.99, True), (2.995, False), (3.0, False)])
def test_events_that_would_never_apply_are_refused(tmp_path, time, ok):
    """The last step begins at 2.99 s: an event there is applied, one later never would be."""
    path = alone(tmp_path, 2, "BouncingBall", f"[[events]]\ntime = {time}\nset = {{ \"m.e\" ="
                 " 0.9 }\n")
    if ok:
        sc = load_scenario(path)
        assert simulate(sc, progress=False).completed
    else:
        with pytest.raises(ScenarioError, match="never be applied"):
            load_scenario(path)


def test_memory_bound_refuses_at_load_with_the_way_out(tmp_path, monkeypatch):
    """A result larger than VSPHS_MAX_RESULT_MB is refused at load, with its size and the
    [record] every that fits; with that setting it loads and keeps every n-th row."""
    # 10 kB against 2001 rows x (time, x0, x1 and the recorder's row index) x 8 B = 64 kB
    monkeypatch.setenv("VSPHS_MAX_RESULT_MB", "0.01")
    path = alone(tmp_path, 2, "VanDerPol")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "2001 rows x 3 columns" in msg and "every = 7" in msg     # ceil(64032/10485.76)
    path = alone(tmp_path, 2, "VanDerPol", "[record]\nevery = 7\n")
    sc = load_scenario(path)
    res = simulate(sc, progress=False)
    full = simulate(dataclasses.replace(sc, record_every=1), progress=False)
    assert len(res.data) == 287                # rows 0, 7, ..., 1995 and the last, 2000
    for col in res.columns:
        assert np.array_equal(res[col], np.append(full[col][::7], full[col][-1])), col


def test_record_every_keeps_the_last_point(tmp_path):
    path = alone(tmp_path, 2, "VanDerPol", "[record]\nevery = 7\n")
    res = simulate(load_scenario(path), progress=False)
    assert res.time[-1] == 20.0 and len(res.data) == 2000 // 7 + 2
    assert math.isclose(res.time[1], 0.07)


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_our_fmi3_builds_run_the_study_like_the_fmi2_ones(tmp_path, fmu_dir, coupling):
    """The FMI 3.0 builds of the three FMUs (build/fmi3, made from the same variable tables)
    run case 1 in the engine bit for bit like the FMI 2.0 ones."""
    from conftest import SCENARIOS, shortened
    fmi3 = fmu_dir / "fmi3"
    if not (fmi3 / "vsphs_plant.fmu").is_file():
        pytest.skip(f"no FMI 3.0 builds in {fmi3}")
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 3.0, (1.0, 3.0))
    two = simulate(load_scenario(path, controller="deso", fmu_dir=fmu_dir), coupling=coupling,
                   progress=False)
    sc3 = load_scenario(path, controller="deso", fmu_dir=fmi3)
    assert {f.fmi_version for f in sc3.fmus.values()} == {3}
    three = simulate(sc3, coupling=coupling, progress=False)
    assert two.columns == three.columns
    for col in two.columns:
        assert np.array_equal(two[col], three[col]), col


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_fmi2_and_fmi3_builds_mixed_in_one_scenario(tmp_path, fmu_dir, coupling):
    """FMI 2.0 and FMI 3.0 FMUs mixed in one scenario (the plant and the reference as FMI 3.0,
    the controller as FMI 2.0) give case 1 bit for bit like the all-FMI 2.0 system: the same
    model code behind both interfaces, and the engine converting nothing on the way."""
    from conftest import SCENARIOS, shortened
    fmi3 = fmu_dir / "fmi3"
    if not (fmi3 / "vsphs_plant.fmu").is_file():
        pytest.skip(f"no FMI 3.0 builds in {fmi3}")
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 3.0, (1.0, 3.0))
    text = path.read_text()
    for name in ("vsphs_plant", "vsphs_reference"):
        assert f'fmu = "{name}.fmu"' in text
        text = text.replace(f'fmu = "{name}.fmu"', f'fmu = "{(fmi3 / name).as_posix()}.fmu"')
    mixed_path = tmp_path / "mixed.toml"
    mixed_path.write_text(text)
    two = simulate(load_scenario(path, controller="deso", fmu_dir=fmu_dir), coupling=coupling,
                   progress=False)
    mixed = load_scenario(mixed_path, controller="deso", fmu_dir=fmu_dir)
    assert {n: f.fmi_version for n, f in mixed.fmus.items()} == {
        "reference": 3, "controller": 2, "plant": 3}
    res = simulate(mixed, coupling=coupling, progress=False)
    assert two.columns == res.columns
    for col in two.columns:
        assert np.array_equal(two[col], res[col]), col


def test_enumeration_items_survive_a_reader_that_retypes_to_integer():
    """FMI 2.0 reads and writes enumerations with fmi2Get/SetInteger; a reader that retypes
    the variable to Integer keeps its declared type, and the items are still enforced."""
    from fmpy import read_model_description
    from vsphs.engine import check_value
    md = read_model_description(str(FMUS / "fmi2" / "Feedthrough.fmu"))
    var = next(v for v in md.modelVariables if v.name == "Enumeration_input")
    var.type = "Integer"
    assert check_value(var, 2) == 2
    with pytest.raises(ValueError, match="not an item of Option"):
        check_value(var, 3)
