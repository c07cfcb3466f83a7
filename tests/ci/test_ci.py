"""`baseline` and `check` for any scenario (docs/ci.md): the round trip, differing parameters
listed first, name mapping for plain fmpy results, JUnit XML, the usage errors, malformed or
truncated result files, and the documented pipeline's commands."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from fmpy import simulate_fmu
from fmpy.util import write_csv

from vsphs.cli.main import main
from vsphs.engine.results import Result
from conftest import CLOSED_LOOP

REPO = Path(__file__).resolve().parents[2]
SCENARIO = ("""
name = "short_step"
description = "Two seconds of case 1 with a load step at 1 s"
stop_time = 2.0
step = 1e-3
metric_window = [0.5, 2.0]
""" + CLOSED_LOOP + """parameters = { load_mass = 10.0 }
[[events]]
time = 1.0
set = { "plant.tau_ext" = 2.0 }
[metrics]
error = ["reference.angle_ref", "plant.angle"]
""")


@pytest.fixture(scope="module")
def work(tmp_path_factory, fmu_dir):
    d = tmp_path_factory.mktemp("ci")
    sc = d / "short.toml"
    sc.write_text(SCENARIO, encoding="utf-8")
    assert main(["baseline", str(sc), "--controllers", "deso,pid", "--out", str(d / "bl"),
                 "--fmu-dir", str(fmu_dir)]) == 0
    assert main(["run", str(sc), "--controller", "pid", "--out", str(d / "pid.csv"),
                 "--fmu-dir", str(fmu_dir), "--no-progress"]) == 0
    return d


def _junit(path: Path) -> dict[str, bool]:
    suite = ET.parse(path).getroot().find("testsuite")
    return {c.get("name"): c.find("failure") is None for c in suite.iter("testcase")}


def test_baseline_writes_results_and_manifest(work):
    manifest = json.loads((work / "bl" / "manifest.json").read_text())
    assert [r["name"] for r in manifest["runs"]] == ["deso", "pid"]
    assert manifest["scenario"]["name"] == "short_step"
    assert len(manifest["scenario"]["sha256"]) == 64
    assert set(manifest["fmus"]) == {"reference", "controller", "plant"}
    for run in manifest["runs"]:
        meta = json.loads((work / "bl" / run["file"]).with_suffix(".meta.json").read_text())
        assert meta["controller"] == run["name"] and meta["rows"] == run["rows"] == 2001


def test_check_against_a_baseline_passes_and_writes_junit(work, capsys):
    junit = work / "ok.xml"
    assert main(["check", str(work / "pid.csv"), str(work / "bl"), "--junit", str(junit)]) == 0
    assert "bl/pid.csv" in capsys.readouterr().out      # the pid run, not the deso one
    cases = _junit(junit)
    assert all(cases.values())
    assert "plant.angle" in cases and "parameters" in cases and "time range" in cases


def test_differing_parameters_come_first(work, capsys, fmu_dir):
    heavy = work / "heavy.csv"
    assert main(["run", str(work / "short.toml"), "--controller", "pid", "--set",
                 "plant.load_mass=20", "--out", str(heavy), "--fmu-dir", str(fmu_dir),
                 "--no-progress"]) == 0
    capsys.readouterr()
    junit = work / "heavy.xml"
    assert main(["check", str(heavy), str(work / "bl"), "--junit", str(junit)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("PARAMETERS: 1 differ")
    assert out[1].strip() == "PARAM plant.load_mass: result 20.0, reference 10.0"
    assert any(line.strip().startswith("DIFF plant.angle") for line in out[2:])
    cases = _junit(junit)
    assert not cases["parameters"] and not cases["plant.angle"]


def test_plain_fmpy_result_with_prefix_and_map(tmp_path, fmu_dir):
    """A plant run in plain fmpy (columns angle, p1, ...) against the same run stored with
    vsphs names: missing without a mapping, equal with --prefix plant. or --map."""
    r = simulate_fmu(str(Path(fmu_dir) / "vsphs_plant.fmu"), stop_time=0.5,
                     output_interval=1e-3, start_values={"pump_speed_cmd": 300.0},
                     output=["angle", "p1"])
    plain = tmp_path / "plain.csv"
    write_csv(str(plain), r)
    ref = r.copy()
    ref.dtype.names = ("time", "plant.angle", "plant.p1")
    Result(scenario="plain", data=ref).write(tmp_path / "ref.csv")
    assert main(["check", str(plain), str(tmp_path / "ref.csv")]) == 1
    assert main(["check", str(plain), str(tmp_path / "ref.csv"), "--prefix", "plant."]) == 0
    assert main(["check", str(plain), str(tmp_path / "ref.csv"), "--map", "angle=plant.angle",
                 "--map", "p1=plant.p1"]) == 0
    assert main(["check", str(plain), str(tmp_path / "ref.csv"), "--map", "nosuch=x"]) == 2


@pytest.mark.parametrize("args", [["--signals", "nosuch"], ["--tol", "plant.P1=5"],
                                  ["--signals", "plant.angle,plant.angle"], ["--signals", ","]])
def test_check_usage_errors_exit_2(work, capsys, args):
    assert main(["check", str(work / "pid.csv"), str(work / "bl"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vsphs: --")


@pytest.mark.parametrize("meta", ["[1, 2]", None])
@pytest.mark.parametrize("command", ["check", "plot"])
def test_malformed_meta_is_a_one_line_error(work, tmp_path, capsys, meta, command):
    csv = tmp_path / "r.csv"
    csv.write_bytes((work / "pid.csv").read_bytes())
    m = json.loads((work / "pid.meta.json").read_text())
    if meta is None:
        m["metric_window"] = 5
        meta = json.dumps(m)
    (tmp_path / "r.meta.json").write_text(meta)
    args = [str(csv), str(work / "bl")] if command == "check" else [str(csv), "--out-dir",
                                                                    str(tmp_path / "p")]
    assert main([command, *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "r.meta.json" in err[0], err


@pytest.mark.parametrize("command", ["check", "plot"])
def test_truncated_csv_is_refused(work, tmp_path, capsys, command):
    """A CSV cut short at a line boundary beside its complete run's metadata."""
    lines = (work / "pid.csv").read_text().splitlines(keepends=True)
    csv = tmp_path / "r.csv"
    csv.write_text("".join(lines[:500]))
    (tmp_path / "r.meta.json").write_bytes((work / "pid.meta.json").read_bytes())
    args = [str(csv), str(work / "bl")] if command == "check" else [str(csv), "--out-dir",
                                                                    str(tmp_path / "p")]
    assert main([command, *args]) == 2
    err = capsys.readouterr().err
    assert "499 rows" in err and "2001" in err


