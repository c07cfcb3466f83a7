"""Reference results of the paper's scenarios, stored in the repository (tests/references/).

One CSV per scenario and controller (fmpy's CSV format): ``<scenario>/<controller>.csv``, the
scenario's own coupling (Gauss-Seidel), every :data:`DECIMATION`-th communication point and the
signals of :data:`SIGNALS`. ``manifest.json`` beside them says how they were made (FMU GUIDs
and versions, platform, decimation) so that a failed comparison can be traced.

They are regenerated only on purpose, after a change of the FMUs' numerics has been reviewed:
``python -m vsphs references`` (``--check`` compares fresh runs with them instead, which is
what the test suite does). The wheel carries a copy in ``vsphs/references`` (with the scenarios
in ``vsphs/scenarios``), which an installed package reads; it writes new ones only to a folder
it is given.
"""

from __future__ import annotations

import json
import platform
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
from fmpy.util import write_csv

from ..study.compare import Comparison, compare_arrays
from ..study.master import System
from ..engine.results import Result
from ..study.paper import CONTROLLERS, controller_mode
from ..study.scenario import load_scenario

__all__ = ["CASES", "DECIMATION", "REFERENCE_DIR", "SIGNALS", "check_references",
           "decimate", "in_checkout", "reference_path", "write_references"]

PACKAGE = Path(__file__).resolve().parents[1]
REPO = PACKAGE.parent


def in_checkout() -> bool:
    """Whether this package runs from the repository (a source checkout, or installed editable
    from one) rather than from an installed wheel."""
    return (REPO / "pyproject.toml").is_file() and (REPO / "tests" / "references").is_dir()


REFERENCE_DIR = REPO / "tests" / "references" if in_checkout() else PACKAGE / "references"
SCENARIO_DIR = REPO / "scenarios" if in_checkout() else PACKAGE / "scenarios"
CASES = ("case1_slow", "case2_fast")
DECIMATION = 10
SIGNALS = ("plant.angle", "plant.angle_meas", "plant.velocity", "plant.p1", "plant.p2",
           "plant.pump_speed", "plant.pump_energy", "controller.pump_speed_cmd",
           "controller.x2_hat", "controller.x3_hat", "controller.xe1_hat",
           "controller.xe2_hat", "reference.angle_ref")


def reference_path(case: str, controller: str, directory: str | Path = REFERENCE_DIR) -> Path:
    return Path(directory) / case / f"{controller}.csv"


def decimate(result: Result | np.ndarray, every: int = DECIMATION,
             signals: Sequence[str] = SIGNALS) -> np.ndarray:
    """Rows 0, every, 2*every, ... (and always the last) of time and ``signals``."""
    data = result.data if isinstance(result, Result) else result
    rows = np.arange(0, len(data), every)
    if len(data) and rows[-1] != len(data) - 1:
        rows = np.append(rows, len(data) - 1)
    out = np.zeros(len(rows), dtype=[("time", np.float64)] + [(s, np.float64) for s in signals])
    out["time"] = data["time"][rows]
    for s in signals:
        out[s] = data[s][rows]
    return out


@dataclass
class ReferenceRun:
    case: str
    controller: str
    path: Path
    result: Result


def _runs(cases: Iterable[str], fmu_dir: str | Path | None, directory: Path,
          progress: Callable[[str], None] | None) -> Iterable[ReferenceRun]:
    for case in cases:
        sc = load_scenario(SCENARIO_DIR / f"{case}.toml", fmu_dir=fmu_dir)
        with System(sc) as system:
            for ctrl in CONTROLLERS:
                if progress:
                    progress(f"{case}/{ctrl}")
                res = system.run(parameters={"controller.mode": controller_mode(ctrl)},
                                 progress=False)
                yield ReferenceRun(case, ctrl, reference_path(case, ctrl, directory), res)


def write_references(directory: str | Path = REFERENCE_DIR, *, fmu_dir: str | Path | None = None,
                     cases: Sequence[str] = CASES,
                     progress: Callable[[str], None] | None = None) -> list[Path]:
    """Run every case with every controller and write the reference CSVs and manifest.json."""
    directory = Path(directory)
    written: list[Path] = []
    entries = []
    guids: dict[str, str] = {}
    for run in _runs(cases, fmu_dir, directory, progress):
        run.path.parent.mkdir(parents=True, exist_ok=True)
        write_csv(run.path, decimate(run.result))
        written.append(run.path)
        entries.append({"file": run.path.relative_to(directory).as_posix(), "scenario": run.case,
                        "controller": run.controller, "coupling": run.result.coupling,
                        "step": run.result.step, "rows": int(len(run.result.data))})
    for case in cases:
        sc = load_scenario(SCENARIO_DIR / f"{case}.toml", fmu_dir=fmu_dir)
        for spec in sc.fmus.values():
            guids[spec.path.name] = f"{spec.model.guid} (version {spec.model.version})"
    manifest = {
        "generated_by": "python -m vsphs references",
        "decimation": DECIMATION,
        "signals": list(SIGNALS),
        "fmus": guids,
        "platform": f"{platform.system()} {platform.machine()}, Python {sys.version.split()[0]}",
        "files": entries,
    }
    (directory / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n",
                                             encoding="utf-8")
    return written


def check_references(directory: str | Path = REFERENCE_DIR, *,
                     fmu_dir: str | Path | None = None, cases: Sequence[str] = CASES,
                     progress: Callable[[str], None] | None = None
                     ) -> list[tuple[str, str, Comparison]]:
    """Fresh runs of every case and controller compared with the stored references."""
    from fmpy.util import read_csv
    out = []
    for run in _runs(cases, fmu_dir, Path(directory), progress):
        if not run.path.is_file():
            raise FileNotFoundError(f"{run.path}: no reference; write the references with"
                                    " `python -m vsphs references`")
        cmp = compare_arrays(run.result.data, read_csv(str(run.path)))
        cmp.result_name = f"fresh {run.case}/{run.controller}"
        cmp.reference_name = str(run.path)
        out.append((run.case, run.controller, cmp))
    return out
