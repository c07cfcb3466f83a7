"""Monte Carlo sweeps: the [sweep] table, reproducible samples, and the same results sample for
sample whether the runs execute in this process, on 1 or 2 local worker processes or on a Dask
cluster (short runs: 1 s of case 1, a few samples)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import CLOSED_LOOP, REPO, SCENARIOS, shortened
from vsphs.study.scenario import ScenarioError, load_scenario
from vsphs.study.sweep import draw_samples, run_sweep, same_rows

SWEEP = ('''
name = "t"
stop_time = 1.0
step = 1e-3
metric_window = [0.5, 1.0]
''' + CLOSED_LOOP + '''parameters = { load_mass = 10.0 }
[metrics]
error = ["reference.angle_ref", "plant.angle"]
energy = "plant.pump_energy"
[sweep]
samples = 3
seed = 7
controllers = ["deso", "pid"]
[sweep.parameters]
"plant.J_A" = { uniform = [0.12, 0.18] }
"plant.load_mass" = { normal = [10.0, 1.0] }
"plant.beta_e" = { scale = [0.8, 1.2] }
''')


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# --- the [sweep] table -----------------------------------------------------------------------

def test_sweep_table_loads(tmp_path, fake_fmu_dir):
    sc = load_scenario(write(tmp_path, SWEEP), fmu_dir=fake_fmu_dir)
    sw = sc.sweep
    assert (sw.samples, sw.seed, sw.controllers) == (3, 7, ("deso", "pid"))
    assert [(p.name, p.kind, p.a, p.b) for p in sw.parameters] == [
        ("plant.J_A", "uniform", 0.12, 0.18), ("plant.load_mass", "normal", 10.0, 1.0),
        ("plant.beta_e", "scale", 0.8, 1.2)]
    assert sw.parameters[1].nominal == 10.0            # the scenario's value
    assert sw.parameters[2].nominal == 1.5e9           # the FMU's start value


def test_shipped_sweeps_load(fake_fmu_dir):
    for name in ("sweep_case1", "sweep_case2"):
        sc = load_scenario(SCENARIOS / f"{name}.toml", fmu_dir=fake_fmu_dir)
        assert sc.sweep is not None and sc.sweep.controllers == ("deso", "seso", "pid")


@pytest.mark.parametrize("old, new, fragments", [
    ("samples = 3", "samples = 0", ["sweep.samples", ">= 1"]),
    ("seed = 7", "seed = -1", ["sweep.seed", ">= 0"]),
    ("seed = 7", "", ["sweep.seed", "missing"]),
    ('controllers = ["deso", "pid"]', 'controllers = ["lqr"]', ["sweep.controllers[0]", "lqr"]),
    ("uniform = [0.12, 0.18]", "uniform = [0.18, 0.12]", ["sweep.parameters.plant.J_A.uniform",
                                                          "low < high"]),
    ("normal = [10.0, 1.0]", "normal = [10.0, 0.0]", ["plant.load_mass.normal", "deviation"]),
    ("uniform = [0.12, 0.18]", "triangular = [0.12, 0.18]", ["plant.J_A", "uniform"]),
    ("uniform = [0.12, 0.18]", 'uniform = [0.12, "x"]', ["plant.J_A.uniform", "two finite"]),
    ('"plant.J_A"', '"plant.J_B"', ["sweep.parameters.plant.J_B", "no variable"]),
    ('"plant.J_A"', '"plant.encoder_ppr"', ["plant.encoder_ppr", "only Real"]),
    ('"plant.J_A"', '"plant.pump_speed_cmd"', ["plant.pump_speed_cmd", "connected input"]),
    ('"plant.J_A"', '"plant.angle"', ["plant.angle", "output"]),
    ("samples = 3", "samples = 3\nsize = 4", ["sweep.size", "unknown key"]),
])
def test_bad_sweep_tables(tmp_path, fake_fmu_dir, old, new, fragments):
    """A malformed [sweep] table fails on load, naming the file and the key."""
    assert old in SWEEP
    path = write(tmp_path, SWEEP.replace(old, new, 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, fmu_dir=fake_fmu_dir)
    msg = str(info.value)
    assert str(path) in msg
    for f in fragments:
        assert f in msg, msg


# --- samples ---------------------------------------------------------------------------------

def test_samples_are_reproducible_and_within_their_distributions(tmp_path, fake_fmu_dir):
    """The same seed gives the same samples; sample i does not depend on how many follow;
    another seed gives others; uniform and scale stay in their ranges, the normal is centred."""
    sw = load_scenario(write(tmp_path, SWEEP), fmu_dir=fake_fmu_dir).sweep
    a = draw_samples(sw, 2000)
    assert np.array_equal(a, draw_samples(sw, 2000))
    assert np.array_equal(a[:3], draw_samples(sw))
    assert not np.array_equal(a, draw_samples(sw, 2000, seed=8))
    assert a[:, 0].min() >= 0.12 and a[:, 0].max() <= 0.18
    assert a[:, 2].min() >= 0.8 * 1.5e9 and a[:, 2].max() <= 1.2 * 1.5e9
    assert abs(a[:, 1].mean() - 10.0) < 0.1 and abs(a[:, 1].std() - 1.0) < 0.1


# --- running ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def short_sweep(tmp_path_factory, fmu_dir):
    """sweep_case1 cut to 1 s (metrics 0.5-1 s), 3 samples, two controllers."""
    path = shortened(SCENARIOS / "sweep_case1.toml", tmp_path_factory.mktemp("sweep"), 1.0,
                     (0.5, 1.0))
    return load_scenario(path, fmu_dir=fmu_dir)


@pytest.fixture(scope="module")
def in_process(short_sweep):
    return run_sweep(short_sweep, samples=3, controllers=["deso", "pid"], workers=0,
                     progress=False)


def test_sweep_runs_every_sample_with_every_controller(in_process, short_sweep):
    res = in_process
    assert [(r["sample"], r["controller"]) for r in res.rows] == [
        (i, c) for i in range(3) for c in ("deso", "pid")]
    values = draw_samples(short_sweep.sweep, 3)
    for r in res.rows:
        assert r["completed"], r["error"]
        assert [r[n] for n in res.names] == values[r["sample"]].tolist()
        assert all(math.isfinite(r[m]) for m in ("M_e", "sigma_e", "mu_e", "energy"))
    pct = res.percentiles()
    assert pct["deso"]["M_e"]["p5"] <= pct["deso"]["M_e"]["p50"] <= pct["deso"]["M_e"]["p95"]


def test_one_and_two_local_workers_equal_in_process(in_process, short_sweep):
    """Worker processes (each resetting its FMUs between runs) give the same bits."""
    for workers in (1, 2):
        res = run_sweep(short_sweep, samples=3, controllers=["deso", "pid"], workers=workers,
                        progress=False)
        assert res.workers == workers
        assert list(same_rows(in_process.rows, res.rows)) == []


def test_dask_cluster_equals_local_run(in_process, short_sweep):
    """A Dask LocalCluster of 2 worker processes, the FMUs sent as bytes, gives the local
    run's results sample for sample."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        res = run_sweep(short_sweep, samples=3, controllers=["deso", "pid"],
                        scheduler=cluster.scheduler_address, progress=False)
    assert res.workers == 2 and res.backend.startswith("dask")
    assert list(same_rows(in_process.rows, res.rows)) == []


