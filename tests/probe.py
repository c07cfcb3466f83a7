"""Build tests/probe_fmu (a small generic FMI 2.0 co-simulation FMU with one input and one output
of each type and failures on demand) into an .fmu, with gcc and the installed fmpy's headers."""
from __future__ import annotations

import os
import subprocess
import zipfile
from pathlib import Path

import fmpy

SOURCE = Path(__file__).resolve().parent / "probe_fmu"


def build_probe_fmu(work: Path) -> Path:
    work.mkdir(parents=True, exist_ok=True)
    so = work / "probe.so"
    headers = Path(fmpy.__file__).parent / "c-code"
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    cmd = ["gcc", "-std=c11", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Wpedantic",
           "-Werror", f"-I{headers}", str(SOURCE / "probe.c"), "-lm", "-o", str(so)]
    if os.environ.get("VSPHS_SANITIZE"):
        cmd[1:1] = [f"-fsanitize={os.environ['VSPHS_SANITIZE']}", "-fno-omit-frame-pointer"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"building the probe FMU failed:\n{proc.stderr}")
    fmu = work / "probe.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.write(SOURCE / "modelDescription.xml", "modelDescription.xml")
        z.write(so, "binaries/linux64/probe.so")
        z.write(SOURCE / "probe.c", "sources/probe.c")
    return fmu
