"""The plant's cost and accuracy per macro step over the matrix of `make bench`: case 1 and
case 2, external leakage C_e = 0, 0.01*C_t and 0.1*C_t, each controller.

For each cell the closed loop runs once through the engine (Gauss-Seidel, the compiled kernel)
to record the pump speed command over each 1 ms step; the plant alone is then replayed on that
command (bench/plant_replay.c, no FMI layer, the FMU's own sources and flags):

- cost: the CPU time per macro step (the fastest of --repeat runs: CPU time, because the cores
  are shared) and the callgrind instruction count per macro step (repeatable under any load;
  taken from the difference of two runs over --callgrind-span and twice that, so that the
  program's start-up and initialization cancel), each also per integrator step;
- work: integrator steps, rejected steps, evaluations of f and of f with the Jacobian, LU
  factorizations per macro step, and the share of the time each regime takes
  (bench/plant_profile.c: valve corner = a check valve opening or closing, valve open, relief,
  end stop, friction near zero velocity);
- error: the largest difference over all 1 ms points from the same plant at rtol 1e-11
  (which bench/run_all.py checks against the independent scipy solution,
  tests/plant_reference.py) in angle, velocity, chamber pressures and pump energy.

    .venv/bin/python bench/plant_matrix.py [--stop S] [--repeat 3] [--callgrind-span 1] [--json]
        [--full-valve-law]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

BENCH = Path(__file__).resolve().parent
REPO = BENCH.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(BENCH))

from native import (build_plant_profile, build_plant_replay, run_plant_profile,  # noqa: E402
                    run_plant_replay)
from vsphs.study.master import System  # noqa: E402
from vsphs.study.scenario import load_scenario  # noqa: E402

CASES = ("case1_slow", "case2_fast")
C_E_FACTORS = (0.0, 0.01, 0.1)           # C_e / C_t
CONTROLLERS = {1: "DESO-OFRBC", 2: "SESO-OFRBC", 3: "VF-PID"}
REFERENCE_RTOL = 1e-11
#: the goals of the plant's numerics (docs/benchmarks.md)
GOAL_US_PER_STEP = 2.0
GOAL_ANGLE_RAD = 1e-7


def command_profiles(case: str, stop: float | None, fmu_dir: str | None
                     ) -> tuple[dict[str, float], dict[tuple[float, int], np.ndarray]]:
    """The plant parameters of a case and, per (C_e factor, mode), the command over each step."""
    sc = load_scenario(REPO / "scenarios" / f"{case}.toml", fmu_dir=fmu_dir)
    plant = {k: float(v) for k, v in sc.fmus["plant"].parameters.items()}
    c_t = float(sc.variable("plant.C_t").start)
    out = {}
    with System(sc) as system:
        for factor in C_E_FACTORS:
            for mode in CONTROLLERS:
                res = system.run(progress=False, parameters={"controller.mode": mode,
                                                             "plant.C_e": factor * c_t})
                u = np.asarray(res["controller.pump_speed_cmd"], dtype=np.float64)[1:]
                if stop is not None:
                    u = u[:round(stop / sc.step)]
                out[factor, mode] = u
    plant["C_t"] = c_t
    return plant, out


def callgrind_instructions(exe: Path, commands: np.ndarray, parameters: dict[str, float],
                           work: Path) -> float | None:
    """Instructions (callgrind Ir) of the plant replay over ``commands``; None without valgrind."""
    if shutil.which("valgrind") is None:
        return None
    cmd_file, out, cg = work / "u.bin", work / "x.bin", work / "callgrind.out"
    np.ascontiguousarray(commands, dtype=np.float64).tofile(cmd_file)
    args = [f"plant.{k}={v!r}" for k, v in parameters.items()]
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg}",
                    str(exe), str(cmd_file), "0.001", "1", str(out), *args],
                   check=True, capture_output=True)
    m = re.search(r"^summary:\s+(\d+)", cg.read_text(), re.M)
    return float(m.group(1)) if m else None


def cell(replay: Path, profile_exe: Path, plant: dict[str, float], factor: float, mode: int,
         u: np.ndarray, repeat: int, cg_steps: int, work: Path, valve_regimes: bool = True
         ) -> dict[str, Any]:
    par = {k: v for k, v in plant.items() if k != "C_t"}
    par["C_e"] = factor * plant["C_t"]
    par["valve_regimes"] = int(valve_regimes)
    n = len(u)
    rep, x = run_plant_replay(replay, u, 1e-3, par, repeat)
    # the reference is always the full model (valve_regimes off) at a tight tolerance
    _, ref = run_plant_replay(replay, u, 1e-3, {**par, "valve_regimes": 0,
                                                "rtol": REFERENCE_RTOL,
                                                "atol": REFERENCE_RTOL / 10})
    prof = run_plant_profile(profile_exe, u, 1e-3, par)
    steps = rep["internal_steps"] / n
    ir = None
    if cg_steps > 0:
        a = callgrind_instructions(replay, u[:cg_steps], par, work)
        b = callgrind_instructions(replay, u[:2 * cg_steps], par, work)
        ir = None if a is None or b is None else (b - a) / cg_steps
    # integrator steps over the second callgrind span, for Ir per integrator step
    cg_int = (run_plant_profile(profile_exe, u[:2 * cg_steps], 1e-3, par)["accepted"]
              - run_plant_profile(profile_exe, u[:cg_steps], 1e-3, par)["accepted"]) \
        if cg_steps > 0 else 0
    err = np.abs(x - ref).max(axis=0)
    cpu_us = 1e6 * min(rep["cpu_s"]) / n
    share = {k: v["time_s"] / (n * 1e-3) for k, v in prof["regimes"].items()}
    return {
        "C_e_over_C_t": factor, "mode": mode, "controller": CONTROLLERS[mode],
        "macro_steps": n, "cpu_us_per_macro_step": cpu_us,
        "cpu_us_per_integrator_step": cpu_us / steps,
        "ir_per_macro_step": ir,
        "ir_per_integrator_step": ir * cg_steps / cg_int if ir is not None and cg_int else None,
        "integrator_steps_per_macro_step": steps,
        "rejected_per_macro_step": prof["rejected"] / n,
        "f_evals_per_macro_step": prof["f_evals"] / n,
        "f_and_jacobian_evals_per_macro_step": prof["fj_evals"] / n,
        "lu_per_macro_step": prof["lu"] / n,
        "time_share": share,
        "max_error": {"angle_rad": float(err[0]), "velocity_rad_s": float(err[1]),
                      "p1_pa": float(err[2]), "p2_pa": float(err[3]),
                      "pump_energy_j": float(err[4])},
        "pump_energy_j": float(ref[-1, 4]),
    }


def plant_matrix(stop: float | None = None, repeat: int = 3, callgrind_span: float = 1.0,
                 fmu_dir: str | None = None, valve_regimes: bool = True) -> list[dict[str, Any]]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        replay = build_plant_replay(work / "native")
        profile_exe = build_plant_profile(work / "native")
        cg_steps = round(callgrind_span / 1e-3)
        for case in CASES:
            plant, profiles = command_profiles(case, stop, fmu_dir)
            for (factor, mode), u in profiles.items():
                row = cell(replay, profile_exe, plant, factor, mode, u, repeat,
                           min(cg_steps, len(u) // 2), work, valve_regimes)
                rows.append({"case": case, **row})
    return rows


def print_matrix(rows: list[dict[str, Any]], repeat: int) -> None:
    load = os.getloadavg()[0]
    print(f"Plant alone on each closed loop's command (bench/plant_replay.c), per 1 ms macro"
          f" step; CPU time the fastest of {repeat} runs (load average {load:.1f} now), Ir ="
          " callgrind instructions; errors: max over all points against the plant at rtol"
          f" {REFERENCE_RTOL:g}. Goals: <= {GOAL_US_PER_STEP:g} us per macro step, angle <="
          f" {GOAL_ANGLE_RAD:g} rad")
    head = (f"{'case':<10} {'C_e/C_t':>7} {'controller':<11} {'CPU us':>7} {'us/int':>6}"
            f" {'Ir/step':>8} {'Ir/int':>6} {'int/step':>8} {'rej':>5} {'LU':>5} {'f':>5}"
            f" {'f+J':>5} {'held':>5} {'corner':>6} {'open':>5} {'fric0':>5} {'angle err':>9}"
            f" {'p err Pa':>8} {'E err J':>8}")
    print(head)
    for r in rows:
        e, s = r["max_error"], r["time_share"]
        ir = f"{r['ir_per_macro_step']:8.0f}" if r["ir_per_macro_step"] else f"{'-':>8}"
        iri = f"{r['ir_per_integrator_step']:6.0f}" if r["ir_per_integrator_step"] else f"{'-':>6}"
        print(f"{r['case']:<10} {r['C_e_over_C_t']:>7g} {r['controller']:<11}"
              f" {r['cpu_us_per_macro_step']:7.2f} {r['cpu_us_per_integrator_step']:6.3f}"
              f" {ir} {iri} {r['integrator_steps_per_macro_step']:8.2f}"
              f" {r['rejected_per_macro_step']:5.2f} {r['lu_per_macro_step']:5.2f}"
              f" {r['f_evals_per_macro_step']:5.1f} {r['f_and_jacobian_evals_per_macro_step']:5.1f}"
              f" {s['valve_held']:5.3f} {s['valve_corner']:6.3f} {s['valve_open']:5.3f}"
              f" {s['friction_zero']:5.3f}"
              f" {e['angle_rad']:9.2e} {max(e['p1_pa'], e['p2_pa']):8.1f}"
              f" {e['pump_energy_j']:8.2e}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop", type=float, help="simulated time per cell [s] (default: the case's)")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per cell (fastest kept)")
    ap.add_argument("--callgrind-span", type=float, default=1.0,
                    help="seconds of each cell counted by callgrind (0: skip)")
    ap.add_argument("--fmu-dir", metavar="DIR", help="directory of the FMUs")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ap.add_argument("--full-valve-law", action="store_true",
                    help="the plant with valve_regimes = false (docs/model.md) instead of its"
                    " default")
    args = ap.parse_args()
    rows = plant_matrix(args.stop, args.repeat, args.callgrind_span, args.fmu_dir,
                        not args.full_valve_law)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print_matrix(rows, args.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
