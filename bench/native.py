"""Build and run the native closed loop (bench/native_loop.c): the model sources compiled
straight into one program, no FMI layer, no master.

Each FMU has its own ``Vars`` struct and variable table (fmu/<model>/variables.def), so each
model is compiled as its own unit: its sources (fmu/<model>/*.c, model.c being its FMI-free
API), the FMI-free parts of fmu/common and its wrapper bench/native/<model>_np.c, with that model's folder on
the include path, are linked into one relocatable object in which only the wrapper's
``np_<model>_*`` functions stay global (``ld -r`` + ``objcopy --keep-global-symbol``).  The
compiler flags are the FMUs' (CMake Release, see CMakeLists.txt), so the machine code of the
models is the same as in the FMU binaries.
"""
from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

REPO = Path(__file__).resolve().parent.parent
MODELS = ("plant", "controller", "reference")
CFLAGS = ["-std=c11", "-O3", "-DNDEBUG", "-fPIC", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
          "-Wshadow", "-Wstrict-prototypes"]


def _run(cmd: Sequence[str]) -> None:
    proc = subprocess.run(list(cmd), capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stdout}{proc.stderr}")


def _model_object(model: str, work: Path, defines: Sequence[str] = ()) -> Path:
    src_dir = REPO / "fmu" / model
    common = REPO / "fmu" / "common"
    sources = sorted(src_dir.glob("*.c"))  # the model and its FMI-free API (model.c)
    sources += [common / "vartable.c", common / "checks.c", common / "model_api.c",
                common / "rosenbrock.c", REPO / "bench" / "native" / f"{model}_np.c"]
    includes = [f"-I{src_dir}", f"-I{REPO / 'fmu' / 'common'}", f"-I{REPO / 'bench' / 'native'}"]
    objects = []
    for src in sources:
        obj = work / f"{model}_{src.stem}.o"
        _run(["gcc", *CFLAGS, *[f"-D{d}" for d in defines], *includes, "-c", str(src), "-o",
              str(obj)])
        objects.append(str(obj))
    merged, final = work / f"{model}_all.o", work / f"{model}_np.o"
    _run(["ld", "-r", "-o", str(merged), *objects])
    _run(["objcopy", "-w", f"--keep-global-symbol=np_{model}_*", str(merged), str(final)])
    return final


def build_native_loop(work: str | Path) -> Path:
    """Compile bench/native_loop.c and the three models into ``work``/native_loop."""
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    objects = [str(_model_object(m, work)) for m in MODELS]
    exe = work / "native_loop"
    _run(["gcc", *CFLAGS, str(REPO / "bench" / "native_loop.c"), *objects, "-lm", "-o", str(exe)])
    return exe


def build_plant_replay(work: str | Path) -> Path:
    """Compile bench/plant_replay.c and the plant model into ``work``/plant_replay."""
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    plant = work / "plant_np.o"
    if not plant.exists():
        plant = _model_object("plant", work)
    exe = work / "plant_replay"
    _run(["gcc", *CFLAGS, str(REPO / "bench" / "plant_replay.c"), str(plant), "-lm", "-o",
          str(exe)])
    return exe


def build_plant_profile(work: str | Path) -> Path:
    """Compile bench/plant_profile.c and the plant model with -DROS_PROFILE (the integrator's
    counting hooks, absent from the FMUs) into ``work``/plant_profile."""
    work = Path(work) / "profile"
    work.mkdir(parents=True, exist_ok=True)
    plant = _model_object("plant", work, defines=["ROS_PROFILE"])
    exe = work / "plant_profile"
    _run(["gcc", *CFLAGS, f"-I{REPO / 'fmu' / 'common'}", f"-I{REPO / 'fmu' / 'plant'}",
          f"-I{REPO / 'bench'}", str(REPO / "bench" / "plant_profile.c"), str(plant), "-lm",
          "-o", str(exe)])
    return exe


def run_plant_profile(exe: Path, commands: np.ndarray, step: float,
                      parameters: Mapping[str, Any]) -> dict[str, Any]:
    """The counts of bench/plant_profile.c for the plant on a command profile."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd_file = Path(tmp) / "u.bin"
        np.ascontiguousarray(commands, dtype=np.float64).tofile(cmd_file)
        args = [f"plant.{k}={float(v)!r}" for k, v in parameters.items()]
        proc = subprocess.run([str(exe), str(cmd_file), repr(step), *args],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"plant profile failed: {proc.stderr.strip()}")
        return json.loads(proc.stdout)


def run_plant_replay(exe: Path, commands: np.ndarray, step: float,
                     parameters: Mapping[str, Any], repeat: int = 1
                     ) -> tuple[dict[str, Any], np.ndarray]:
    """The plant alone on a command profile (one value per step); returns the JSON report and
    the (n + 1, 5) array of angle, velocity, p1, p2, pump_energy."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd_file, out = Path(tmp) / "u.bin", Path(tmp) / "x.bin"
        np.ascontiguousarray(commands, dtype=np.float64).tofile(cmd_file)
        args = [f"plant.{k}={float(v)!r}" for k, v in parameters.items()]
        proc = subprocess.run([str(exe), str(cmd_file), repr(step), str(repeat), str(out), *args],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"plant replay failed: {proc.stderr.strip()}")
        return json.loads(proc.stdout), np.fromfile(out, dtype=np.float64).reshape(-1, 5)


def assignments(parameters: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """``fmu.var=value`` arguments for every parameter and input start value given."""
    out = []
    for fmu, values in parameters.items():
        for name, value in values.items():
            out.append(f"{fmu}.{name}={float(value)!r}")
    return out


def run_native_loop(exe: Path, start: float, stop: float, step: float, coupling: str,
                    parameters: Mapping[str, Mapping[str, Any]], repeat: int = 1,
                    rows: bool = False) -> tuple[dict[str, Any], np.ndarray | None]:
    """Run it; returns its JSON report and, with ``rows``, the (n + 1, 3) array of
    plant.angle, controller.pump_speed_cmd and reference.angle_ref."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rows.bin"
        cmd = [str(exe), repr(start), repr(stop), repr(step), coupling, str(repeat)]
        if rows:
            cmd += ["--out", str(out)]
        proc = subprocess.run(cmd + assignments(parameters), capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"native loop failed: {proc.stderr.strip()}")
        report = json.loads(proc.stdout)
        data = np.fromfile(out, dtype=np.float64).reshape(-1, 3) if rows else None
    return report, data
