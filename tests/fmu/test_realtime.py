"""What a real-time target needs of the controller FMU and the reference FMU
(docs/realtime.md), measured on their shipped binaries, FMI 2.0 and 3.0, by tests/c/realtime.c,
which drives them sample by sample as a real-time master does (set inputs, one doStep of Ts,
get the output) with inputs over the whole nominal travel (measurement jumps, reference speeds
up to 100 rad/s, saturation):

- no heap call after initialization: the driver interposes malloc, calloc, realloc, free and the
  aligned allocators for the whole process; the count during instantiation and initialization is
  > 0 (the hook sees the FMU's own allocations) and during the samples exactly 0;
- a bounded number of instructions per sample, set by the discretization's settings: per sample
  of h = Ts, at most INSTR_FIXED + INSTR_PER_SUBSTEP * s instructions inside fmiXDoStep, where s
  is the number of observer sub-steps the settings ask for (observer_substeps with
  discretization 2, 3 or 4, the automatic 32 at the defaults, 1 with discretization 1, 0 for
  VF-PID, which has no observer), and INSTR_PER_SUBSTEP_ROS2 for discretization 4 (the default:
  a 6x6 LU factorization, two solves, two right-hand sides with two tanh). The structure behind
  it: a sample runs each observer sub-step once (fixed-size linear algebra), the dynamic-surface
  law and filters once (two expm1), and nothing else loops on data (the sample clock's
  correction loops run at most four times each). Counted by valgrind's callgrind per call
  (--dump-after), x86_64. The constants are the measured maxima rounded up by 10-35 %
  (measured: linearly implicit 6650 at 1 sub-step, 15654 at 8; ROS2 129980 at the default 32
  sub-steps, DESO, 73662 SESO, 36728 at 8 sub-steps; the spread between samples, 20 %, is
  the math library's argument-dependent paths and the saturation branch). A change that makes a
  sample loop on its inputs (an iteration to convergence), or costs more per sub-step, fails
  here; one that only moves the constants updates them and docs/realtime.md.

Skipped under `make test-sanitize` (AddressSanitizer replaces the allocator and does not run
under valgrind); the instruction counts are skipped without valgrind, except in CI."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

import c_driver
from c_driver import C_CODE, REPO
from vsphs.study.enumerations import ControllerMode, ObserverDiscretization

SOURCE = REPO / "tests" / "c" / "realtime.c"
TS = 1e-3
INSTR_FIXED = {"vsphs_controller": 7000, "vsphs_reference": 5000}
INSTR_PER_SUBSTEP = 1500
INSTR_PER_SUBSTEP_ROS2 = 2500
# (mode, discretization, observer_substeps): the defaults, more sub-steps, SESO, VF-PID, the
# reference algorithm, forward-Euler sub-steps
SETTINGS = [(1, 4, 0), (2, 4, 0), (1, 4, 8), (1, 3, 1), (1, 3, 8), (2, 3, 1), (3, 3, 1), (1, 1, 1),
            (1, 2, 20)]


def substeps(mode: int, discretization: int, observer_substeps: int) -> int:
    if mode == ControllerMode.VF_PID:
        return 0
    if observer_substeps == 0:  # automatic: 32 at the defaults (docs/controller.md)
        return 1 if discretization == ObserverDiscretization.REFERENCE_EULER else 32
    return 1 if discretization == ObserverDiscretization.REFERENCE_EULER else observer_substeps


@pytest.fixture(scope="module")
def rt(tmp_path_factory) -> Path:
    if os.environ.get("VSPHS_SANITIZE"):
        pytest.skip("the sanitizer build replaces the allocator (and does not run under valgrind)")
    exe = tmp_path_factory.mktemp("rt") / "realtime"
    subprocess.run(["gcc", "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-rdynamic", "-isystem",
                    str(C_CODE), str(SOURCE), "-o", str(exe), "-ldl", "-lm"], check=True)
    return exe


@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory) -> dict[int, dict[str, c_driver.Fmu]]:
    root = tmp_path_factory.mktemp("fmus")
    return {fmi: {n: c_driver.extract((fmu_dir if fmi == 2 else fmu_dir / "fmi3") / f"{n}.fmu",
                                      root / str(fmi) / n)
                  for n in ("vsphs_controller", "vsphs_reference")} for fmi in (2, 3)}


def command(rt: Path, what: str, fmu: c_driver.Fmu, n: int, params: dict[str, int]) -> list[str]:
    platform = "x86_64-linux" if fmu.fmi == 3 else "linux64"
    if fmu.name == "vsphs_controller":
        out, ins = "pump_speed_cmd", ["angle_meas", "angle_ref", "angle_ref_der"]
    else:
        out, ins = "angle_ref", []
    cmd = [str(rt), what, str(fmu.fmi), str(fmu.binary(platform)), fmu.token, str(n), repr(TS),
           str(fmu.vr[out]), *[str(fmu.vr[v]) for v in ins]]
    for name, value in params.items():
        kind = "i" if name == "observer_substeps" else "e"
        cmd += ["-p", kind, str(fmu.vr[name]), str(value)]
    return cmd


def cases():
    for fmi in (2, 3):
        for mode, disc, s in SETTINGS:
            yield pytest.param(fmi, "vsphs_controller",
                               {"mode": mode, "discretization": disc, "observer_substeps": s},
                               id=f"fmi{fmi}-controller-mode{mode}-disc{disc}-sub{s}")
        for shape in range(1, 6):
            yield pytest.param(fmi, "vsphs_reference", {"shape": shape},
                               id=f"fmi{fmi}-reference-shape{shape}")


@pytest.mark.parametrize("fmi,name,params", list(cases()))
def test_no_heap_call_after_initialization(rt, fmus, fmi, name, params):
    """20000 samples (20 s of Ts = 1 ms) after initialization: not one heap call."""
    p = subprocess.run(command(rt, "alloc", fmus[fmi][name], 20000, params), capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    m = re.match(r"init allocations (\d+) frees \d+; steps allocations (\d+) frees (\d+);", p.stdout)
    assert m, p.stdout
    init_alloc, step_alloc, step_free = (int(g) for g in m.groups())
    assert init_alloc > 0, p.stdout  # the hook sees the FMU's allocations
    assert (step_alloc, step_free) == (0, 0), p.stdout


def _instructions_per_sample(rt, fmu, n, params, tmp_path) -> tuple[list[int], list[str]]:
    """Instructions inside fmiXDoStep of each of n samples (callgrind, one dump per call), and
    the inputs of each sample as the driver printed them."""
    out = tmp_path / "callgrind.out"
    step = "fmi3DoStep" if fmu.fmi == 3 else "fmi2DoStep"
    p = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                        "--collect-atstart=no", f"--toggle-collect={step}", f"--dump-after={step}",
                        *command(rt, "replay", fmu, n, params)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    counts = []
    for k in range(1, n + 1):
        totals = [line for line in Path(f"{out}.{k}").read_text().splitlines() if line.startswith("totals:")]
        counts.append(int(totals[0].split()[1]))
    return counts, p.stdout.splitlines()


@pytest.mark.parametrize("name,params", [
    *[("vsphs_controller", {"mode": m, "discretization": d, "observer_substeps": s}) for m, d, s in SETTINGS],
    ("vsphs_reference", {"shape": 1}), ("vsphs_reference", {"shape": 5})],
    ids=[*[f"controller-mode{m}-disc{d}-sub{s}" for m, d, s in SETTINGS], "reference-shape1",
         "reference-shape5"])
def test_instructions_per_sample_within_the_stated_bound(rt, fmus, name, params, tmp_path):
    """400 samples per setting, FMI 3.0: the most expensive one within the bound (module
    docstring); the cost is really counted per sample (every count > 1000 instructions)."""
    if shutil.which("valgrind") is None:
        if os.environ.get("CI"):
            pytest.fail("valgrind is required in CI (.ci/run installs it)")
        pytest.skip("valgrind not installed (apt-get install valgrind)")
    counts, inputs = _instructions_per_sample(rt, fmus[3][name], 400, params, tmp_path)
    s = substeps(params["mode"], params["discretization"], params["observer_substeps"]) \
        if name == "vsphs_controller" else 0
    per = INSTR_PER_SUBSTEP_ROS2 if params.get("discretization") == ObserverDiscretization.ROSENBROCK2 else INSTR_PER_SUBSTEP
    bound = INSTR_FIXED[name] + per * s
    worst = max(range(len(counts)), key=counts.__getitem__)
    print(f"{name} {params}: instructions per sample min {min(counts)} max {counts[worst]} "
          f"(bound {bound}); worst sample: {inputs[worst]}")
    assert min(counts) > 1000
    assert counts[worst] <= bound, (counts[worst], bound, inputs[worst])
