"""Engine-level behaviour seen from the command line and the Python API:
generic scenarios, FMU warnings reaching the user, atomic result files, Ctrl-C, output
locations checked before any work, sweep usage errors, appended and resumable sweeps, and a
Dask sweep against `dask scheduler` / `dask worker` started as separate processes."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, SCENARIOS, shortened
from vsphs.engine.results import ResultFileError, read_result
from vsphs.study.scenario import load_scenario
from vsphs.engine.results import Result, meta_path

ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def vsphs(*args: str, cwd: Path | None = None, timeout: float = 300,
          env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vsphs", *args], cwd=cwd or REPO,
                          capture_output=True, text=True, timeout=timeout, env=env or ENV)


def one_line_error(p: subprocess.CompletedProcess, *fragments: str) -> None:
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    for f in fragments:
        assert f in lines[0], lines[0]


@pytest.fixture(scope="module")
def case1_short(tmp_path_factory) -> Path:
    return shortened(SCENARIOS / "case1_slow.toml", tmp_path_factory.mktemp("c1"), 2.0,
                     (1.0, 2.0))


# --- generic scenarios ----------------------------------------------------------------------

PLANT_ALONE = """
name = "plant_alone"
stop_time = 1.0
step = 1e-3
[fmus.plant]
fmu = "vsphs_plant.fmu"
parameters = { load_mass = 10.0 }
"""

RENAMED = """
name = "renamed"
stop_time = 1.0
connections = [
  ["ref.angle_ref", "ctl.angle_ref"], ["ref.angle_ref_der", "ctl.angle_ref_der"],
  ["pl.angle_meas", "ctl.angle_meas"], ["ctl.pump_speed_cmd", "pl.pump_speed_cmd"],
]
[fmus.ref]
fmu = "vsphs_reference.fmu"
[fmus.ctl]
fmu = "vsphs_controller.fmu"
[fmus.pl]
fmu = "vsphs_plant.fmu"
"""


@pytest.mark.parametrize("text", [PLANT_ALONE, RENAMED], ids=["plant-alone", "ref-ctl-pl"])
def test_any_valid_scenario_runs_and_metrics_apply_only_where_signals_exist(
        tmp_path, fmu_dir, text):
    path = tmp_path / "generic.toml"
    path.write_text(text)
    out = tmp_path / "generic.csv"
    p = vsphs("run", str(path), "--fmu-dir", str(fmu_dir), "--out", str(out), "--json", "-q")
    assert p.returncode == 0, p.stderr
    report = json.loads(p.stdout)
    assert report["metrics"] is None and report["completed"]
    res = read_result(out)
    assert len(res.data) == 1001 and np.all(np.isfinite(res.data.view(np.float64)))
    p = vsphs("run", str(path), "--fmu-dir", str(fmu_dir), "-q")
    assert p.returncode == 0 and "no tracking metrics" in p.stdout
    # with [metrics] naming the renamed signals, the paper's metrics apply again
    if "ctl" in text:
        path.write_text(text.replace("[fmus.ref]", 'metric_window = [0.5, 1.0]\n[metrics]\n'
                                     'error = ["ref.angle_ref", "pl.angle"]\n[fmus.ref]'))
        p = vsphs("run", str(path), "--fmu-dir", str(fmu_dir), "--json", "-q")
        assert p.returncode == 0, p.stderr
        assert math.isfinite(json.loads(p.stdout)["M_e"])


@pytest.mark.parametrize("command", ["compare", "sweep", "cases"])
def test_commands_that_need_a_controller_say_so(tmp_path, fmu_dir, command):
    path = tmp_path / "generic.toml"
    path.write_text(RENAMED + ("\n[sweep]\nsamples = 2\nseed = 1\n[sweep.parameters]\n"
                               '"pl.J_A" = { uniform = [0.1, 0.2] }\n'
                               if command == "sweep" else ""))
    p = vsphs(command, str(path), "--fmu-dir", str(fmu_dir), "--out-dir", str(tmp_path / "o"))
    one_line_error(p, f"`{command}`", "'controller'", "ref, ctl, pl")


# --- FMU messages -----------------------------------------------------------------------------

def test_fmu_warnings_reach_stderr_json_and_meta(tmp_path, fmu_dir):
    """The plant's clipping warning (w_max = 3000 rad/s, below what the loop asks in every
    fast half-cycle of case 2's first 6 s: one warning per stretch of clipping) is reported once
    with its count on stderr, in --json and in the .meta.json; -q silences stderr only;
    --log-level error hides warnings."""
    case = shortened(SCENARIOS / "case2_fast.toml", tmp_path, 6.0, (1.0, 2.0))
    out = tmp_path / "r.csv"
    p = vsphs("run", str(case), "--fmu-dir", str(fmu_dir), "--set", "plant.w_max=3000",
              "--out", str(out), "--json")
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if "exceeds w_max" in ln]
    assert len(lines) == 1 and lines[0].startswith("vsphs: [plant] warning (x")
    count = int(lines[0].split("(x")[1].split(")")[0])
    assert count > 1
    report = json.loads(p.stdout)
    plant = [m for m in report["messages"] if m["fmu"] == "plant"]
    assert len(plant) == 1 and plant[0]["count"] == count and plant[0]["status"] == "warning"
    meta = json.loads(meta_path(out).read_text())
    assert any(m["fmu"] == "plant" and m["count"] == count for m in meta["messages"])
    quiet = vsphs("run", str(case), "--fmu-dir", str(fmu_dir), "--set",
                  "plant.w_max=3000", "-q")
    assert quiet.returncode == 0 and quiet.stderr == ""
    errors_only = vsphs("run", str(case), "--fmu-dir", str(fmu_dir), "--set",
                        "plant.w_max=3000", "--log-level", "error")
    assert errors_only.returncode == 0 and "warning" not in errors_only.stderr


# --- result files -----------------------------------------------------------------------------

def _result(rows: int) -> Result:
    data = np.zeros(rows, dtype=[("time", float), ("x.y", float)])
    data["time"] = np.arange(rows) * 0.1
    return Result(scenario="s", data=data)


def test_result_write_is_atomic(tmp_path, monkeypatch):
    """An interruption while the CSV is being written leaves the previous CSV and meta
    untouched and no temporary file behind."""
    csv = tmp_path / "r.csv"
    _result(5).write(csv)
    before = (csv.read_bytes(), meta_path(csv).read_bytes())
    import vsphs.engine.results as results

    def interrupted(path, data):
        Path(path).write_text("time,x.y\n0,0\n")      # half a file, then Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(results, "write_csv", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _result(1000).write(csv)
    assert (csv.read_bytes(), meta_path(csv).read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.meta.json"]


def test_reader_refuses_a_csv_whose_rows_do_not_match_its_meta(tmp_path):
    csv = tmp_path / "r.csv"
    _result(50).write(csv)
    lines = csv.read_text().splitlines()
    csv.write_text("\n".join(lines[:20]) + "\n")     # cut at a line boundary
    with pytest.raises(ResultFileError, match="19 rows, but r.meta.json records 50"):
        read_result(csv)
    p = vsphs("plot", str(csv), "--out-dir", str(tmp_path / "plots"))
    assert p.returncode == 2 and "rows" in p.stderr


def test_ctrl_c_during_a_run_leaves_previous_files_untouched(tmp_path, fmu_dir):
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 400.0, (10.0, 400.0))
    out = tmp_path / "r.csv"
    out.write_text("previous csv\n")
    meta_path(out).write_text("{\"previous\": true}\n")
    proc = subprocess.Popen([sys.executable, "-m", "vsphs", "run", str(path), "--fmu-dir",
                             str(fmu_dir), "--out", str(out), "--progress"], cwd=REPO, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = ""
    while "|" not in seen and proc.poll() is None:   # readiness: the bar of a running loop
        seen += proc.stderr.read(1)
    assert proc.poll() is None, "the run finished before the interrupt"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    err = seen + err
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert out.read_text() == "previous csv\n"
    assert meta_path(out).read_text() == "{\"previous\": true}\n"


# --- output locations -------------------------------------------------------------------------

def test_output_locations_are_checked_before_any_simulation(tmp_path, fmu_dir, case1_short):
    """Refused before any FMU is even extracted: the commands' FMU cache (a private one,
    vsphs.engine.fmucache) stays empty."""
    blocker = tmp_path / "F"
    blocker.write_text("a regular file")
    cache = tmp_path / "cache"
    env = {**ENV, "VSPHS_FMU_CACHE": str(cache)}
    one_line_error(vsphs("run", str(case1_short), "--fmu-dir", str(fmu_dir), "--out",
                         str(blocker / "x.csv"), env=env), "--out", "F")
    sweep = shortened(SCENARIOS / "sweep_case1.toml", tmp_path, 1.0, (0.5, 1.0))
    one_line_error(vsphs("sweep", str(sweep), "--fmu-dir", str(fmu_dir), "--out-dir",
                         str(blocker / "sweep"), "--workers", "0", env=env), "--out-dir")
    one_line_error(vsphs("compare", str(case1_short), "--fmu-dir", str(fmu_dir), "--out-dir",
                         str(blocker / "c"), env=env), "--out-dir")
    assert not cache.exists() or not any(cache.iterdir())   # nothing was extracted, let alone run
    assert blocker.read_text() == "a regular file"


def test_an_output_that_is_an_input_is_refused(tmp_path, fmu_dir, case1_short):
    text = case1_short.read_text()
    one_line_error(vsphs("run", str(case1_short), "--fmu-dir", str(fmu_dir), "--out",
                         str(case1_short)), "one of the run's inputs")
    assert case1_short.read_text() == text
    fmu = fmu_dir / "vsphs_plant.fmu"
    size = fmu.stat().st_size
    one_line_error(vsphs("run", str(case1_short), "--fmu-dir", str(fmu_dir), "--out",
                         str(fmu)), "one of the run's inputs")
    assert fmu.stat().st_size == size


# --- sweeps -----------------------------------------------------------------------------------

@pytest.mark.parametrize("args, fragment", [
    (["--seed", "-1"], "--seed -1"),
    (["--scheduler", "nonsense"], "--scheduler 'nonsense'"),
    (["--controllers", "deso,deso"], "deso is listed twice"),
    (["--controllers", ","], "--controllers ','"),
    (["--controllers", ""], "--controllers ''"),
    (["--controllers", "deso,lqr"], "lqr"),
])
def test_sweep_usage_errors_are_one_line(tmp_path, fmu_dir, args, fragment):
    sweep = shortened(SCENARIOS / "sweep_case1.toml", tmp_path, 1.0, (0.5, 1.0))
    one_line_error(vsphs("sweep", str(sweep), "--fmu-dir", str(fmu_dir), "--workers", "0",
                         "--out-dir", str(tmp_path / "o"), *args), fragment)


@pytest.fixture(scope="module")
def short_sweep(tmp_path_factory, fmu_dir):
    path = shortened(SCENARIOS / "sweep_case1.toml", tmp_path_factory.mktemp("sw"), 0.5,
                     (0.25, 0.5))
    return load_scenario(path, fmu_dir=fmu_dir)


def test_interrupted_sweep_keeps_finished_runs_and_resumes(tmp_path, short_sweep, monkeypatch):
    from vsphs.study import sweep as sweep_mod
    full = sweep_mod.run_sweep(short_sweep, samples=4, controllers=["deso", "pid"], workers=0,
                               progress=False)
    out = tmp_path / "samples.csv"
    real = sweep_mod._run_task
    calls = {"n": 0}

    def flaky(job, task):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real(job, task)

    monkeypatch.setattr(sweep_mod, "_run_task", flaky)
    with pytest.raises(sweep_mod.SweepInterrupted) as info:
        sweep_mod.run_sweep(short_sweep, samples=4, controllers=["deso", "pid"], workers=0,
                            progress=False, out_csv=out)
    assert info.value.done == 3 and info.value.total == 8
    assert "3 of 8 runs finished" in str(info.value) and "--resume" in str(info.value)
    partial = tmp_path / "samples.partial.csv"
    assert str(partial) in str(info.value) and not out.exists()
    assert len(partial.read_text().splitlines()) == 1 + 3
    monkeypatch.setattr(sweep_mod, "_run_task", real)
    calls["n"] = 0
    resumed = sweep_mod.run_sweep(short_sweep, samples=4, controllers=["deso", "pid"],
                                  workers=0, progress=False, out_csv=out, resume=True)
    assert list(sweep_mod.same_rows(full.rows, resumed.rows)) == []
    assert len(out.read_text().splitlines()) == 1 + 8 and not partial.exists()
    # resuming a complete sweep with more samples runs only the new ones
    calls["n"] = 0
    monkeypatch.setattr(sweep_mod, "_run_task", lambda job, task: (
        calls.__setitem__("n", calls["n"] + 1), real(job, task))[1])
    more = sweep_mod.run_sweep(short_sweep, samples=5, controllers=["deso", "pid"], workers=0,
                               progress=False, out_csv=out, resume=True)
    assert calls["n"] == 2 and len(more.rows) == 10
    assert list(sweep_mod.same_rows(full.rows, more.rows[:8])) == []
    monkeypatch.setattr(sweep_mod, "_run_task", real)
    # a file of another sweep (another seed) is not resumed into
    with pytest.raises(ValueError, match="belongs to another sweep"):
        sweep_mod.run_sweep(short_sweep, samples=4, seed=99, controllers=["deso", "pid"],
                            workers=0, progress=False, out_csv=out, resume=True)


@pytest.mark.parametrize("workers, sig, code", [("0", signal.SIGINT, 130),
                                                ("2", signal.SIGINT, 130),
                                                ("2", signal.SIGTERM, 143)])
def test_ctrl_c_during_a_sweep_exits_130_and_says_how_many(tmp_path, fmu_dir, workers, sig,
                                                          code):
    """Ctrl-C in a terminal reaches the whole process group (the worker processes too), and so
    does a SIGTERM of a CI cancel: the sweep stops at once, keeps the finished runs, exits
    128 + the signal and leaves no process behind."""
    sweep = shortened(SCENARIOS / "sweep_case1.toml", tmp_path, 1.0, (0.5, 1.0))
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "vsphs", "sweep", str(sweep), "--fmu-dir",
                             str(fmu_dir), "--workers", workers, "--samples", "4000",
                             "--out-dir", str(out), "--no-plot", "--controllers", "deso",
                             "--progress"],
                            cwd=REPO, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    seen = ""
    while "3/4000" not in seen and proc.poll() is None:   # readiness: 3 runs finished
        seen += proc.stderr.read(1)
    os.killpg(proc.pid, sig)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    err = seen + err
    assert proc.returncode == code, err
    assert not (out / "samples.csv").exists()
    kept = len((out / "samples.partial.csv").read_text().splitlines()) - 1
    assert kept >= 3 and f"{kept} of 4000 runs finished" in err and "--resume" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    # no worker process is left in the group (multiprocessing's resource tracker, the last
    # one, ends when it sees its pipe closed)
    for _ in range(50):
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("processes of the interrupted sweep are still running")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, proc: subprocess.Popen) -> None:
    """Until something listens on the port (or the process that should has exited)."""
    while proc.poll() is None:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise AssertionError(f"the scheduler exited ({proc.returncode}) before listening")


@pytest.mark.slow
def test_dask_sweep_with_scheduler_and_workers_as_separate_processes(tmp_path, short_sweep):
    """`dask scheduler` that cannot import vsphs and `dask worker` processes that can: the
    sweep runs and equals the in-process one sample for sample."""
    pytest.importorskip("distributed")
    from vsphs.study.sweep import run_sweep, same_rows
    dask = Path(sys.executable).with_name("dask")
    if not dask.is_file():
        pytest.skip(f"no dask command beside {sys.executable}")
    blocker = tmp_path / "no_vsphs"
    blocker.mkdir()
    # the scheduler's environment hides vsphs even if it is installed in this venv
    (blocker / "sitecustomize.py").write_text("import sys\nsys.modules['vsphs'] = None\n")
    sched_env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    sched_env["PYTHONPATH"] = str(blocker)
    check = subprocess.run([sys.executable, "-c", "import vsphs"], env=sched_env, cwd=tmp_path,
                           capture_output=True, text=True)
    assert check.returncode != 0, "the scheduler's environment can import vsphs"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port",
                               str(port), "--no-dashboard"], env=sched_env, cwd=tmp_path,
                              stdout=subprocess.DEVNULL, stderr=open(tmp_path / "s.log", "w"))]
    try:
        _wait_for_port(port, procs[0])    # readiness: the scheduler accepts connections
        procs.append(subprocess.Popen([str(dask), "worker", address, "--nworkers", "2",
                                       "--nthreads", "1", "--no-dashboard"], env=ENV,
                                      cwd=tmp_path, stdout=subprocess.DEVNULL,
                                      stderr=open(tmp_path / "w.log", "w")))
        from distributed import Client
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        local = run_sweep(short_sweep, samples=3, controllers=["deso", "pid"], workers=0,
                          progress=False)
        remote = run_sweep(short_sweep, samples=3, controllers=["deso", "pid"],
                           scheduler=address, progress=False)
        assert remote.workers == 2 and remote.backend == f"dask {address}"
        assert list(same_rows(local.rows, remote.rows)) == []
        assert "No module named 'vsphs'" not in (tmp_path / "s.log").read_text()
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGINT)
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.mark.parametrize("setting, fragment", [
    ("controller.mode=4294967297", "outside the declared range [1, 3]"),
    ("plant.encoder_ppr=4294967296", "outside the declared range"),
    ("plant.load_mass=nan", "finite"),
    ("plant.tau_ext=-inf", "finite"),
])
def test_set_refuses_values_the_fmu_could_not_hold(fmu_dir, case1_short, setting, fragment):
    """Integers beyond the 32-bit range would wrap on their way into the FMU; NaN and
    infinities are never parameter values: refused before anything runs, naming the key."""
    p = vsphs("run", str(case1_short), "--fmu-dir", str(fmu_dir), "--set", setting)
    one_line_error(p, setting.split("=")[0].split(".")[0], fragment)
    assert str(case1_short) in p.stderr
