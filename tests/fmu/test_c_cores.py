"""The standalone C checks of tests/c (plant physics and RODAS4 integrator with the analytic
Jacobian against finite differences, the controller's laws and observers, the trajectories),
built with the project's strict flags and run; each exits 0 only if all its checks pass.

In the sanitizer run (`make test-sanitize`, VSPHS_SANITIZE set) they are built with the same
sanitizers as the FMUs. Their wall-time checks are benchmarks, not contracts, and are left
out here (VSPHS_NO_TIMING), so a busy or instrumented machine cannot fail them."""
from __future__ import annotations

import os
import subprocess

import pytest

from fmi_harness import REPO

FLAGS = ["-std=c11", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", "-g"]
# (model folder, sources relative to fmu/): each program links its model's FMI-free API
# (model.c, common/model_api.c), the functions the FMU glue calls too
PROGRAMS = {
    "test_plant_core": ("plant", ["plant/model.c", "plant/hydraulics.c", "plant/encoder.c",
                                  "common/rosenbrock.c"]),
    "test_controller_core": ("controller", ["controller/model.c", "controller/nominal.c",
                                            "controller/eso.c", "controller/dob.c", "controller/observers.c",
                                            "controller/dsc.c", "controller/pid.c",
                                            "controller/controller.c"]),
    "test_trajectory": ("reference", ["reference/model.c", "reference/trajectory.c"]),
}


def fmi2_headers() -> str:
    import fmpy
    return os.path.join(os.path.dirname(fmpy.__file__), "c-code")


@pytest.mark.parametrize("program", sorted(PROGRAMS))
def test_c_core_checks_pass(program, tmp_path):
    model, sources = PROGRAMS[program]
    sanitize = os.environ.get("VSPHS_SANITIZE")
    flags = FLAGS + ([f"-fsanitize={sanitize}", "-fno-omit-frame-pointer"] if sanitize else [])
    exe = tmp_path / program
    cmd = ["gcc", *flags, f"-I{REPO / 'fmu' / 'common'}", f"-I{REPO / 'fmu' / model}",
           f"-I{fmi2_headers()}", str(REPO / "tests" / "c" / f"{program}.c"),
           *[str(REPO / "fmu" / s) for s in sources],
           *[str(REPO / "fmu" / "common" / s) for s in ("vartable.c", "checks.c", "model_api.c")],
           "-lm", "-o", str(exe)]
    subprocess.run(cmd, check=True)
    env = {**os.environ, "VSPHS_NO_TIMING": "1", "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1",
           "ASAN_OPTIONS": "abort_on_error=1:halt_on_error=1"}
    p = subprocess.run([str(exe)], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stdout[-6000:] + p.stderr[-4000:]
    assert "FAIL" not in p.stdout, p.stdout[-6000:]
