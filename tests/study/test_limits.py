"""The actuator's limits reported to the user (vsphs.study.limits): a reference that leaves the
stroke warns at load, a run that reached an end stop or the relief valve warns at its end; each
one line with the time of first occurrence, in --json and in .meta.json. Values with units in
a scenario file are converted at load; a wrong dimension is a one-line load error."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
from scipy.optimize import brentq

from conftest import REPO, SCENARIOS
from vsphs.study.limits import LOAD_CHECK_POINTS
from vsphs.study.scenario import ScenarioError, load_scenario


def _with(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new)


def test_a_reference_in_degrees_typed_as_radians_warns_at_load_with_its_time(fmu_dir):
    """amplitude = 20 (meant as degrees): x1d = 5 deg + 20(1 - cos(0.1 pi t))(1 - exp(-t))
    rad first exceeds phi_max = 2.9 rad at the root t* of that equation (brentq). The check
    samples the reference every ceil(40000/2000) = 20 steps (0.02 s), so the reported time is
    the first such sample at or after t*: t* <= t < t* + 0.02 s."""
    sc = load_scenario(SCENARIOS / "case1_slow.toml", fmu_dir=fmu_dir,
                       parameters={"reference.amplitude": 20.0})
    (w,) = sc.limit_warnings
    assert w["kind"] == "stroke" and "\n" not in w["message"]
    offset = math.radians(5.0)
    t_star = brentq(lambda t: offset + 20.0 * (1 - math.cos(0.1 * math.pi * t))
                    * (1 - math.exp(-t)) - 2.9, 0.0, 5.0, xtol=1e-12)
    grid = 40.0 / LOAD_CHECK_POINTS
    assert t_star <= w["time"] < t_star + grid + 1e-9, (t_star, w["time"])
    assert f"t = {w['time']:.6g} s" in w["message"] and "phi_max" in w["message"]
    # the paper's case, and the same amplitude written with its unit, stay inside: no warning
    assert load_scenario(SCENARIOS / "case1_slow.toml", fmu_dir=fmu_dir).limit_warnings == []
    sc = load_scenario(SCENARIOS / "case1_slow.toml", fmu_dir=fmu_dir,
                       parameters={"reference.amplitude": "30 deg"})
    assert sc.limit_warnings == [] and sc.fmus["reference"].parameters["amplitude"] \
        == pytest.approx(math.radians(30.0), rel=1e-15)


def test_values_with_units_in_a_scenario_file(tmp_path, fmu_dir):
    text = (SCENARIOS / "case1_slow.toml").read_text()
    text = _with(text, "load_mass = 10.0", 'load_mass = "10000 g", p_relief = "160 bar"')
    (tmp_path / "u.toml").write_text(text)
    sc = load_scenario(tmp_path / "u.toml", fmu_dir=fmu_dir)
    assert sc.fmus["plant"].parameters["load_mass"] == 10.0          # pint: 10000 g, exact
    # bar is the plant's own DisplayUnit of Pa (factor = the double nearest 1e-5): 160/factor
    # is within one rounding (1 ulp, 2.2e-16 relative) of 16e6
    assert sc.fmus["plant"].parameters["p_relief"] == pytest.approx(16e6, rel=2.3e-16)
    (tmp_path / "bad.toml").write_text(_with(text, '"160 bar"', '"160 rpm"'))
    with pytest.raises(ScenarioError) as exc:
        load_scenario(tmp_path / "bad.toml", fmu_dir=fmu_dir)
    msg = str(exc.value)
    assert "\n" not in msg and "bad.toml" in msg and "p_relief" in msg and "'160 rpm'" in msg \
        and "Pa" in msg


def _short(tmp_path, stop: float = 3.0):
    text = (SCENARIOS / "case1_slow.toml").read_text()
    text = _with(text, "stop_time = 40.0", f"stop_time = {stop}")
    text = _with(text, "metric_window = [10.0, 40.0]", f"metric_window = [0.5, {stop}]")
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


def test_end_stop_and_relief_warn_at_the_end_of_the_run(tmp_path, fmu_dir):
    """With phi_max = 10 deg the case 1 reference (5 .. 17 deg in 3 s) leaves the stroke (a
    load-time warning), and VF-PID drives the vane into its upper end stop, where p1 builds up
    to the relief setting (160 bar). Each is reported once, with the first recorded time at
    which the angle reached phi_max (p1 reached p_relief), which the CSV itself confirms."""
    out = tmp_path / "r.csv"
    p = subprocess.run([sys.executable, "-m", "vsphs", "run", str(_short(tmp_path)),
                        "--controller", "pid", "--fmu-dir", str(fmu_dir), "--json", "-q",
                        "--out", str(out), "--set", "plant.phi_max=10deg"],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    report = json.loads(p.stdout)
    kinds = {w["kind"]: w for w in report["warnings"]}
    assert set(kinds) == {"stroke", "end_stop", "relief"}, report["warnings"]
    meta = json.loads(out.with_name("r.meta.json").read_text())
    assert meta["warnings"] == report["warnings"]
    warned = [ln for ln in p.stderr.splitlines() if ln.startswith("vsphs: warning: ")]
    assert len(warned) == 3 and all(w["message"] in p.stderr for w in report["warnings"])
    from fmpy.util import read_csv
    data = read_csv(str(out))
    first = data["time"][data["plant.angle"] >= math.radians(10.0)][0]
    assert kinds["end_stop"]["time"] == first and "upper end stop" in kinds["end_stop"]["message"]
    first = data["time"][data["plant.p1"] >= 160e5][0]
    assert kinds["relief"]["time"] == first and "plant.p1" in kinds["relief"]["message"]


def test_the_paper_case_runs_without_limit_warnings(tmp_path, fmu_dir):
    p = subprocess.run([sys.executable, "-m", "vsphs", "run", str(_short(tmp_path)),
                        "--controller", "deso", "--fmu-dir", str(fmu_dir), "--json", "-q"],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["warnings"] == [] and "warning" not in p.stderr


def test_a_wrong_dimension_on_the_command_line_is_one_line_at_load(fmu_dir):
    p = subprocess.run([sys.executable, "-m", "vsphs", "run", "case1_slow", "--fmu-dir",
                        str(fmu_dir), "--set", "plant.phi0=5 m"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    (line,) = p.stderr.strip().splitlines()
    assert "phi0" in line and "'5 m'" in line and "rad" in line
