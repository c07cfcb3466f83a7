"""Output comparison against the stored reference results (tests/references/): fresh runs of
the paper's cases with every controller are within the tolerances of vsphs/study/compare.py (on the
machine that wrote them: bit-identical); two runs of a scenario are bit-identical; the `check`
command finds a difference, says where and by how much, and exits non-zero."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from fmpy.util import read_csv, write_csv

from conftest import REPO, SCENARIOS, shortened
from vsphs.study.master import System
from vsphs.study.scenario import load_scenario
from vsphs.study.compare import (TOLERANCES, Tolerance, compare_arrays, format_comparison,
                           parse_tolerance)
from vsphs.ci.references import (CASES, DECIMATION, REFERENCE_DIR, SIGNALS, check_references,
                              decimate, reference_path)

CONTROLLERS = ("deso", "seso", "pid")


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vsphs", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=600)


def test_references_are_stored_small_and_described():
    manifest = json.loads((REFERENCE_DIR / "manifest.json").read_text())
    assert manifest["decimation"] == DECIMATION and manifest["signals"] == list(SIGNALS)
    files = {(e["scenario"], e["controller"]) for e in manifest["files"]}
    assert files == {(c, k) for c in CASES for k in CONTROLLERS}
    total = 0
    for case in CASES:
        stop = {"case1_slow": 40.0, "case2_fast": 20.0}[case]
        for ctrl in CONTROLLERS:
            path = reference_path(case, ctrl)
            total += path.stat().st_size
            data = read_csv(str(path))
            assert data.dtype.names == ("time", *SIGNALS)
            assert len(data) == round(stop / 1e-3) // DECIMATION + 1
            assert data["time"][-1] == stop
            assert np.all(np.isfinite(data.view(np.float64)))
    assert total < 8e6, f"references take {total / 1e6:.1f} MB"


@pytest.mark.slow
def test_fresh_runs_match_the_references(fmu_dir):
    """Every case and controller at full length against its reference."""
    results = check_references(fmu_dir=fmu_dir)
    assert len(results) == len(CASES) * len(CONTROLLERS)
    failed = [format_comparison(cmp) for _, _, cmp in results if not cmp.ok]
    assert not failed, ("fresh results differ from tests/references; if the change of the"
                        " FMUs' numerics is intended, review it and regenerate them with"
                        " `python -m vsphs references`:\n" + "\n".join(failed))
    # far inside the tolerances (on the machine that wrote them, exactly equal)
    worst = max(s.max_ratio for _, _, cmp in results for s in cmp.signals)
    assert worst < 0.1, f"fresh results use {worst:.3g} of a tolerance"


def test_two_runs_are_bit_identical(tmp_path, fmu_dir):
    """The same scenario twice in one System (reset in between) and once in a fresh System."""
    path = shortened(SCENARIOS / "case2_fast.toml", tmp_path, 3.0, (1.0, 3.0))
    sc = load_scenario(path, controller="seso", fmu_dir=fmu_dir)
    with System(sc) as system:
        a = system.run(progress=False)
        b = system.run(progress=False)
    with System(load_scenario(path, controller="seso", fmu_dir=fmu_dir)) as system:
        c = system.run(progress=False)
    for name in a.columns:
        assert np.array_equal(a[name], b[name]) and np.array_equal(a[name], c[name]), name


def test_decimate_keeps_every_tenth_row_and_the_last():
    data = np.zeros(25, dtype=[("time", float)] + [(s, float) for s in SIGNALS] + [("x", float)])
    data["time"] = np.arange(25) * 1e-3
    out = decimate(data)
    assert out.dtype.names == ("time", *SIGNALS)
    assert np.array_equal(out["time"], data["time"][[0, 10, 20, 24]])


def _perturbed(reference: np.ndarray, signal: str, k: int, delta: float) -> np.ndarray:
    out = reference.copy()
    out[signal][k] += delta
    return out


def test_compare_names_signal_time_and_size_of_a_difference():
    ref = read_csv(str(reference_path("case2_fast", "deso")))
    assert compare_arrays(ref, ref).ok
    k = int(np.searchsorted(ref["time"], 12.34))
    tol = TOLERANCES["plant.p1"]
    bound = tol.atol + tol.rtol * abs(ref["plant.p1"][k])
    within = compare_arrays(_perturbed(ref, "plant.p1", k, 0.9 * bound), ref)
    assert within.ok
    cmp = compare_arrays(_perturbed(ref, "plant.p1", k, 3 * bound), ref)
    assert not cmp.ok and [s.name for s in cmp.failed] == ["plant.p1"]
    (s,) = cmp.failed
    assert s.out == 1 and s.first_out_time == ref["time"][k]
    assert s.max_abs == pytest.approx(3 * bound) and s.max_ratio == pytest.approx(3.0)
    text = format_comparison(cmp)
    assert "plant.p1" in text and "t = 12.34 s" in text and "FAILED" in text


def test_compare_interpolates_a_full_resolution_result():
    """A result on the full grid against the decimated reference: rows picked at the
    reference's times; on another grid, linear interpolation."""
    t = np.arange(0, 1.0005, 1e-3)
    full = np.zeros(len(t), dtype=[("time", float), ("y", float)])
    full["time"], full["y"] = t, np.sin(t)
    ref = full[::10].copy()
    cmp = compare_arrays(full, ref, {"y": Tolerance(0.0, 0.0)})
    assert cmp.ok and not cmp.interpolated
    shifted = full.copy()
    shifted["time"] = t + 2.5e-4
    cmp = compare_arrays(shifted, ref, {"y": Tolerance(1e-3, 0.0)})
    assert cmp.interpolated and cmp.time_problem   # starts after the reference does


