"""Simulation results: a numpy structured array (``time`` first, columns "fmu.variable", as
FMPy has it) plus the metadata needed to read it later (scenario, controller, coupling,
parameters). CSV files are written and read with ``fmpy.util.write_csv``/``read_csv``; the
metadata goes beside them as ``<name>.meta.json``.

Writing is atomic: both files are written to temporary files in the same folder, then renamed
over the old ones, CSV first, meta second, with SIGINT held back between the two renames; an
interruption before that leaves the previous files untouched. The meta records the CSV's row
count and :func:`read_result` refuses a pair whose rows differ (a CSV cut short, or a CSV
and a meta of two different runs)."""

from __future__ import annotations

import json
import os
import signal
import threading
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
        """Write ``csv_path`` (fmpy's CSV format) and ``<stem>.meta.json`` beside it,
        atomically (see the module docstring)."""
        csv_path = Path(csv_path)
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        mp = meta_path(csv_path)
        tag = f".tmp-{os.getpid()}-{threading.get_ident()}"
        tmp_csv = csv_path.with_name(f".{csv_path.name}{tag}")
        tmp_meta = mp.with_name(f".{mp.name}{tag}")
        try:
            write_csv(tmp_csv, self.data)
            tmp_meta.write_text(json.dumps(self.metadata(), indent=2) + "\n", encoding="utf-8")
            with _sigint_held():
                os.replace(tmp_csv, csv_path)
                os.replace(tmp_meta, mp)
        finally:
            for t in (tmp_csv, tmp_meta):
                try:
                    t.unlink()
                except FileNotFoundError:
                    pass
        return csv_path


class _sigint_held:
    """Hold SIGINT back (main thread) for the two renames of an atomic write."""

    def __enter__(self) -> None:
        self.held = (threading.current_thread() is threading.main_thread()
                     and hasattr(signal, "pthread_sigmask"))
        if self.held:
            self.old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})

    def __exit__(self, *exc: Any) -> None:
        if self.held:
            signal.pthread_sigmask(signal.SIG_SETMASK, self.old)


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
    try:
        meta = json.loads(mp.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{mp}: not valid JSON: {exc}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{mp}: expected a JSON object, got {type(meta).__name__}")
    rows = meta.pop("rows", None)
    if isinstance(rows, int) and rows != len(data):
        raise ValueError(f"{csv_path} has {len(data)} rows but its {mp.name} says {rows}: a"
                         " partial file or a CSV and a meta of different runs")
    for key in ("metric_window", "metric_error"):
        if meta.get(key) is not None:
            if not (isinstance(meta[key], list) and len(meta[key]) == 2):
                raise ValueError(f"{mp}: {key}: expected a pair, got {meta[key]!r}")
            meta[key] = tuple(meta[key])
    known = set(Result.__dataclass_fields__) - {"data"}
    return Result(data=data, **{k: v for k, v in meta.items() if k in known})
