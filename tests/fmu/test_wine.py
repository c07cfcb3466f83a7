"""The win64 binaries actually run: one C driver (tests/c/fmu_driver.c), compiled natively and
with mingw-w64, loads the three FMUs' linux64 .so files (dlopen) and their win64 DLLs
(LoadLibrary, under wine), FMI 2.0 and FMI 3.0, and runs case 1; a plant state serialized by
the linux64 binary is restored by the win64 one (and back).

Tolerance. Both sides run the same C code with the same IEEE double arithmetic (SSE2, no x87,
-O2 without fast-math on both). What differs is the C library: mingw-w64's cbrt (used by the
plant integrator's step-size control, rosenbrock.c) differs from glibc's by up to 3 ulp, and
tanh (plant friction, controller's nominal friction), sin, cos and exp (reference trajectory)
come from msvcrt, which rounds differently from glibc in the last bit or two. So every step
perturbs each computed quantity by at most k = 3 ulp relative (eps = 2^-52). In a stable
closed loop such perturbations add up at most linearly over the N communication steps, so a
signal x differs by at most N*k*eps*max|x|: 40000 steps of case 1 give 2.7e-11 relative
(3e-11 rad of angle). A difference beyond that is not a math-library difference but a real
one (a different code path, a misread value, a quantization step flipped).

CI installs wine (.ci/run); elsewhere these tests are skipped when wine or mingw-w64 is missing.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description

import c_driver

REPO = Path(__file__).resolve().parents[2]
DRIVER = REPO / "tests" / "c" / "fmu_driver.c"
C_CODE = Path(fmpy.__file__).parent / "c-code"
NAMES = ("vsphs_reference", "vsphs_controller", "vsphs_plant")
EPS = 2.0 ** -52
K_ULP = 3
CASE1_T, H = 40.0, 1e-3
PLATFORM = {2: ("linux64", "win64"), 3: ("x86_64-linux", "x86_64-windows")}
SIGNALS = ("u", "angle", "velocity", "p1", "p2")


def _need(tool: str, package: str) -> str:
    path = shutil.which(tool)
    if path is None:
        if os.environ.get("CI"):
            pytest.fail(f"{tool} is required in CI (apt-get install {package}; .ci/run does)")
        pytest.skip(f"{tool} not installed (apt-get install {package})")
    return path


@pytest.fixture(scope="module")
def drivers(tmp_path_factory) -> dict[str, list[str]]:
    """The driver compiled for linux64 and for win64, and how to run each."""
    wine = _need("wine", "wine wine64")
    mingw = _need("x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64")
    out = tmp_path_factory.mktemp("driver")
    flags = ["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-isystem", str(C_CODE)]
    # `make test-sanitize`: the linux64 FMUs are sanitized, so the native driver carries the
    # sanitizer runtime itself (the tests' subprocesses get no LD_PRELOAD, tests/conftest.py)
    sanitize = [f"-fsanitize={os.environ['VSPHS_SANITIZE']}"] if os.environ.get("VSPHS_SANITIZE") else []
    subprocess.run(["gcc", *flags, *sanitize, str(DRIVER), "-o", str(out / "drv"), "-ldl", "-lm"],
                   check=True)
    subprocess.run([mingw, *flags, "-D__USE_MINGW_ANSI_STDIO=1", "-static-libgcc", str(DRIVER),
                    "-o", str(out / "drv.exe")], check=True)
    return {"linux": [str(out / "drv")], "wine": [wine, str(out / "drv.exe")]}


@pytest.fixture(scope="module")
def wine_env():
    """A wine prefix of its own under build/ (reused between runs: creating one takes ~10 s),
    no display, no debug chatter; its wineserver kept alive for the module (each program would
    otherwise start one, ~2 s) and stopped at the end."""
    prefix = Path(os.environ.get("VSPHS_WINEPREFIX") or REPO / "build" / "wineprefix")
    prefix.parent.mkdir(parents=True, exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "DISPLAY")}
    env.update(WINEPREFIX=str(prefix), WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree,mshtml=")
    server = shutil.which("wineserver")
    if server:
        subprocess.run([server, "-p"], env=env, check=False, stdin=subprocess.DEVNULL,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    yield env
    if server:
        subprocess.run([server, "-k"], env=env, check=False)


@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory) -> dict[int, dict[str, tuple[dict[str, str], str, dict[str, int]]]]:
    """Per FMI version and FMU: binary paths per platform, GUID/instantiation token, VRs."""
    root = tmp_path_factory.mktemp("fmus")
    out: dict = {}
    for fmi, folder in ((2, fmu_dir), (3, fmu_dir / "fmi3")):
        out[fmi] = {}
        for name in NAMES:
            fmu = folder / f"{name}.fmu"
            md = read_model_description(str(fmu))
            d = root / str(fmi) / name
            with zipfile.ZipFile(fmu) as zf:
                zf.extractall(d)
            ext = {0: ".so", 1: ".dll"}
            binaries = {side: str(d / "binaries" / PLATFORM[fmi][i] / f"{name}{ext[i]}")
                        for i, side in enumerate(("linux", "wine"))}
            if not Path(binaries["wine"]).is_file():
                pytest.skip(f"{fmu} has no win64 binary (make fmus with mingw-w64 installed)")
            token = md.instantiationToken if fmi == 3 else md.guid
            out[fmi][name] = (binaries, token, {v.name: v.valueReference for v in md.modelVariables})
    return out


def _run(cmd: list[str], env: dict[str, str] | None) -> np.ndarray:
    """Runs the driver with its output in files, not pipes: wine's helper processes (which
    live as long as the wineserver) inherit the handles and would hold a pipe open."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        p = subprocess.run(cmd, stdout=out, stderr=err, env=env, timeout=600)
        out.seek(0)
        err.seek(0)
        assert p.returncode == 0, f"{' '.join(cmd)}: exit {p.returncode}\n{err.read()[-2000:]}"
        return np.array([[float.fromhex(x) for x in line.split()] for line in out.read().splitlines()])