def test_documented_pipeline_runs(tmp_path, fmu_dir):
    """The commands of docs/ci.md: the baseline command, then the GitHub Actions job's `run`
    steps (except `make fmus`, which the test session has done), in a fresh folder."""
    text = (REPO / "docs" / "ci.md").read_text(encoding="utf-8")
    baseline_cmd = re.search(r"^\.venv/bin/python -m vsphs baseline .*$", text, re.M).group(0)
    workflow = yaml.safe_load(re.search(r"```yaml\n(.*?)```", text, re.S).group(1))
    steps = [s["run"] for s in workflow["jobs"]["check"]["steps"] if "run" in s]
    assert steps[0].strip() == "make fmus"
    (tmp_path / "scenarios").symlink_to(REPO / "scenarios")
    env = dict(os.environ, VSPHS_FMU_DIR=str(fmu_dir),
               PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    py = shlex.quote(sys.executable)
    for script in [baseline_cmd, *steps[1:]]:
        script = script.replace(".venv/bin/python", py)
        proc = subprocess.run(["bash", "-e", "-c", script], cwd=tmp_path, env=env,
                              capture_output=True, text=True)
        assert proc.returncode == 0, (script, proc.stdout[-2000:], proc.stderr[-2000:])
    for c in ("deso", "pid"):
        cases = _junit(tmp_path / "out" / f"{c}.xml")
        assert len(cases) > 10 and all(cases.values())