def test_failed_runs_are_rows_not_aborts(tmp_path, fmu_dir):
    """A sample the plant refuses becomes a failed row with the FMU's message; the sweep goes
    on. (The loader refuses values outside a parameter's declared range, so the failure is a
    rule between parameters: J_A + load_mass*drum_radius^2 > 0 holds for any J_A >= 0, but the
    end stop phi_max must lie above phi_min = -1.6 rad.)"""
    text = SWEEP.replace('"plant.J_A" = { uniform = [0.12, 0.18] }',
                         '"plant.phi_max" = { uniform = [-1.8, -1.7] }')
    sc = load_scenario(write(tmp_path, text), fmu_dir=fmu_dir)
    res = run_sweep(sc, samples=2, workers=0, progress=False)
    assert len(res.rows) == 4 and len(res.failures) == 4
    assert all("phi_max" in r["error"] and math.isnan(r["M_e"]) for r in res.rows)


def test_cli_sweep_writes_csv_plot_and_json(tmp_path, fmu_dir):
    path = shortened(SCENARIOS / "sweep_case2.toml", tmp_path, 1.0, (0.5, 1.0))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "vsphs", "sweep", str(path), "--samples", "2",
                        "--controllers", "deso", "--workers", "0", "--out-dir", str(out),
                        "--json", "--fmu-dir", str(fmu_dir)],
                       cwd=REPO, capture_output=True, text=True, timeout=300,
                       env={**os.environ})
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary["runs"] == 2 and summary["failed_runs"] == 0
    assert set(summary["percentiles_deg"]) == {"deso"}
    lines = (out / "samples.csv").read_text().splitlines()
    assert lines[0].startswith("sample,controller,plant.J_A") and len(lines) == 3
    assert (out / "boxplot.png").stat().st_size > 1000


def test_cli_sweep_without_table_is_a_usage_error(fmu_dir):
    p = subprocess.run([sys.executable, "-m", "vsphs", "sweep", "case1_slow", "--fmu-dir",
                        str(fmu_dir)], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "[sweep]" in p.stderr


@pytest.mark.skipif(not hasattr(__import__("signal"), "pthread_sigmask"), reason="POSIX only")
def test_an_interrupt_between_a_run_and_its_row_counts_what_the_file_keeps(tmp_path):
    """A Ctrl-C that arrives while a finished run is being kept (here: raised by the file
    write itself, the narrowest place) is delivered after the run is both counted and written,
    so an interrupted sweep's "N of M runs finished" is the number of rows in its file."""
    import signal

    from vsphs.study import sweep as sweep_mod

    class InterruptingFile(sweep_mod._RowFile):
        def add(self, row):
            if row["sample"] == 2:
                os.kill(os.getpid(), signal.SIGINT)   # pending until the keeping is done
            super().add(row)

    path = tmp_path / "samples.partial.csv"
    sink = InterruptingFile(path, ["sample", "controller"], append=False)
    rows = []
    results = ({"sample": i, "controller": "deso"} for i in range(5))
    with pytest.raises(KeyboardInterrupt):
        sweep_mod._collect(results, 5, False, "test", sink, rows)
    sink.close()
    kept = len(path.read_text().splitlines()) - 1
    assert len(rows) == kept == 3
