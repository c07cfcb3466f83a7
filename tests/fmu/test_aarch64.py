"""The aarch64-linux binaries of the FMI 3.0 FMUs actually run: tests/c/fmu_driver.c, built
with Debian's gcc-aarch64-linux-gnu, runs them under qemu-user (aarch64 user-mode emulation,
IEEE arithmetic in software, the aarch64 glibc of the cross sysroot) through case 1 and is
compared with the x86_64-linux binaries driven by the same code natively; a plant state
serialized on one platform is restored on the other, both ways.

Tolerance. Both sides run the same C code, compiled without contraction of a*b + c into fused
multiply-adds (-ffp-contract=off, CMakeLists.txt; aarch64 has FMA, x86_64 without -march does
not use it), so every operation of the FMUs' own code rounds identically. What differs is the
math library: of the functions the FMUs call (cbrt, tanh, expm1, exp, sin, cos, sqrt, fma,
nextafter), only glibc's cbrt (the plant integrator's step-size control) gives other bits on
aarch64, by up to 4 ulp (test_only_cbrt_differs_between_the_math_libraries measures it). So
each step perturbs a computed quantity by at most k = 4 ulp relative (eps = 2^-52), and in the
stable closed loop such perturbations add up at most linearly over the N communication steps: a
signal x differs by at most N*k*eps*max|x| (case 1: 40000 steps, 3.6e-11 relative). A difference
beyond that is not rounding but a real one (another code path, a misread value, a flipped
encoder step). Measured: angle 9.1e-13 rad against a bound of 4.0e-11 (docs/platforms.md).

CI installs the cross-compiler and qemu-user (.ci/run); elsewhere the tests are skipped without
them. Cost: the 40 s of case 1 take about 8 s of CPU under qemu."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import c_driver
from c_driver import NAMES, REPO

EPS = 2.0 ** -52
K_ULP = 4
CASE1_T, H = 40.0, 1e-3
SYSROOT = Path("/usr/aarch64-linux-gnu")
SIGNALS = ("u", "angle", "velocity", "p1", "p2")
LIBM_VALUES = REPO / "tests" / "c" / "libm_values.c"


def _need(tool: str, package: str) -> str:
    path = shutil.which(tool)
    if path is None:
        if os.environ.get("CI"):
            pytest.fail(f"{tool} is required in CI (apt-get install {package}; .ci/run does)")
        pytest.skip(f"{tool} not installed (apt-get install {package})")
    return path


@pytest.fixture(scope="module")
def qemu() -> list[str]:
    return [_need("qemu-aarch64", "qemu-user"), "-L", str(SYSROOT)]


@pytest.fixture(scope="module")
def drivers(qemu, tmp_path_factory) -> dict[str, list[str]]:
    cc = _need("aarch64-linux-gnu-gcc", "gcc-aarch64-linux-gnu libc6-dev-arm64-cross")
    out = tmp_path_factory.mktemp("driver")
    subprocess.run([cc, *c_driver.FLAGS, str(c_driver.DRIVER), "-o", str(out / "drv_a64"), "-ldl",
                    "-lm"], check=True)
    return {"x86_64": c_driver.build_native(out), "aarch64": [*qemu, str(out / "drv_a64")]}


@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory) -> dict[str, c_driver.Fmu]:
    root = tmp_path_factory.mktemp("fmus")
    out = {n: c_driver.extract(fmu_dir / "fmi3" / f"{n}.fmu", root / n) for n in NAMES}
    if not all(f.binary("aarch64-linux").is_file() for f in out.values()):
        if os.environ.get("CI"):
            pytest.fail("the FMI 3.0 FMUs carry no binaries/aarch64-linux in CI")
        pytest.skip("FMI 3.0 FMUs built without aarch64-linux-gnu-gcc (no binaries/aarch64-linux)")
    return out


def _bound(n_steps: int, x: np.ndarray) -> float:
    return n_steps * K_ULP * EPS * np.abs(x).max()


def test_only_cbrt_differs_between_the_math_libraries(qemu, tmp_path):
    """The basis of the tolerance: 20000 arguments per function over the ranges the FMUs use;
    aarch64's glibc gives the same bits as x86_64's for all but cbrt, which stays within 4 ulp."""
    cc = _need("aarch64-linux-gnu-gcc", "gcc-aarch64-linux-gnu libc6-dev-arm64-cross")
    flags = ["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", str(LIBM_VALUES)]
    subprocess.run(["gcc", *flags, "-o", str(tmp_path / "x86"), "-lm"], check=True)
    subprocess.run([cc, *flags, "-o", str(tmp_path / "a64"), "-lm"], check=True)
    rows = {}
    for side, cmd in (("x86_64", [str(tmp_path / "x86")]), ("aarch64", [*qemu, str(tmp_path / "a64")])):
        out = subprocess.run([*cmd, "20000"], capture_output=True, text=True, check=True).stdout
        rows[side] = [line.split() for line in out.splitlines()]
    assert len(rows["x86_64"]) == len(rows["aarch64"]) == 6 * 20000
    ulps: dict[str, float] = {}
    for (f, x, y), (g, x2, y2) in zip(rows["x86_64"], rows["aarch64"]):
        assert (f, x) == (g, x2)
        a, b = float.fromhex(y), float.fromhex(y2)
        ulps[f] = max(ulps.get(f, 0.0), abs(a - b) / np.spacing(abs(a)))
    print("max ulp x86_64 vs aarch64:", ulps)
    assert {f for f, u in ulps.items() if u > 0} <= {"cbrt"}
    assert ulps["cbrt"] <= K_ULP


def test_case1_on_aarch64_under_qemu_equals_x86_64_to_math_library_rounding(drivers, fmus):
    """Case 1 (40 s, h = 1 ms, every FMU at its defaults), FMI 3.0: every signal recorded each
    0.1 s agrees within N*4 ulp*max|x| (module docstring); the case really ran."""
    x86 = c_driver.loop(drivers["x86_64"], fmus, {n: f.binary("x86_64-linux") for n, f in fmus.items()},
                        CASE1_T, H)
    a64 = c_driver.loop(drivers["aarch64"], fmus, {n: f.binary("aarch64-linux") for n, f in fmus.items()},
                        CASE1_T, H)
    assert x86.shape == a64.shape == (400, 6)
    assert np.array_equal(x86[:, 0], a64[:, 0])
    n = round(CASE1_T / H)
    diffs = {}
    for i, s in enumerate(SIGNALS, start=1):
        diffs[s] = np.abs(x86[:, i] - a64[:, i]).max()
        assert diffs[s] <= _bound(n, x86[:, i]), (s, diffs[s], _bound(n, x86[:, i]))
    assert np.rad2deg(x86[:, 2]).max() > 60.0
    print("max |x86_64 - aarch64| " + ", ".join(f"{s} {d:.3g}" for s, d in diffs.items()))


def test_state_serialized_on_one_platform_restores_on_the_other(drivers, fmus, tmp_path):
    """The plant alone under the driver's triangle pump profile: 1 s on one platform, state
    serialized; then 1 s more from it on the same platform and on the other, both ways. The
    continuations start from the same bits; cbrt's rounding then moves one of the integrator's
    decisions by a step (near t = 1.84 s, a valve's corner), after which they agree within the
    plant's error weight (c_driver.plant_weight; measured: velocity 1.0e-11 rad/s, p1 6.9e-4 Pa
    against 5.1e-7 rad/s and 13 Pa). A state that did not restore would differ by far more (its
    pressures by megapascals), and the time grid would not line up. The blob is plain numbers of
    the same layout on both (little-endian, 8-byte doubles, 4-byte ints)."""
    plant = fmus["vsphs_plant"]
    binary = {"x86_64": plant.binary("x86_64-linux"), "aarch64": plant.binary("aarch64-linux")}
    for first, second in (("x86_64", "aarch64"), ("aarch64", "x86_64")):
        blob = str(tmp_path / f"{first}.state")
        head = c_driver.plant(drivers[first], plant, binary[first], 0.0, 1.0, H, state_out=blob)
        same = c_driver.plant(drivers[first], plant, binary[first], 1.0, 2.0, H, state_in=blob)
        other = c_driver.plant(drivers[second], plant, binary[second], 1.0, 2.0, H, state_in=blob)
        assert head.shape == same.shape == other.shape == (1000, 6)
        assert np.array_equal(same[:, :2], other[:, :2])  # the same time grid and inputs
        assert np.abs(same[:, 3]).max() > 0.1  # it moved
        for i in range(2, 6):
            # the scale is the signal's magnitude over both seconds (it grows in the second)
            scale = np.concatenate([head[:, i], same[:, i]])
            diff = np.abs(same[:, i] - other[:, i]).max()
            bound = c_driver.plant_weight(i, scale)
            assert diff <= bound, (first, SIGNALS[i - 1], diff, bound)
