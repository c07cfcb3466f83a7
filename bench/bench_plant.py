"""Benchmark: wall time of one plant fmi2DoStep (1 ms) and one controller sample over the
case-study-1 closed loop, measured from C around each call (no Python in the timed path).

    .venv/bin/python bench/bench_plant.py [--stop 40] [--repeat 3]

Prints, per controller mode, the median over the repeats of the average microseconds per
plant step, the average internal integrator steps per 1 ms step, and the controller's cost.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import fmpy
from fmpy import extract, read_model_description

REPO = Path(__file__).resolve().parent.parent
MODES = {1: "DESO-OFRBC", 2: "SESO-OFRBC", 3: "VF-PID"}


def build_loop(workdir: Path) -> Path:
    exe = workdir / "fmu_loop"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{include}",
                    str(REPO / "bench" / "fmu_loop.c"), "-o", str(exe), "-ldl", "-lm"], check=True)
    return exe


def binary(name: str, workdir: Path) -> tuple[str, str]:
    fmu = REPO / "build" / f"{name}.fmu"
    if not fmu.exists():
        sys.exit(f"{fmu} not found: run `make fmus` first")
    md = read_model_description(str(fmu))
    d = extract(str(fmu), str(workdir / name))
    return os.path.join(d, "binaries", "linux64", name + ".so"), md.guid


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop", type=float, default=40.0, help="simulated time per run [s]")
    ap.add_argument("--step", type=float, default=1e-3, help="macro step [s]")
    ap.add_argument("--repeat", type=int, default=3, help="runs per mode (median reported)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exe = build_loop(work)
        fmus = [x for n in ("vsphs_plant", "vsphs_controller", "vsphs_reference") for x in binary(n, work)]
        rows = []
        for mode, label in MODES.items():
            runs = [json.loads(subprocess.run([str(exe), str(args.stop), str(args.step), str(mode), *fmus],
                                              check=True, capture_output=True, text=True).stdout)
                    for _ in range(args.repeat)]
            row = {"mode": mode, "controller": label}
            for key in runs[0]:
                row[key] = statistics.median(r[key] for r in runs)
            rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"Closed loop of case 1 ({args.stop:g} s at h = {args.step:g} s), median of {args.repeat} runs; "
          "target: plant < 5 us per 1 ms step, controller < 1 us per sample")
    print(f"{'controller':<12} {'plant us/step':>14} {'int. steps/step':>16} {'controller us':>14} {'wall s':>8}")
    for r in rows:
        print(f"{r['controller']:<12} {r['plant_us_per_step']:>14.3f} {r['internal_steps_per_macro_step']:>16.3f} "
              f"{r['controller_us_per_step']:>14.3f} {r['wall_s']:>8.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
