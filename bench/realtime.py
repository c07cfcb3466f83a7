"""Per-sample execution time of the controller FMU and the reference FMU, as a real-time target
runs them (docs/realtime.md): tests/c/realtime.c drives the shipped binary sample by sample
(set the inputs, one doStep of Ts = 1 ms, get the output) with inputs over the whole nominal
travel, and times each sample with CLOCK_MONOTONIC.

Printed per FMU and setting:
- the distribution over --samples samples (default 1e6): median, p99, p99.99, max;
- the five slowest samples with their inputs, each replayed 200 times from its own FMU state:
  the minimum of those replays is what the input costs, the first time minus it what the
  machine added (preemption, interrupts, cache misses after another process ran);
- with valgrind installed, the instructions inside fmiXDoStep of each of --count samples
  (callgrind, one dump per call): min, median, max and the inputs of the most expensive sample,
  which is the worst case found by the input search (machine-independent, unlike the times).

    .venv/bin/python bench/realtime.py [--samples 1000000] [--count 2000] [--fmi 3] [--fmu-dir DIR]

The load average is printed with the figures: on a shared machine the tail (p99.99, max) is
the scheduler's, not the FMU's.
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

BENCH = Path(__file__).resolve().parent
REPO = BENCH.parent
sys.path.insert(0, str(REPO / "tests"))

import c_driver  # noqa: E402
from vsphs.study.enumerations import ControllerMode, ObserverDiscretization  # noqa: E402

SETTINGS = [
    ("vsphs_controller", {"mode": ControllerMode.DESO_OFRBC, "discretization": ObserverDiscretization.LINEARLY_IMPLICIT, "observer_substeps": 1}),
    ("vsphs_controller", {"mode": ControllerMode.DESO_OFRBC, "discretization": ObserverDiscretization.LINEARLY_IMPLICIT, "observer_substeps": 8}),
    ("vsphs_controller", {"mode": ControllerMode.VF_PID, "discretization": ObserverDiscretization.LINEARLY_IMPLICIT, "observer_substeps": 1}),
    ("vsphs_reference", {"shape": 1}),
]


def command(rt: Path, what: str, fmu: c_driver.Fmu, n: int, params: dict[str, int]) -> list[str]:
    platform = "x86_64-linux" if fmu.fmi == 3 else "linux64"
    if fmu.name == "vsphs_controller":
        out, ins = "pump_speed_cmd", ["angle_meas", "angle_ref", "angle_ref_der"]
    else:
        out, ins = "angle_ref", []
    cmd = [str(rt), what, str(fmu.fmi), str(fmu.binary(platform)), fmu.token, str(n), "0.001",
           str(fmu.vr[out]), *[str(fmu.vr[v]) for v in ins]]
    for name, value in params.items():
        cmd += ["-p", "i" if name == "observer_substeps" else "e", str(fmu.vr[name]), str(value)]
    return cmd


def instructions(rt: Path, fmu: c_driver.Fmu, n: int, params: dict[str, int], work: Path):
    out = work / "cg.out"
    step = "fmi3DoStep" if fmu.fmi == 3 else "fmi2DoStep"
    p = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                        "--collect-atstart=no", f"--toggle-collect={step}", f"--dump-after={step}",
                        *command(rt, "replay", fmu, n, params)], capture_output=True, text=True,
                       check=True)
    counts = []
    for k in range(1, n + 1):
        dump = Path(f"{out}.{k}")
        counts.append(next(int(line.split()[1]) for line in dump.read_text().splitlines()
                           if line.startswith("totals:")))
        dump.unlink()
    inputs = p.stdout.splitlines()
    worst = max(range(n), key=counts.__getitem__)
    return min(counts), statistics.median(counts), counts[worst], inputs[worst]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--count", type=int, default=2000, help="samples counted under callgrind")
    ap.add_argument("--fmi", type=int, choices=(2, 3), default=3)
    ap.add_argument("--fmu-dir", type=Path, default=Path(os.environ.get("VSPHS_FMU_DIR") or REPO / "build"))
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="vsphs_rt_"))
    try:
        rt = work / "realtime"
        subprocess.run(["gcc", "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-rdynamic", "-isystem",
                        str(c_driver.C_CODE), str(REPO / "tests" / "c" / "realtime.c"), "-o", str(rt),
                        "-ldl", "-lm"], check=True)
        folder = args.fmu_dir if args.fmi == 2 else args.fmu_dir / "fmi3"
        fmus = {n: c_driver.extract(folder / f"{n}.fmu", work / n)
                for n in ("vsphs_controller", "vsphs_reference")}
        print(f"FMI {args.fmi}, {args.samples} samples of Ts = 1 ms each; {os.cpu_count()} cores, "
              f"load average before {os.getloadavg()[0]:.2f}")
        for name, params in SETTINGS:
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            p = subprocess.run(command(rt, "time", fmus[name], args.samples, params),
                               capture_output=True, text=True, check=True)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            lines = p.stdout.splitlines()
            f = dict(zip(lines[0].split()[0::2], lines[0].split()[1::2]))
            print(f"\n{name} {params}")
            print(f"  wall per sample: median {float(f['median_ns']) / 1e3:.2f} us, p99 "
                  f"{float(f['p99_ns']) / 1e3:.2f} us, p99.99 {float(f['p9999_ns']) / 1e3:.2f} us, "
                  f"max {float(f['max_ns']) / 1e3:.1f} us (process CPU {r1.ru_utime - r0.ru_utime:.2f} s "
                  f"user, {r1.ru_stime - r0.ru_stime:.2f} s system; load average now "
                  f"{os.getloadavg()[0]:.2f})")
            for line in lines[1:]:
                w = line.split()
                ins = " ".join(w[11:]) if name == "vsphs_controller" else "none (the reference has no inputs)"
                print(f"  slow sample t = {w[4]} s: first {float(w[7]) / 1e3:.1f} us, replayed min "
                      f"{float(w[9]) / 1e3:.2f} us; inputs {ins}")
            if shutil.which("valgrind"):
                lo, med, hi, worst = instructions(rt, fmus[name], args.count, params, work)
                where = (f"worst-case inputs (k angle_meas angle_ref angle_ref_der): {worst}"
                         if name == "vsphs_controller" else f"most expensive sample k = {worst.split()[0]}")
                print(f"  instructions per sample ({args.count} samples, callgrind): min {lo}, "
                      f"median {med:.0f}, max {hi}; {where}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
