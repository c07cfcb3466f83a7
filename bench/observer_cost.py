"""CPU time per controller sample for each observer discretization and number of sub-steps
(docs/controller.md, "Convergence"): builds bench/observer_cost.c against the controller's
sources and prints the minimum over repeats (CPU time, so less sensitive to other load).

    python bench/observer_cost.py [--repeat 5] [--samples 20000]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONFIGS = [(1, 1), (3, 1), (3, 16), (3, 64), (3, 256), (4, 1), (4, 8), (4, 16), (4, 32), (4, 64)]


def build(work: Path) -> Path:
    ctl, common = REPO / "fmu" / "controller", REPO / "fmu" / "common"
    exe = work / "observer_cost"
    sources = [ctl / s for s in ("nominal.c", "eso.c", "dob.c", "observers.c", "dsc.c", "pid.c",
                                 "controller.c")] + [common / "vartable.c", common / "checks.c"]
    import fmpy  # the FMI headers the build uses
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-std=c11", "-O2", f"-I{common}", f"-I{ctl}", f"-I{headers}",
                    str(REPO / "bench" / "observer_cost.c"),
                    *map(str, sources), "-lm", "-o", str(exe)], check=True)
    return exe


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--samples", type=int, default=20000)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        exe = build(Path(tmp))
        print("| discretization | sub-steps | DESO ns/sample | SESO ns/sample |")
        print("|---|---|---|---|")
        for disc, n in CONFIGS:
            row = []
            for mode in (1, 2):
                best = min(float(subprocess.run([str(exe), str(disc), str(n), str(mode),
                                                 str(a.samples)], capture_output=True, text=True,
                                                check=True).stdout.split()[1])
                           for _ in range(a.repeat))
                row.append(f"{best:.0f}")
            print(f"| {disc} | {n} | {row[0]} | {row[1]} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
