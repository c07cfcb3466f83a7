"""Ecos (ecospy, a C++ co-simulation engine) beside the engine on the same FMUs: the SSP export
of case 1 (vsphs.export.structures.export_ssp, its parameter bindings applied by Ecos) run by
Ecos' command-line program (Jacobi coupling, single-threaded) and by the engine's compiled kernel
(Jacobi), timed in CPU time (the shared cores make wall times mostly waiting), and their plant
angle compared at the six decimals Ecos writes.

    .venv/bin/python bench/ecos_peer.py [--stop 40] [--repeat 3]

Needs the optional extra ``ecos`` (pip install ecospy; its binary needs Debian's libtbb12).
"""
from __future__ import annotations

import argparse
import csv
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

BENCH = Path(__file__).resolve().parent
REPO = BENCH.parent
sys.path.insert(0, str(REPO))

from vsphs.export.structures import export_ssp  # noqa: E402
from vsphs.study.master import System  # noqa: E402
from vsphs.study.scenario import Scenario, load_scenario  # noqa: E402


class EcosUnavailable(Exception):
    """ecospy is not installed, or its library does not load here."""


def ecos_binary(work: Path) -> Path | None:
    """A runnable copy of the ecos program shipped inside the ecospy package, or None if ecospy
    is not installed.  Raises EcosUnavailable if ecospy is installed but its library does not
    load (it loads it on import; without Debian's libtbb12 that is an OSError)."""
    try:
        import ecospy
    except ImportError:
        return None
    except OSError as exc:
        raise EcosUnavailable(f"ecospy's library does not load ({exc}; apt-get install"
                              " libtbb12)") from exc
    src = Path(ecospy.__file__).parent / "binaries" / ("ecos.exe" if os.name == "nt" else "ecos")
    if not src.is_file():
        return None
    exe = work / src.name
    shutil.copy2(src, exe)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    return exe


def child_cpu() -> float:
    t = os.times()
    return t.children_user + t.children_system


def run_ecos(exe: Path, ssp: Path, stop: float, step: float, csv_out: bool) -> float:
    """One Ecos run in ssp's folder; returns its CPU time [s]."""
    cmd = [str(exe), "simulate", "--path", str(ssp), "--stopTime", repr(stop), "--stepSize",
           repr(step), "--noParallel", "-l", "warn"] + ([] if csv_out else ["--noCsv"])
    c = child_cpu()
    proc = subprocess.run(cmd, cwd=ssp.parent, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"ecos failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
    return child_cpu() - c


def read_ecos_angle(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with path.open() as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    head = [h.strip() for h in rows[0]]
    ti, ai = head.index("time"), head.index("plant::angle[REAL]")
    data = np.array([[float(r[ti]), float(r[ai])] for r in rows[1:] if r])
    return data[:, 0], data[:, 1]


def ecos_peer(sc: Scenario, repeat: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        try:
            exe = ecos_binary(work)
        except EcosUnavailable as exc:
            return {"skipped": str(exc)}
        if exe is None:
            return {"skipped": "ecospy is not installed (pip install '.[ecos]')"}
        ssp = export_ssp(sc, work / f"{sc.name}.ssp")
        try:
            run_ecos(exe, ssp, sc.stop_time, sc.step, True)
        except (RuntimeError, OSError) as exc:
            return {"skipped": f"ecos does not run here: {exc}"}
        t_e, angle_e = read_ecos_angle(next(work.glob("*.csv")))
        cpu_ecos, cpu_engine = [], []
        with System(sc) as system:
            ref = system.run(progress=False, coupling="jacobi")
            kernel = system.stepped_in == "kernel"
            for _ in range(repeat):
                cpu_ecos.append(run_ecos(exe, ssp, sc.stop_time, sc.step, False))
                c = time.thread_time()
                system.run(progress=False, coupling="jacobi")
                cpu_engine.append(time.thread_time() - c)
    # Ecos writes one row per step from t = h on, %f (six decimals)
    t_v = np.asarray(ref.time)
    idx = np.searchsorted(t_v, t_e - 1e-12)
    ok = (idx < len(t_v)) & (np.abs(t_v[np.minimum(idx, len(t_v) - 1)] - t_e) < 1e-9)
    mine = np.asarray(ref["plant.angle"])[idx[ok]]
    diff = np.abs(np.round(mine, 6) - angle_e[ok])
    n = sc.n_steps
    return {"steps": n, "engine_kernel": kernel, "cpu_us_per_step_engine": 1e6 * min(cpu_engine) / n,
            "cpu_us_per_step_ecos": 1e6 * min(cpu_ecos) / n,
            "ratio_engine_ecos": min(cpu_engine) / min(cpu_ecos),
            "compared_points": int(ok.sum()),
            "max_angle_diff_at_6_decimals": float(diff.max()) if len(diff) else float("nan"),
            "points_differing_at_6_decimals": int((diff > 5e-7).sum())}


def print_ecos(r: dict[str, Any], repeat: int) -> None:
    if "skipped" in r:
        print(f"Ecos beside the engine: skipped ({r['skipped']})")
        return
    print(f"Ecos (ecospy, SSP export of case 1, Jacobi, single-threaded) beside the engine"
          f" (Jacobi, {'compiled kernel' if r['engine_kernel'] else 'Python loop'}), CPU time,"
          f" fastest of {repeat}: engine {r['cpu_us_per_step_engine']:.2f} us/step, Ecos"
          f" {r['cpu_us_per_step_ecos']:.2f} us/step, engine/Ecos {r['ratio_engine_ecos']:.3f};"
          f" plant.angle at Ecos' six decimals: {r['points_differing_at_6_decimals']} of"
          f" {r['compared_points']} points differ (max {r['max_angle_diff_at_6_decimals']:.1e})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop", type=float, default=40.0, help="simulated time [s]")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs (fastest kept)")
    args = ap.parse_args()
    sc = load_scenario(REPO / "scenarios" / "case1_slow.toml", controller="deso")
    if args.stop < sc.stop_time:
        from dataclasses import replace
        sc = replace(sc, stop_time=args.stop, n_steps=round(args.stop / sc.step))
    print_ecos(ecos_peer(sc, args.repeat), args.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
