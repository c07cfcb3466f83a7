"""The exported structures run in OSP libcosim (libcosimpy), an independent co-simulation
engine, and give the master's Jacobi-coupled results: same FMUs, same coupling (libcosim's
fixed-step algorithm steps every FMU on the values of the previous communication point), same
communication points (libcosim's integer nanoseconds, which the master's
communication_points reproduce), so the results are bit-identical; the requirement is 1e-9 of
each signal's largest magnitude."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, SCENARIOS, shortened
from vsphs.study.master import System
from vsphs.study.scenario import load_scenario
from vsphs.export.libcosim import run_libcosim

pytest.importorskip("libcosimpy")
REQUIRED = 1e-9


def max_relative_difference(a, b) -> tuple[float, str]:
    worst, where = 0.0, ""
    for name in a.columns[1:]:
        scale = float(np.max(np.abs(b[name]))) or 1.0
        d = float(np.max(np.abs(a[name] - b[name]))) / scale
        if d > worst or not where:
            worst, where = d, name
    return worst, where


def master_jacobi(sc):
    with System(sc) as system:
        return system.run(coupling="jacobi", progress=False)


@pytest.mark.parametrize("controller", ["deso", "seso", "pid"])
def test_libcosim_equals_master_jacobi(tmp_path, fmu_dir, controller):
    path = shortened(SCENARIOS / "case2_fast.toml", tmp_path, 3.0, (1.0, 3.0))
    sc = load_scenario(path, controller=controller, fmu_dir=fmu_dir)
    lc, ref = run_libcosim(sc), master_jacobi(sc)
    assert lc.columns == ref.columns and len(lc.data) == sc.n_steps + 1
    assert np.array_equal(lc.time, ref.time)          # the same communication points
    worst, where = max_relative_difference(lc, ref)
    assert worst <= REQUIRED, f"{where}: {worst:.3g}"
    for name in lc.columns:                           # and in fact bit-identical
        assert np.array_equal(lc[name], ref[name]), name


def test_libcosim_applies_the_timed_events(tmp_path, fmu_dir):
    """case1_load_step, cut to 3 s with the tau_ext step at 1.5 s: libcosim's scenario manager
    applies it before the step from 1.5 s, as the master does; the angle then departs from the
    run without the event."""
    text = (SCENARIOS / "case1_load_step.toml").read_text().replace("time = 15.0", "time = 1.5")
    src = tmp_path / "case1_load_step.toml"
    src.write_text(text)
    path = shortened(src, tmp_path, 3.0, (1.0, 3.0))
    sc = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    lc, ref = run_libcosim(sc), master_jacobi(sc)
    for name in lc.columns:
        assert np.array_equal(lc[name], ref[name]), name
    without = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    without.events = []
    quiet = run_libcosim(without)
    k = int(round(1.5 / sc.step))
    assert np.array_equal(quiet["plant.angle"][:k + 1], lc["plant.angle"][:k + 1])
    assert np.max(np.abs(quiet["plant.angle"][k + 1:] - lc["plant.angle"][k + 1:])) > 1e-5


def test_ssp_run_in_libcosim_equals_osp_run(tmp_path, fmu_dir):
    """libcosim reads the .ssp archive (with its inline ParameterBindings) to the same system."""
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 1.0, (0.5, 1.0))
    sc = load_scenario(path, controller="seso", fmu_dir=fmu_dir,
                       parameters={"plant.load_mass": 14.0})
    osp, ssp = run_libcosim(sc, via="osp"), run_libcosim(sc, via="ssp")
    for name in osp.columns:
        assert np.array_equal(osp[name], ssp[name]), name
    assert np.array_equal(ssp["plant.angle"], master_jacobi(sc)["plant.angle"])


@pytest.mark.slow
def test_full_case_in_libcosim(fmu_dir):
    """A paper case at full length (case 2, DESO-OFRBC, 20 000 steps)."""
    sc = load_scenario(SCENARIOS / "case2_fast.toml", controller="deso", fmu_dir=fmu_dir)
    lc, ref = run_libcosim(sc), master_jacobi(sc)
    worst, where = max_relative_difference(lc, ref)
    assert worst == 0.0, f"{where}: {worst:.3g}"


def test_libcosim_cli_compares_with_master(tmp_path, fmu_dir):
    path = shortened(SCENARIOS / "case2_fast.toml", tmp_path, 0.5, (0.0, 0.5))
    p = subprocess.run([sys.executable, "-m", "vsphs", "libcosim", str(path), "--controller",
                        "pid", "--compare-master", "--json", "--fmu-dir", str(fmu_dir),
                        "--out", str(tmp_path / "lc.csv")],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    report = json.loads(p.stdout)
    assert report["max_relative_difference_to_master_jacobi"] == 0.0
    assert (tmp_path / "lc.csv").is_file()


def test_an_fmu_refusing_a_parameter_is_an_error_not_a_crash(tmp_path, fmu_dir):
    """libcosim 0.11 aborts its process when an FMU fails in its initialization; the run is
    isolated in a child process, so the caller gets a LibcosimError with the FMU's message."""
    from vsphs.export.libcosim import LibcosimError
    path = shortened(SCENARIOS / "case2_fast.toml", tmp_path, 0.1, (0.0, 0.1))
    sc = load_scenario(path, controller="deso", fmu_dir=fmu_dir,
                       parameters={"plant.phi_max": -1.7})  # in range, below phi_min
    with pytest.raises(LibcosimError, match="phi_max"):
        run_libcosim(sc)
