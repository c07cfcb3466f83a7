"""Building and running tests/c/fmu_driver.c, the small FMI 2.0/3.0 co-simulation driver in C,
for the tests that compare FMU binaries bit for bit or across platforms (test_source_fmus.py,
test_aarch64.py). Rows come back as numpy arrays of the exact doubles (the driver prints C99
hexadecimal floats)."""
from __future__ import annotations

import os
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import fmpy
import numpy as np
from fmpy import read_model_description

from plant_reference import ATOL, ERROR_SCALE, RTOL

REPO = Path(__file__).resolve().parent.parent
DRIVER = REPO / "tests" / "c" / "fmu_driver.c"
C_CODE = Path(fmpy.__file__).parent / "c-code"
NAMES = ("vsphs_reference", "vsphs_controller", "vsphs_plant")
FLAGS = ["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-isystem", str(C_CODE)]
# the loop's value references, in the driver's order (tests/c/fmu_driver.c)
LOOP_VARS = (("vsphs_reference", "angle_ref"), ("vsphs_reference", "angle_ref_der"),
             ("vsphs_controller", "angle_meas"), ("vsphs_controller", "angle_ref"),
             ("vsphs_controller", "angle_ref_der"), ("vsphs_controller", "pump_speed_cmd"),
             ("vsphs_plant", "pump_speed_cmd"), ("vsphs_plant", "angle_meas"),
             ("vsphs_plant", "angle"), ("vsphs_plant", "velocity"), ("vsphs_plant", "p1"),
             ("vsphs_plant", "p2"))


def build_native(out: Path) -> list[str]:
    """The driver for this machine (dlopen). Under `make test-sanitize` the FMUs it loads are
    sanitized, so it carries the sanitizer runtime itself (tests' subprocesses get no
    LD_PRELOAD, tests/conftest.py)."""
    sanitize = [f"-fsanitize={os.environ['VSPHS_SANITIZE']}"] if os.environ.get("VSPHS_SANITIZE") else []
    exe = out / "fmu_driver"
    subprocess.run(["gcc", *FLAGS, *sanitize, str(DRIVER), "-o", str(exe), "-ldl", "-lm"], check=True)
    return [str(exe)]


@dataclass
class Fmu:
    """One extracted FMU: its folder, instantiation token (GUID) and value references."""
    name: str
    fmi: int
    folder: Path
    token: str
    vr: dict[str, int]

    def binary(self, platform: str) -> Path:
        return self.folder / "binaries" / platform / f"{self.name}.so"


def extract(fmu: Path, dest: Path) -> Fmu:
    md = read_model_description(str(fmu))
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(dest)
    fmi = 3 if md.fmiVersion.startswith("3") else 2
    token = md.instantiationToken if fmi == 3 else md.guid
    return Fmu(fmu.stem, fmi, dest, token, {v.name: v.valueReference for v in md.modelVariables})


def run(cmd: list[str], env: dict[str, str] | None = None, timeout: float = 900) -> np.ndarray:
    """Runs the driver, its output in files (wine's helper processes would hold a pipe open)."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        p = subprocess.run(cmd, stdout=out, stderr=err, env=env, timeout=timeout)
        out.seek(0)
        err.seek(0)
        assert p.returncode == 0, f"{' '.join(cmd)}: exit {p.returncode}\n{err.read()[-2000:]}"
        return np.array([[float.fromhex(x) for x in line.split()] for line in out.read().splitlines()])


def loop(driver: list[str], fmus: dict[str, Fmu], binaries: dict[str, Path], t_end: float, h: float,
         env: dict[str, str] | None = None) -> np.ndarray:
    """The closed loop of case 1 (every FMU at its defaults), rows every 0.1 s:
    t, u, angle, velocity, p1, p2."""
    fmi = fmus[NAMES[0]].fmi
    cmd = [*driver, "loop", str(fmi), repr(t_end), repr(h)]
    for n in NAMES:
        cmd += [str(binaries[n]), fmus[n].token]
    cmd += [str(fmus[fmu].vr[var]) for fmu, var in LOOP_VARS]
    return run(cmd, env)


# the columns angle, velocity, p1, p2 of plant()
PLANT_COLUMNS = {2: "angle", 3: "velocity", 4: "p1", 5: "p2"}


def plant_weight(column: int, x: np.ndarray) -> float:
    """The plant integrator's error weight atol*scale + rtol*max|x| for a column of plant().

    Two runs of the plant whose step sequences part (the integrator decides on computed values
    whether to accept a step, land it past a valve's corner or hand a chamber to the held regime,
    and a rounding difference can move such a decision by a step) agree within the error each
    step is held to, not within rounding: this is their bound."""
    return ATOL * ERROR_SCALE[PLANT_COLUMNS[column]] + RTOL * float(np.abs(x).max())


def plant(driver: list[str], fmu: Fmu, binary: Path, t0: float, t1: float, h: float,
          state_in: str = "-", state_out: str = "-", env: dict[str, str] | None = None) -> np.ndarray:
    """The plant alone under the driver's triangle pump profile from t0 to t1, every step; a
    serialized FMU state restored at t0 (state_in) and written at t1 (state_out), "-" for none."""
    vrs = [str(fmu.vr[n]) for n in ("pump_speed_cmd", "angle", "velocity", "p1", "p2")]
    cmd = [*driver, "plant", str(fmu.fmi), repr(t0), repr(t1), repr(h), str(binary), fmu.token,
           *vrs, state_in, state_out]
    return run(cmd, env)