def test_compare_missing_signal_and_nan_fail():
    ref = np.zeros(3, dtype=[("time", float), ("a", float), ("b", float)])
    ref["time"] = [0.0, 0.5, 1.0]
    res = np.zeros(3, dtype=[("time", float), ("a", float)])
    res["time"] = ref["time"]
    res["a"][1] = np.nan
    cmp = compare_arrays(res, ref)
    assert {s.name: (s.missing, s.out) for s in cmp.signals} == {"a": (False, 1),
                                                                  "b": (True, 0)}


def test_parse_tolerance():
    assert parse_tolerance("plant.p1=5") == ("plant.p1", Tolerance(5.0, 0.0))
    assert parse_tolerance("x=1e-3,2e-6") == ("x", Tolerance(1e-3, 2e-6))
    for bad in ("x", "x=a", "x=1,2,3", "x=-1"):
        with pytest.raises(ValueError):
            parse_tolerance(bad)


def test_check_cli_exit_codes(tmp_path, fmu_dir):
    ref = reference_path("case2_fast", "pid")
    data = read_csv(str(ref))
    same = tmp_path / "same.csv"
    write_csv(same, data)
    p = cli("check", str(same), str(ref))
    assert p.returncode == 0 and "OK" in p.stdout, p.stdout + p.stderr
    k = int(np.searchsorted(data["time"], 7.5))
    data["controller.pump_speed_cmd"][k] += 1.0
    bad = tmp_path / "bad.csv"
    write_csv(bad, data)
    p = cli("check", str(bad), str(ref), "--json")
    assert p.returncode == 1
    report = json.loads(p.stdout)
    (failed,) = [s for s in report["signals"] if not s["ok"]]
    assert failed["signal"] == "controller.pump_speed_cmd" and failed["first_out_time"] == 7.5
    assert failed["max_abs_diff"] == pytest.approx(1.0)
    p = cli("check", str(bad), str(ref), "--tol", "controller.pump_speed_cmd=2")
    assert p.returncode == 0, p.stdout
    assert cli("check", str(bad), str(ref), "--tol", "nonsense").returncode == 2
    assert cli("check", str(tmp_path / "missing.csv"), str(ref)).returncode == 2
    # a result written by `run` finds its shipped reference through its .meta.json
    out = tmp_path / "run.csv"
    path = shortened(SCENARIOS / "case2_fast.toml", tmp_path, 1.0, (0.0, 1.0))
    assert cli("run", str(path), "--controller", "pid", "--out", str(out),
               "--fmu-dir", str(fmu_dir)).returncode == 0
    p = cli("check", str(out))
    assert p.returncode == 1 and "TIME" in p.stdout   # 1 s of a 20 s reference
    assert str(ref) in p.stdout


def _cpu_has_fma() -> bool:
    try:
        with open("/proc/cpuinfo") as f:
            return " fma " in f.read().replace("\n", " ")
    except OSError:
        return False


@pytest.mark.slow
def test_tolerances_absorb_another_rounding(tmp_path):
    """The FMUs built with fused multiply-adds (-march=haswell -ffp-contract=fast: another
    rounding of nearly every a*b + c, as another compiler or platform would have) differ from
    the references, and stay well inside the tolerances: what the tolerances were set for."""
    import shutil
    if shutil.which("cmake") is None or not _cpu_has_fma():
        pytest.skip("needs cmake and a CPU with FMA")
    out = tmp_path / "fmus"
    py = sys.executable
    subprocess.run(["cmake", "-S", str(REPO), "-B", str(tmp_path / "build"),
                    f"-DVSPHS_PYTHON={py}", f"-DFMU_OUTPUT_DIR={out}",
                    "-DCMAKE_C_FLAGS=-march=haswell", "-DVSPHS_FP_CONTRACT=fast"],
                   check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(tmp_path / "build"), "-j", "2"], check=True,
                   capture_output=True)
    results = check_references(fmu_dir=out)
    failed = [format_comparison(cmp) for _, _, cmp in results if not cmp.ok]
    assert not failed, "\n".join(failed)
    ratios = [s.max_ratio for _, _, cmp in results for s in cmp.signals]
    assert 0 < max(ratios) < 0.1, max(ratios)
