"""The command line: help, exit codes, one-line errors, JSON output."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from conftest import REPO, SCENARIOS, shortened


def cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vsphs", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=600, env={**os.environ, **(env or {})})


@pytest.mark.parametrize("command", [[], ["run"], ["compare"], ["plot"], ["cases"], ["describe"]])
def test_help_exits_zero(command):
    p = cli(*command, "--help")
    assert p.returncode == 0, p.stderr
    assert "usage:" in p.stdout


def test_no_command_is_a_usage_error():
    assert cli().returncode == 2


def test_bad_scenario_path_exits_2_with_one_line(tmp_path):
    p = cli("run", str(tmp_path / "missing.toml"))
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "missing.toml" in lines[0]


def test_malformed_scenario_exits_2(tmp_path, fake_fmu_dir):
    bad = tmp_path / "bad.toml"
    bad.write_text((SCENARIOS / "case1_slow.toml").read_text().replace("stop_time", "stoptime"))
    p = cli("describe", str(bad), "--fmu-dir", str(fake_fmu_dir))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "stoptime" in p.stderr and "bad.toml" in p.stderr


def test_describe_shipped(fake_fmu_dir):
    p = cli("describe", "case1_slow", "--fmu-dir", str(fake_fmu_dir))
    assert p.returncode == 0, p.stderr
    assert "controller -> " in p.stdout


def test_bad_set_value_exits_2(fake_fmu_dir):
    p = cli("run", "case1_slow", "--fmu-dir", str(fake_fmu_dir), "--set", "plant.load_mass=abc")
    assert p.returncode == 2 and "Traceback" not in p.stderr


def test_run_json(tmp_path, fmu_dir):
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 1.0, (0.5, 1.0))
    out = tmp_path / "r.csv"
    p = cli("run", str(path), "--controller", "pid", "--json", "--out", str(out))
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert data["controller"] == "pid" and data["steps"] == 1000
    assert out.is_file() and (tmp_path / "r.meta.json").is_file()


def test_simulation_error_exits_1(tmp_path, fmu_dir):
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 1.0, (0.5, 1.0))
    path.write_text(path.read_text().replace(
        "[metrics]", '[[events]]\ntime = 0.25\nset = { "plant.tau_ext" = 1e6 }\n\n[metrics]'))
    # a load torque inside tau_ext's range but 1e4 times what the actuator holds: the vane goes
    # through its stop and the plant's step fails (a value outside a declared range would be
    # refused at load, exit 2)
    p = cli("run", str(path))
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert "plant" in p.stderr and "0.25" in p.stderr


def test_compare_and_plot(tmp_path, fmu_dir):
    path = shortened(SCENARIOS / "case2_fast.toml", tmp_path, 1.0, (0.5, 1.0))
    p = cli("compare", str(path), "--json", "--plot-dir", str(tmp_path / "png"),
            "--out-dir", str(tmp_path / "csv"))
    assert p.returncode == 0, p.stderr
    table = json.loads(p.stdout)
    assert [r["controller"] for r in table["rows"]] == ["pid", "seso", "deso"]
    assert (tmp_path / "png" / "tracking.png").is_file()
    csvs = sorted((tmp_path / "csv").glob("*.csv"))
    assert [c.stem for c in csvs] == ["deso", "pid", "seso"]
    p = cli("plot", *map(str, csvs), "--out-dir", str(tmp_path / "png2"))
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "png2" / "x3.png").is_file()


def test_output_into_a_closed_pipe_ends_quietly(fake_fmu_dir):
    """`vsphs describe ... | head -1` style: the reader closes its end before the command
    writes. The command ends without a traceback or an "Exception ignored" report (Python flushes
    stdout at exit too); the exit code is 1, as Python's own convention for EPIPE."""
    p = subprocess.Popen([sys.executable, "-m", "vsphs", "describe", "case1_slow", "--fmu-dir",
                          str(fake_fmu_dir)], cwd=REPO, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait(timeout=120) == 1
    assert err == "", err


def test_a_set_typo_names_the_nearest_variable(fake_fmu_dir):
    p = cli("describe", "case1_slow", "--fmu-dir", str(fake_fmu_dir), "--set",
            "plant.load_mas=15")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "did you mean load_mass?" in lines[0], lines
    p = cli("describe", "case1_slow", "--fmu-dir", str(fake_fmu_dir), "--set",
            "plnat.load_mass=15")
    assert p.returncode == 2 and "did you mean plant?" in p.stderr, p.stderr
