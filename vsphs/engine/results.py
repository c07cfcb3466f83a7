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

__all__ = ["Result", "read_result", "meta_path", "write_mat"]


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
    #: findings of the layers above about the run, each {"kind", "time" (first occurrence, s),
    #: "message" (one line)}
    warnings: list[dict[str, Any]] = field(default_factory=list)
    #: per recorded column ("fmu.variable"): its unit and description from modelDescription
    units: dict[str, str] = field(default_factory=dict)
    descriptions: dict[str, str] = field(default_factory=dict)
    #: per recorded column: the FMU's display units of its unit, name -> [factor, offset]
    #: (display value = factor*value + offset)
    display_units: dict[str, dict[str, list[float]]] = field(default_factory=dict)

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
        """Write ``csv_path`` (fmpy's CSV format; a name ending in .mat: a MATLAB file, see
        :func:`write_mat`) and ``<stem>.meta.json`` beside it, atomically (see the module
        docstring)."""
        csv_path = Path(csv_path)
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        mp = meta_path(csv_path)
        tag = f".tmp-{os.getpid()}-{threading.get_ident()}"
        tmp_csv = csv_path.with_name(f".{csv_path.name}{tag}")
        tmp_meta = mp.with_name(f".{mp.name}{tag}")
        try:
            if csv_path.suffix.lower() == ".mat":
                write_mat(tmp_csv, self)
            else:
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


def _matlab_name(name: str) -> str:
    """A MATLAB identifier for a name: letters, digits and _, starting with a letter."""
    out = "".join(c if c.isalnum() or c == "_" else "_" for c in name)
    return out if out[:1].isalpha() else f"v_{out}"


def write_mat(path: str | Path, result: "Result") -> Path:
    """A MATLAB file (scipy.io.savemat, format 5) of a result:

    - ``data``: the rows x columns matrix, time first; ``columns``, ``units``,
      ``descriptions``: cell arrays of the column names ("fmu.variable"), their units and
      descriptions (from the FMUs' modelDescription; "s" and "time" for time);
    - ``signals``: a struct per FMU with a field per variable (names made MATLAB identifiers:
      ``signals.plant.angle``), and ``signals.time``;
    - ``meta``: the run's metadata as JSON text (what the .meta.json holds).

    In MATLAB: ``r = load("run.mat"); plot(r.signals.time, r.signals.plant.angle)``."""
    from scipy.io import savemat
    names = list(result.data.dtype.names)
    matrix = np.column_stack([np.asarray(result.data[n], dtype=np.float64) for n in names]) \
        if len(names) else np.zeros((0, 0))
    units = ["s" if n == "time" else result.units.get(n, "") for n in names]
    descr = ["time" if n == "time" else result.descriptions.get(n, "") for n in names]
    signals: dict[str, Any] = {"time": matrix[:, 0:1] if len(names) else matrix}
    for j, n in enumerate(names[1:], start=1):
        fmu, _, var = n.partition(".")
        if var:
            signals.setdefault(_matlab_name(fmu), {})[_matlab_name(var)] = matrix[:, j:j + 1]
        else:
            signals[_matlab_name(n)] = matrix[:, j:j + 1]
    savemat(str(path), {"data": matrix, "columns": np.array(names, dtype=object),
                        "units": np.array(units, dtype=object),
                        "descriptions": np.array(descr, dtype=object), "signals": signals,
                        "meta": json.dumps(result.metadata())},
            format="5", do_compression=True, oned_as="column")
    return Path(path)


def _read_mat(path: Path) -> np.ndarray:
    from scipy.io import loadmat
    m = loadmat(str(path))
    if "data" not in m or "columns" not in m:
        raise ValueError(f"{path}: not a result written by vsphs (no data and columns)")
    names = [str(np.squeeze(c)) for c in np.ravel(m["columns"])]
    matrix = np.atleast_2d(m["data"])
    if matrix.shape[1] != len(names):
        raise ValueError(f"{path}: data has {matrix.shape[1]} columns for {len(names)} names")
    out = np.zeros(matrix.shape[0], dtype=[(n, np.float64) for n in names])
    for j, n in enumerate(names):
        out[n] = matrix[:, j]
    return out


def meta_path(csv_path: str | Path) -> Path:
    csv_path = Path(csv_path)
    return csv_path.with_name(csv_path.stem + ".meta.json")


def read_result(csv_path: str | Path) -> Result:
    """Read a CSV written by :meth:`Result.write` (or any fmpy-style CSV; then with little
    metadata)."""
    csv_path = Path(csv_path)
    data = _read_mat(csv_path) if csv_path.suffix.lower() == ".mat" else read_csv(csv_path)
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
