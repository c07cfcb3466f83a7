"""Simulation results: a numpy structured array (``time`` first, columns "fmu.variable", as
FMPy has it) plus the metadata needed to read it later (scenario, controller, coupling,
parameters). CSV files are written and read with ``fmpy.util.write_csv``/``read_csv``; the
metadata goes beside them as ``<name>.meta.json``."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.util import read_csv, write_csv

__all__ = ["Result", "read_result", "meta_path"]


@dataclass
class Result:
    scenario: str
    data: np.ndarray
    controller: str | None = None
    coupling: str = "gauss-seidel"
    step: float = 0.0
    start_time: float = 0.0
    stop_time: float = 0.0
    description: str = ""
    metric_window: tuple[float, float] | None = None
    metric_error: tuple[str, str] | None = None
    metric_energy: str | None = None
    paper_case: int | None = None
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)
    completed: bool = True
    error: str | None = None
    wall_time: float = 0.0
    #: "completed", "failed" (SimulationError), "discarded" (an FMU's doStep returned
    #: Discard: the run stopped cleanly at ``stopped_at``), "terminated" (an FMI 3.0 FMU asked
    #: to stop), "interrupted" (Ctrl-C)
    status: str = "completed"
    stopped_at: float | None = None
    record_every: int = 1
    #: FMU messages at warning level and above, one per kind with its count
    messages: list[dict[str, Any]] = field(default_factory=list)

    @property
    def time(self) -> np.ndarray:
        return self.data["time"]

    @property
    def columns(self) -> tuple[str, ...]:
        return self.data.dtype.names

    def __getitem__(self, column: str) -> np.ndarray:
        return self.data[column]

    def __contains__(self, column: str) -> bool:
        return column in self.data.dtype.names

    def parameter(self, qualified: str, default: Any = None) -> Any:
        """The value a parameter had in this run ("fmu.name"), if it was recorded."""
        fmu, name = qualified.split(".", 1)
        return self.parameters.get(fmu, {}).get(name, default)

    def metadata(self) -> dict[str, Any]:
        meta = asdict(self)
        del meta["data"]
        meta["rows"] = int(len(self.data))
        return meta

    def write(self, csv_path: str | Path) -> Path:
        """Write ``csv_path`` (fmpy's CSV format) and ``<stem>.meta.json`` beside it."""
        csv_path = Path(csv_path)
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        write_csv(csv_path, self.data)
        meta_path(csv_path).write_text(json.dumps(self.metadata(), indent=2) + "\n",
                                       encoding="utf-8")
        return csv_path


def meta_path(csv_path: str | Path) -> Path:
    csv_path = Path(csv_path)
    return csv_path.with_name(csv_path.stem + ".meta.json")


def read_result(csv_path: str | Path) -> Result:
    """Read a CSV written by :meth:`Result.write` (or any fmpy-style CSV; then with little
    metadata)."""
    csv_path = Path(csv_path)
    data = read_csv(csv_path)
    mp = meta_path(csv_path)
    if not mp.is_file():
        return Result(scenario=csv_path.stem, data=data,
                      start_time=float(data["time"][0]), stop_time=float(data["time"][-1]))
    meta = json.loads(mp.read_text(encoding="utf-8"))
    meta.pop("rows", None)
    for key in ("metric_window", "metric_error"):
        if meta.get(key) is not None:
            meta[key] = tuple(meta[key])
    known = set(Result.__dataclass_fields__) - {"data"}
    return Result(data=data, **{k: v for k, v in meta.items() if k in known})