def _loop(drivers, wine_env, fmus, fmi: int, side: str) -> np.ndarray:
    f = fmus[fmi]
    ref, ctrl, plant = (f[n] for n in NAMES)
    vrs = [ref[2]["angle_ref"], ref[2]["angle_ref_der"], ctrl[2]["angle_meas"],
           ctrl[2]["angle_ref"], ctrl[2]["angle_ref_der"], ctrl[2]["pump_speed_cmd"],
           plant[2]["pump_speed_cmd"], plant[2]["angle_meas"], plant[2]["angle"],
           plant[2]["velocity"], plant[2]["p1"], plant[2]["p2"]]
    cmd = [*drivers[side], "loop", str(fmi), repr(CASE1_T), repr(H)]
    for b, token, _ in (ref, ctrl, plant):
        cmd += [b[side], token]
    return _run(cmd + [str(v) for v in vrs], wine_env if side == "wine" else None)


@pytest.fixture(scope="module")
def loops(drivers, wine_env, fmus) -> dict[tuple[int, str], np.ndarray]:
    return {(fmi, side): _loop(drivers, wine_env, fmus, fmi, side)
            for fmi in (2, 3) for side in ("linux", "wine")}


def _bound(n_steps: int, x: np.ndarray) -> float:
    return n_steps * K_ULP * EPS * np.abs(x).max()


@pytest.mark.parametrize("fmi", [2, 3])
def test_case1_on_win64_under_wine_equals_linux64_to_math_library_rounding(loops, fmi):
    """Case 1 (40 s, h = 1 ms, all FMUs at their defaults): every signal recorded each 0.1 s
    agrees within N*3 ulp*max|x| (module docstring); the case really ran (the actuator tracked
    the 5..65 deg trajectory)."""
    lin, win = loops[fmi, "linux"], loops[fmi, "wine"]
    assert lin.shape == win.shape == (400, 6)
    assert np.array_equal(lin[:, 0], win[:, 0])
    n = round(CASE1_T / H)
    diffs = {}
    for i, s in enumerate(SIGNALS, start=1):
        diffs[s] = np.abs(lin[:, i] - win[:, i]).max()
        assert diffs[s] <= _bound(n, lin[:, i]), (s, diffs[s], _bound(n, lin[:, i]))
    assert np.rad2deg(lin[:, 2]).max() > 60.0
    print(f"FMI {fmi}: max |linux64 - win64| " + ", ".join(f"{s} {d:.3g}" for s, d in diffs.items()))


def test_fmi3_loop_equals_fmi2_loop_on_each_platform(loops):
    """The same C code behind both interfaces, on the same platform: identical bits."""
    for side in ("linux", "wine"):
        assert np.array_equal(loops[2, side], loops[3, side]), side


@pytest.mark.parametrize("fmi", [2, 3])
def test_state_serialized_on_one_platform_restores_on_the_other(drivers, wine_env, fmus, fmi, tmp_path):
    """The plant alone under a triangle pump profile: 1 s on linux64, state serialized; then 1 s
    more from that state on linux64 and on win64 (and the reverse, a win64 state continued on
    linux64). The continuations start from the same bits; the math libraries' rounding then
    moves one of the integrator's decisions by a step, after which they agree within the plant's
    error weight (c_driver.plant_weight; measured: velocity 7e-12 rad/s against 5e-7). A state
    that did not restore (wrong time or pressures) would differ by far more, and the time grid
    would not line up."""
    binaries, token, vr = fmus[fmi]["vsphs_plant"]
    vrs = [str(vr[n]) for n in ("pump_speed_cmd", "angle", "velocity", "p1", "p2")]

    def plant(side, t0, t1, state_in, state_out):
        cmd = [*drivers[side], "plant", str(fmi), repr(t0), repr(t1), repr(H), binaries[side],
               token, *vrs, state_in, state_out]
        return _run(cmd, wine_env if side == "wine" else None)

    for first, second in (("linux", "wine"), ("wine", "linux")):
        blob = str(tmp_path / f"{first}.state")
        head = plant(first, 0.0, 1.0, "-", blob)
        same = plant(first, 1.0, 2.0, blob, "-")
        other = plant(second, 1.0, 2.0, blob, "-")
        assert head.shape == same.shape == other.shape == (1000, 6)
        assert np.array_equal(same[:, :2], other[:, :2])  # the same time grid and inputs
        assert np.abs(same[:, 3]).max() > 0.1  # it moved
        for i in range(2, 6):
            scale = np.concatenate([head[:, i], same[:, i]])
            bound = c_driver.plant_weight(i, scale)
            assert np.abs(same[:, i] - other[:, i]).max() <= bound, (first, i)
