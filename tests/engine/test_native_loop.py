"""The native loop of the benchmarks (bench/native_loop.c: the model sources linked into one C
program, no FMI layer) computes the same closed loop as the master on the FMUs, bit for bit:
the same model code, the same coupling and initialization, so any difference would mean that
one of them does not do what docs/cli.md, coupling says (or that the benchmark compares other work)."""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest

from conftest import REPO, SCENARIOS, shortened
from vsphs.study.master import System
from vsphs.study.scenario import load_scenario

sys.path.insert(0, str(REPO / "bench"))
from native import build_native_loop, run_native_loop  # noqa: E402


@pytest.fixture(scope="module")
def native_exe(tmp_path_factory):
    if shutil.which("gcc") is None or shutil.which("objcopy") is None:
        pytest.skip("gcc and binutils are needed to build the native loop")
    return build_native_loop(tmp_path_factory.mktemp("native"))


@pytest.mark.parametrize("controller, coupling", [
    ("deso", "gauss-seidel"), ("seso", "gauss-seidel"), ("pid", "gauss-seidel"),
    ("deso", "jacobi"),
])
def test_native_loop_equals_master(tmp_path, fmu_dir, native_exe, controller, coupling):
    """Case 1 over 2 s: angle, command and reference of the native loop equal the master's."""
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 2.0, (1.0, 2.0))
    sc = load_scenario(path, controller=controller, fmu_dir=fmu_dir)
    with System(sc) as system:
        res = system.run(progress=False, coupling=coupling)
    params = {name: spec.parameters for name, spec in sc.fmus.items()}
    report, rows = run_native_loop(native_exe, sc.start_time, sc.stop_time, sc.step, coupling,
                                   params, rows=True)
    assert report["macro_steps"] == sc.n_steps and rows.shape == (sc.n_steps + 1, 3)
    for j, col in enumerate(("plant.angle", "controller.pump_speed_cmd",
                             "reference.angle_ref")):
        assert np.array_equal(rows[:, j], res[col]), col
