"""Writes tests/references_spec_euler/<case>/<controller>.csv.gz: the paper cases run with
docs/controller.md's reference algorithm (discretization 1, tau1 = tau2 = 2 ms) on the plant
without external leakage, every 100th communication point, full-precision numbers. Run only
when the plant's numerics change on purpose; it prints, per file, the largest change of each
column against the files it replaces (for CHANGELOG.md).

    .venv/bin/python tests/references_spec_euler/make.py
"""
from __future__ import annotations

import gzip
import io
import sys
from pathlib import Path

import numpy as np
from fmpy.util import read_csv

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE.parent / "fmu")]
from test_discretization import SPEC_SETTINGS  # the settings the test runs

from vsphs.ci.references import decimate
from vsphs.study.master import System
from vsphs.study.paper import CONTROLLERS, controller_mode
from vsphs.study.scenario import load_scenario

REPO = HERE.parents[1]


def csv_text(data: np.ndarray) -> str:
    out = io.StringIO()
    out.write(",".join(f'"{n}"' for n in data.dtype.names) + "\n")
    for row in data:
        out.write(",".join(repr(float(x)) for x in row) + "\n")
    return out.getvalue()


def main() -> None:
    for case in ("case1_slow", "case2_fast"):
        sc = load_scenario(REPO / "scenarios" / f"{case}.toml", fmu_dir=REPO / "build")
        with System(sc) as system:
            for ctrl in CONTROLLERS:
                res = system.run(parameters={**SPEC_SETTINGS,
                                             "controller.mode": controller_mode(ctrl)},
                                 progress=False)
                new = decimate(res, every=100)
                path = HERE / case / f"{ctrl}.csv.gz"
                if path.exists():
                    tmp = HERE / case / f".{ctrl}.csv"
                    tmp.write_bytes(gzip.decompress(path.read_bytes()))
                    old = read_csv(str(tmp))
                    tmp.unlink()
                    change = {n: float(np.max(np.abs(new[n] - old[n]))) for n in old.dtype.names}
                    print(case, ctrl, " ".join(f"{n}={v:.3g}" for n, v in change.items()))
                path.write_bytes(gzip.compress(csv_text(new).encode(), mtime=0))


if __name__ == "__main__":
    main()
