"""Baselines of any scenario for CI: reference results plus a manifest, and the lookup that
``check`` uses to find the reference for a result.

``python -m vsphs baseline SCENARIO [--controllers deso,pid] --out DIR`` runs the scenario (once
per controller when it has a controller instance and controllers are given, else once as it
is) and writes, in DIR::

    <run>.csv, <run>.meta.json    one result per run (<run> = the controller's short name, or
                                  the scenario's name for a scenario without a controller)
    manifest.json                 scenario (name, file, SHA-256 of its text), the --set values,
                                  the FMUs (file, GUID, version), the runs, decimation, platform

Later ``python -m vsphs check RESULT.csv DIR`` compares a fresh result with the run of DIR that
has the same controller (see :func:`reference_for`).
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from ..study.master import System
from ..engine.files import read_text
from ..engine.errors import UsageError
from ..engine.recording import thin
from ..engine.results import Result
from ..study.scenario import Scenario, load_scenario
from ..study.paper import controller_mode, controller_name

__all__ = ["BaselineError", "MANIFEST", "reference_for", "write_baseline"]

MANIFEST = "manifest.json"


class BaselineError(UsageError):
    """A baseline that cannot be written or used (message names the folder and the problem)."""


@dataclass
class BaselineRun:
    name: str
    path: Path
    result: Result


def write_baseline(scenario_path: str | Path, out_dir: str | Path, *,
                   controllers: Sequence[str] | None = None,
                   parameters: Mapping[str, Any] | None = None,
                   fmu_dir: str | Path | None = None, coupling: str | None = None,
                   every: int = 1, progress: Callable[[str], None] | None = None
                   ) -> list[BaselineRun]:
    """Run the scenario and write its baseline into ``out_dir`` (see the module docstring)."""
    scenario_path = Path(scenario_path)
    out = Path(out_dir)
    if every < 1:
        raise BaselineError(f"--every {every}: expected an integer >= 1")
    base = load_scenario(scenario_path, fmu_dir=fmu_dir, parameters=parameters)
    if controllers and base.controller_mode is None:
        raise BaselineError(f"{scenario_path}: --controllers given, but the scenario has no"
                            " controller instance with a 'mode' parameter")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BaselineError(f"--out {out}: cannot create the folder: {exc.strerror or exc}") \
            from None
    plan: list[tuple[str, Scenario]] = []
    if controllers:
        for c in controllers:
            name = controller_name(controller_mode(c))
            plan.append((name, load_scenario(scenario_path, controller=name, fmu_dir=fmu_dir,
                                             parameters=parameters)))
    else:
        plan.append((base.controller or base.name, base))
    runs: list[BaselineRun] = []
    for name, sc in plan:
        if progress:
            progress(f"{sc.name}/{name}")
        with System(sc) as system:
            res = system.run(coupling=coupling, progress=False)
        res = thin(res, every)
        path = out / f"{name}.csv"
        res.write(path)
        runs.append(BaselineRun(name, path, res))
    text = scenario_path.read_bytes()
    manifest = {
        "generated_by": "python -m vsphs baseline",
        "scenario": {"name": base.name, "file": str(scenario_path),
                     "sha256": hashlib.sha256(text).hexdigest()},
        "overrides": dict(parameters or {}),
        "coupling": runs[0].result.coupling if runs else None,
        "decimation": every,
        "fmus": {n: {"file": s.path.name, "guid": s.model.guid, "version": s.model.version}
                 for n, s in base.fmus.items()},
        "platform": f"{platform.system()} {platform.machine()}, Python {sys.version.split()[0]}",
        "runs": [{"name": r.name, "file": r.path.name, "controller": r.result.controller,
                  "rows": int(len(r.result.data))} for r in runs],
    }
    (out / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return runs


def reference_for(directory: str | Path, result: Result) -> Path:
    """The reference CSV in a baseline folder for ``result``: the run with the result's
    controller, or the only run. BaselineError when none fits."""
    directory = Path(directory)
    mp = directory / MANIFEST
    if not mp.exists():
        raise BaselineError(f"{directory}: not a baseline folder (no {MANIFEST}); write one"
                            " with `vsphs baseline`")
    text = read_text(mp, "baseline manifest", BaselineError)
    try:
        manifest = json.loads(text)
        runs = manifest["runs"]
        if not isinstance(runs, list):
            raise TypeError
        names = {str(r["name"]): directory / str(r["file"]) for r in runs}
        by_ctrl = {r.get("controller"): directory / str(r["file"]) for r in runs}
    except OSError as exc:
        raise BaselineError(f"{directory}: not a baseline folder ({MANIFEST}:"
                            f" {exc.strerror or exc}); write one with `vsphs baseline`") from None
    except (ValueError, KeyError, TypeError, AttributeError):
        raise BaselineError(f"{mp}: expected a manifest written by `vsphs baseline`"
                            " (an object with a list 'runs' of {name, file})") from None
    if result.controller in by_ctrl:
        return by_ctrl[result.controller]
    if len(names) == 1:
        return next(iter(names.values()))
    raise BaselineError(f"{directory}: no run for controller {result.controller!r} of"
                        f" {result.scenario}; the baseline has {', '.join(sorted(names))}")
