"""Robust gain tuning (`vsphs tune`, `vsphs fair`) and parameter overlays (`--params-file`).

The runs are short: case 2 cut to 3 s (metrics over 1.5-3 s), budgets of 8-16 candidates,
VF-PID where the controller does not matter (its runs are the cheapest)."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, SCENARIOS
from vsphs.cli.main import main
from vsphs.study.overlay import check_overlay, overlay_parameters, read_overlay, write_overlay
from vsphs.study.scenario import ScenarioError, load_scenario
from vsphs.study.enumerations import ControllerMode
from vsphs.engine.errors import UsageError
from vsphs.study.tune import (Constraints, Objective, chatter_index, parse_space,
                              tune, violation)


def short_case2(tmp_path: Path, name: str = "short_case2", stop: float = 3.0) -> Path:
    """sweep_case2 (case 2 with its [sweep] table) cut to ``stop`` s, metrics over the last
    half, under another name (so that nothing maps it to the full-length cases)."""
    text = (SCENARIOS / "sweep_case2.toml").read_text()
    text = re.sub(r"(?m)^name = .*$", f'name = "{name}"', text)
    text = re.sub(r"(?m)^stop_time = .*$", f"stop_time = {stop!r}", text)
    text = re.sub(r"(?m)^metric_window = .*$", f"metric_window = [{stop / 2!r}, {stop!r}]", text)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "vsphs", *args], capture_output=True,
                          text=True, env=env, timeout=600)


# --- search space, objective, constraints (no FMU runs) ---------------------------------------

def test_default_spaces_are_log_where_gains_span_decades():
    deso = parse_space("deso")
    assert [p.name for p in deso] == ["k1", "k2", "k3", "omega1", "omega2"]
    assert [p.name for p in parse_space("seso")] == ["k1", "k2", "k3", "omega1"]
    assert [p.name for p in parse_space("pid")] == ["KP", "KI", "KD", "KV"]
    assert all(p.log for p in deso)
    # the paper's settings lie inside the default bounds
    for p, x in zip(parse_space("pid"), (3.5e4, 3.5e3, 5e2, 2e3)):
        assert p.low < x < p.high
        assert p.from_unit(p.to_unit(x)) == pytest.approx(x, rel=1e-12)
    # a narrow range (less than a decade) is searched linearly
    (k1,) = parse_space("deso", "k1", ["k1=50:120"])
    assert (k1.low, k1.high, k1.log) == (50.0, 120.0, False)
    assert k1.from_unit(0.5) == 85.0


@pytest.mark.parametrize("params, bounds, fragment", [
    ("k1,KP", None, "'KP' is not a tunable parameter of deso"),
    ("k1,k1", None, "named twice"),
    (None, ["k9=1:2"], "'k9' is not a tunable parameter"),
    ("k1", ["k2=1:2"], "not among the tuned parameters"),
    (None, ["k1=5"], "expected NAME=LOW:HIGH"),
    (None, ["k1=a:b"], "must be numbers"),
    (None, ["k1=10:1"], "LOW < HIGH"),
])
def test_bad_params_and_bounds_are_refused(params, bounds, fragment):
    with pytest.raises(UsageError, match=re.escape(fragment)):
        parse_space("deso", params, bounds)


def test_objective_expressions():
    row = {"M_e": 2.0, "sigma_e": 0.5, "mu_e": -0.25, "energy": 1000.0}
    assert Objective("M_e + 0.1*sigma_e + 1e-5*energy")(row) == 2.0 + 0.05 + 0.01
    assert Objective("abs(mu_e) + sigma_e**2")(row) == 0.25 + 0.25
    for bad in ("M_e + x", "__import__('os')", "M_e if 1 else 2", "max(M_e, 1)", "M_e +"):
        with pytest.raises(UsageError, match="--objective"):
            Objective(bad)


def test_chatter_index_separates_alternation_from_smooth_signals():
    k = np.arange(2000)
    assert chatter_index((-1.0) ** k) == pytest.approx(1.0)
    # a 0.2 Hz sine at 1 kHz sampling: second difference ~ (omega*Ts)^2 of the signal
    smooth = np.sin(2 * np.pi * 0.2 * k * 1e-3)
    assert chatter_index(smooth) < (2 * np.pi * 0.2 * 1e-3) ** 2
    assert chatter_index(np.zeros(10)) == 0.0


def test_constraint_violations_are_graded():
    c = Constraints(max_saturation=0.02, max_chatter=0.05)
    ok = {"completed": True, "fraction": 1.0, "M_e": 1.0, "sigma_e": 0.1,
          "saturated": 0.01, "chatter": 0.01}
    assert violation(ok, c) == (0.0, [])
    assert violation({**ok, "saturated": 0.04}, c) == (pytest.approx(1.0), ["saturated"])
    assert violation({**ok, "chatter": 0.1}, c)[1] == ["observer"]
    assert violation({**ok, "chatter": math.nan}, c) == (0.0, [])   # VF-PID: no observer
    early = violation({**ok, "completed": False, "fraction": 0.1}, c)
    late = violation({**ok, "completed": False, "fraction": 0.9}, c)
    assert early[1] == ["failed"] and early[0] > late[0] > 0   # a later failure is less bad


# --- overlays -------------------------------------------------------------------------------

def test_overlay_round_trips_exactly(tmp_path):
    values = {"controller.k1": 212.53476123456789, "controller.omega1": 1e-5 / 3,
              "plant.load_mass": 12}
    path = write_overlay(tmp_path / "o.toml", values, tuned_for="DESO-OFRBC",
                         comments=["objective: M_e", "seed 3"])
    o = read_overlay(path)
    assert o.parameters == values and o.tuned_for == "deso"
    assert o.comments[:2] == ("objective: M_e", "seed 3")
    assert overlay_parameters([o], "pid") == {}
    assert overlay_parameters([o], "deso") == values


@pytest.mark.parametrize("text, fragment", [
    ("[controller]\nk1 = 'x'\n", "controller.k1: expected a number"),
    ("k1 = 3\n", "k1: expected a table"),
    ('tuned_for = "lqr"\n[controller]\nk1 = 3\n', "tuned_for"),
    ("# nothing\n", "no parameters"),
    ("[controller\n", "not valid TOML"),
])
def test_bad_overlays_are_refused(tmp_path, text, fragment):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError, match=re.escape(fragment)):
        read_overlay(p)


def test_overlay_keys_must_be_parameters_of_the_scenario(tmp_path, fake_fmu_dir):
    sc = load_scenario(SCENARIOS / "case2_fast.toml", fmu_dir=fake_fmu_dir)
    for values, fragment in (({"controller.k9": 1.0}, "controller.k9: expected a parameter"),
                             ({"controller.mode": ControllerMode.DESO_OFRBC}, "tuned_for or --controller")):
        o = read_overlay(write_overlay(tmp_path / "o.toml", values))
        with pytest.raises(ScenarioError, match=re.escape(fragment)):
            check_overlay(sc, o)


def test_cli_usage_errors_exit_2(tmp_path, fake_fmu_dir, capsys):
    sc = str(short_case2(tmp_path))
    base = ["tune", sc, "--controller", "pid", "--out", str(tmp_path / "t.toml"),
            "--fmu-dir", str(fake_fmu_dir)]
    for extra, fragment in ((["--params", "KP,k1"], "'k1' is not a tunable parameter of pid"),
                            (["--bounds", "KP=1e3"], "expected NAME=LOW:HIGH"),
                            (["--bounds", "KX=1:2"], "'KX' is not a tunable"),
                            (["--objective", "M_e + speed"], "--objective"),
                            (["--budget", "0"], "--budget 0")):
        assert main(base + extra) == 2
        assert fragment in capsys.readouterr().err
    assert not (tmp_path / "t.toml").exists()
    bad = write_overlay(tmp_path / "bad.toml", {"controller.k9": 1.0})
    assert main(["run", sc, "--params-file", str(bad), "--fmu-dir", str(fake_fmu_dir)]) == 2
    assert "controller.k9" in capsys.readouterr().err


# --- tuning runs ------------------------------------------------------------------------------

def test_tuning_improves_vf_pid_on_a_short_case(tmp_path, fmu_dir):
    """16 CMA-ES candidates, seed 1, over 2 plant samples of case 2's [sweep] table: VF-PID's
    mean M_e falls from 4.32 deg (the paper's gains) to 0.2026 deg (measured, linux64). The bound
    0.22 deg leaves 8 % for last-bit differences of another platform's libm, which could change
    CMA-ES's ranking of two candidates; the default's value is a plain run (tight). The plant
    is the first-revision one (no external leakage: C_e = 0 where the plant has C_e), so
    that the figures do not move with that parameter's default."""
    path = short_case2(tmp_path)
    plant = load_scenario(path, fmu_dir=fmu_dir).fmus["plant"]
    sc = load_scenario(path, fmu_dir=fmu_dir,
                       parameters={"plant.C_e": 0.0} if "C_e" in plant.variables else {})
    res = tune(sc, "pid", objective="M_e", robust=2, budget=16, seed=1, workers=0,
               progress=False)
    assert res.start.admissible and res.start.objective == pytest.approx(4.3165, abs=1e-3)
    assert len(res.history) == 16 and res.runs == 2 * 17
    assert res.best.admissible and res.best.objective < 0.22
    assert res.best.objective < res.start.objective / 15
    for p in res.space:                         # the result lies inside the bounds
        assert p.low <= res.best.values[p.name] <= p.high


def test_same_seed_same_result_for_one_and_two_workers(tmp_path, fmu_dir):
    sc = load_scenario(short_case2(tmp_path), fmu_dir=fmu_dir)
    kw = dict(objective="M_e + 0.1*sigma_e", robust=2, budget=8, seed=5, progress=False)
    one = tune(sc, "pid", workers=1, **kw)
    two = tune(sc, "pid", workers=2, **kw)
    assert (one.workers, two.workers) == (1, 2)
    assert [e.score for e in one.history] == [e.score for e in two.history]
    assert [e.values for e in one.history] == [e.values for e in two.history]
    assert one.best.values == two.best.values
    other = tune(sc, "pid", workers=0, **{**kw, "seed": 6})
    assert [e.values for e in other.history] != [e.values for e in one.history]


def test_dask_cluster_gives_the_local_result(tmp_path, fmu_dir):
    """The runs on a Dask LocalCluster (FMUs sent as bytes) tune exactly as in this process."""
    distributed = pytest.importorskip("distributed")
    sc = load_scenario(short_case2(tmp_path, stop=1.0), fmu_dir=fmu_dir)
    kw = dict(robust=1, budget=4, seed=2, popsize=4, progress=False)
    local = tune(sc, "pid", workers=0, **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = tune(sc, "pid", scheduler=cluster.scheduler_address, **kw)
    assert remote.backend.startswith("dask") and remote.workers == 2
    assert [e.score for e in remote.history] == [e.score for e in local.history]
    assert remote.best.values == local.best.values


def test_interrupt_keeps_the_best_so_far(tmp_path, fmu_dir):
    """KeyboardInterrupt after the second generation: the result holds those two."""
    sc = load_scenario(short_case2(tmp_path, stop=2.0), fmu_dir=fmu_dir)
    seen = []

    def stop_after_two(res):
        seen.append(len(res.history))
        if len(seen) == 2:
            raise KeyboardInterrupt
    res = tune(sc, "pid", budget=200, seed=1, workers=0, popsize=4, progress=False,
               on_generation=stop_after_two)
    assert res.interrupted and seen == [4, 8] and len(res.history) == 8
    assert res.best.objective == min(e.objective for e in [res.start, *res.history]
                                     if e.admissible)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_or_sigterm_writes_the_best_result(tmp_path, fmu_dir, sig, code):
    """SIGINT (what Ctrl-C sends) or SIGTERM (a timeout, a CI cancel) to a running
    `vsphs tune` once a generation is done: exit code 130 or 143 (128 + the signal) and the
    overlay holds the best values so far."""
    sc = short_case2(tmp_path, stop=2.0)
    out = tmp_path / "best.toml"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "vsphs", "tune", str(sc), "--controller",
                             "pid", "--budget", "5000", "--workers", "1", "--progress",
                             "--out", str(out), "--fmu-dir", str(fmu_dir)],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
    seen = bytearray()

    def read():
        while chunk := proc.stderr.read1(256):
            seen.extend(chunk)
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    while b"best " not in seen and proc.poll() is None:   # readiness: a generation is done
        time.sleep(0.05)
    assert b"best " in seen, seen.decode(errors="replace")
    proc.send_signal(sig)
    rc = proc.wait(timeout=120)
    reader.join(timeout=10)
    assert rc == code, seen.decode(errors="replace")
    o = read_overlay(out)
    assert o.tuned_for == "pid" and set(o.parameters) == {
        "controller.KP", "controller.KI", "controller.KD", "controller.KV"}
    assert any(c.startswith("interrupted") for c in o.comments)
    assert b"wrote the best so far" in seen


def test_saturation_constraint_rejects_and_counts(tmp_path, fmu_dir):
    """With u_max = 20 rad/s the command saturates for most of every run: each run is
    rejected, counted, and the command exits 1 (no admissible candidate)."""
    sc = short_case2(tmp_path, stop=1.0)
    out = tmp_path / "sat.toml"
    r = cli("tune", str(sc), "--controller", "pid", "--budget", "4", "--workers", "0",
            "--set", "controller.u_max=20", "--out", str(out), "--holdout-samples", "0",
            "--holdout", str(sc), "--fmu-dir", str(fmu_dir), "--json")
    assert r.returncode == 1, r.stderr
    report = json.loads(r.stdout)
    assert report["rejected_runs"] == report["runs"] == 5
    assert report["rejected_candidates"] == 4
    assert all(h["rejected"] == ["sample 0: saturated"] for h in report["history"])
    assert "no admissible candidate" in r.stderr


def test_overlay_round_trips_through_params_file(tmp_path, fmu_dir):
    """The overlay `tune` writes gives `run`, `sweep` and `compare` exactly the tuned runs."""
    sc = short_case2(tmp_path)
    out = tmp_path / "pid.toml"
    r = cli("tune", str(sc), "--controller", "pid", "--budget", "8", "--robust", "2",
            "--workers", "0", "--out", str(out), "--holdout", str(sc), "--holdout-samples", "0",
            "--fmu-dir", str(fmu_dir), "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert {Path(f).name for f in report["files"].values()} == {"pid.toml", "pid.png", "pid.md"}
    tuned_nominal = report["scores"]["short_case2 nominal"]["tuned"]["M_e"]
    o = read_overlay(out)
    assert {k.split(".")[1]: v for k, v in o.parameters.items()} == report["tuned"]["values"]

    run = cli("run", str(sc), "--params-file", str(out), "--json", "--fmu-dir", str(fmu_dir))
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout)
    assert got["controller"] == "pid" and got["M_e"] == tuned_nominal       # the same run

    sw = cli("sweep", str(sc), "--samples", "2", "--workers", "0", "--controllers", "pid",
             "--params-file", str(out), "--out-dir", str(tmp_path / "sw"), "--no-plot",
             "--fmu-dir", str(fmu_dir))
    assert sw.returncode == 0, sw.stderr
    rows = (tmp_path / "sw" / "samples.csv").read_text().splitlines()[1:]
    m_e = [float(line.split(",")[8]) for line in rows]
    assert np.mean(m_e) == pytest.approx(report["tuned"]["objective"], rel=1e-12)

    cmp = cli("compare", str(sc), "--params-file", str(out), "--json", "--fmu-dir",
              str(fmu_dir))
    assert cmp.returncode == 0, cmp.stderr
    by = {row["controller"]: row for row in json.loads(cmp.stdout)["rows"]}
    assert by["pid"]["M_e"] == tuned_nominal          # the overlay applies to VF-PID's run
    assert by["deso"]["M_e"] != tuned_nominal         # and not to the others'
    cases = cli("cases", str(sc), "--params-file", str(out), "--out-dir", str(tmp_path / "c"),
                "--json", "--fmu-dir", str(fmu_dir))
    assert cases.returncode == 0, cases.stderr
    by = {row["controller"]: row for row in json.loads(cases.stdout)[0]["rows"]}
    assert by["pid"]["M_e"] == tuned_nominal
    # a scoped overlay does not fit another controller's run
    bad = cli("run", str(sc), "--params-file", str(out), "--controller", "deso",
              "--fmu-dir", str(fmu_dir))
    assert bad.returncode == 2 and "tuned for pid" in bad.stderr


def test_fair_command_writes_its_table(tmp_path, fmu_dir):
    """The whole fair comparison on two 1 s cases with a budget of 2: every file appears and
    the table has a row per controller, default and tuned on each case."""
    c1 = short_case2(tmp_path, name="tiny_a", stop=1.0)
    c2 = short_case2(tmp_path, name="tiny_b", stop=1.2)
    out = tmp_path / "fair"
    r = cli("fair", "--cases", f"{c1},{c2}", "--budget", "2", "--robust", "1",
            "--holdout-samples", "1", "--workers", "0", "--out-dir", str(out),
            "--fmu-dir", str(fmu_dir))
    assert r.returncode == 0, r.stderr
    for f in ("fair.md", "fair.json", "fair_M_e.png", "convergence_tiny_a.png",
              "convergence_tiny_b.png", "tiny_a/deso.toml", "tiny_b/pid.toml"):
        assert (out / f).is_file(), f
    md = (out / "fair.md").read_text()
    for name in ("DESO-OFRBC", "SESO-OFRBC", "VF-PID"):
        assert f"| {name} default |" in md
        assert (f"| {name} tuned on tiny_a (seed 1) |" in md
                and f"| {name} tuned on tiny_b (seed 1) |" in md)
    data = json.loads((out / "fair.json").read_text())
    assert data["budget"] == 2 and set(data["tunes"]) == {"tiny_a", "tiny_b"}


def test_fair_statistics_over_seeds_and_widened_held_out_plants_with_rig_effects(tmp_path,
                                                                                 fmu_dir):
    """Two seeds, the rig-limiting effects and held-out plants from a widened table: every
    tuning and held-out run carries the effects (with distinct noise seeds), no held-out plant is
    a tuning plant and each lies in the widened ranges, and the intervals in fair.json are the
    bootstrap of the per-run M_e over seeds x plants (the mean equals their plain mean)."""
    c = short_case2(tmp_path, name="tiny_s", stop=0.6)
    out = tmp_path / "fair"
    r = cli("fair", "--cases", str(c), "--controllers", "seso,pid", "--budget", "2",
            "--robust", "2", "--seeds", "2", "--rig", "--holdout-samples", "3",
            "--holdout-widen", "1.5", "--bootstrap", "500", "--workers", "0",
            "--out-dir", str(out), "--fmu-dir", str(fmu_dir))
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "fair.json").read_text())
    assert data["seeds"] == [1, 2] and data["rig"]["controller.command_delay"] == 1
    tune_s, held_s = data["tuning_samples"]["tiny_s"], data["holdout_samples"]["tiny_s"]
    assert [s["plant.noise_seed"] for s in tune_s] == [1, 2]
    assert [s["plant.noise_seed"] for s in held_s] == [1001, 1002, 1003]
    for s in tune_s + held_s:
        assert s["plant.noise_std"] > 0 and s["plant.tau_m"] == 5e-3
    keys = [k for k in held_s[0] if k.startswith("plant.") and k not in data["rig"]
            and k != "plant.noise_seed"]
    assert not {tuple(s[k] for k in keys) for s in tune_s} & {tuple(s[k] for k in keys)
                                                              for s in held_s}
    for s in held_s:   # J_A drawn within 0.15*[0.7, 1.3] (the 0.8..1.2 table widened x1.5)
        assert 0.15 * 0.7 - 1e-12 <= s["plant.J_A"] <= 0.15 * 1.3 + 1e-12
    where = next(w for w in data["intervals"] if "held-out" in w)
    iv = data["intervals"][where]["seso tuned"]
    runs = [data["scores"][where][f"seso tuned on tiny_s seed {s}"]["M_e_runs"] for s in (1, 2)]
    assert (iv["n_seeds"], iv["n_plants"]) == (2, 3)
    assert iv["mean"] == pytest.approx(np.mean(runs), rel=1e-12)
    assert iv["low"] <= iv["mean"] <= iv["high"]
    md = (out / "fair.md").read_text()
    assert "Ranking of the tuned controllers" in md and "95 %" in md
    for f in ("tiny_s/seso_seed1.toml", "tiny_s/seso_seed2.toml", "tiny_s/seso.toml",
              "convergence_tiny_s.png", "fair_M_e.png", "paired.md", "fair_paired.png"):
        assert (out / f).is_file(), f
    # the paired difference: its mean is the difference of the two controllers' plain means
    # on the same plants, and --from-json recomputes the same report from fair.json alone
    d = data["paired"][where]["seso - pid"]
    pid = [data["scores"][where][f"pid tuned on tiny_s seed {s}"]["M_e_runs"] for s in (1, 2)]
    assert d["mean"] == pytest.approx(np.mean(runs) - np.mean(pid), rel=1e-9, abs=1e-15)
    assert d["low"] <= d["mean"] <= d["high"] and (d["n_seeds"], d["n_plants"]) == (4, 3)
    first = (out / "paired.md").read_text()
    (out / "paired.md").unlink()
    again = cli("fair", "--from-json", str(out / "fair.json"), "--bootstrap", "500")
    assert again.returncode == 0, again.stderr
    assert (out / "paired.md").read_text() == first and "SESO-OFRBC - VF-PID" in first
    bad = cli("fair", "--from-json", str(out / "paired.md"))
    assert bad.returncode == 2 and "--from-json" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.parametrize("budget, fragment", [
    ("100000000000000000000", "--budget 100000000000000000000: expected an integer in"
                              " [1, 1000000]"),
    ("0", "--budget 0: expected an integer in [1, 1000000]"),
    ("1e20", "argument --budget: invalid int value: '1e20'"),
])
def test_an_unbounded_budget_is_refused_in_one_line(tmp_path, fmu_dir, budget, fragment):
    """A budget of 1e20 evaluations would run for ever: refused before any run, as is 0."""
    sc = short_case2(tmp_path, stop=1.0)
    r = cli("tune", str(sc), "--controller", "pid", "--budget", budget, "--workers", "0",
            "--out", str(tmp_path / "t.toml"), "--fmu-dir", str(fmu_dir))
    assert r.returncode == 2 and fragment in r.stderr, r.stderr[-2000:]
    assert "Traceback" not in r.stderr and not (tmp_path / "t.toml").exists()
