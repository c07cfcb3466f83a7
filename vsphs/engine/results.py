"""Simulation results: a numpy structured array (``time`` first, columns "fmu.variable", as
FMPy has it) plus the metadata needed to read it later (scenario, controller, coupling,
parameters). CSV files are written and read with ``fmpy.util.write_csv``/``read_csv``; the
metadata goes beside them as ``<name>.meta.json``.

Writing is atomic: both files are written to temporary files in the same folder, then renamed
over the old ones, CSV first, meta second, with SIGINT held back between the two renames; an
interruption before that leaves the previous files untouched. The meta records the CSV's row
count and :func:`read_result` refuses a pair whose rows differ (a CSV cut short, or a CSV
and a meta of two different runs).

Reading: :func:`read_result` reads a CSV and its ``.meta.json`` when there is one, and raises
:class:`ResultFileError` (one line, naming the file and what is wrong) when the CSV cannot be
parsed or its first column is not time, the metadata is not a JSON object, a metadata field
has the wrong type (for example ``metric_window = 5``), or the CSV's row count differs from
the ``rows`` its metadata records. A CSV without metadata, such as fmpy's own, is read as it
is."""

from __future__ import annotations

import json
import math
import os
import signal
import threading
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.util import read_csv, write_csv

from .errors import UsageError
from .files import checked_file, read_text

__all__ = ["CSV_LIMIT", "Result", "ResultFileError", "annotate_from_model", "meta_path",
           "read_meta", "read_result", "variable_units", "write_mat"]

#: the largest result CSV read [bytes]: a result of the default in-memory limit (1 GiB) takes
#: about three times that as text
CSV_LIMIT = 4 * 2**30


class ResultFileError(UsageError):
    """A result file that cannot be used, with a message naming the file."""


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
    """Hold SIGINT and SIGTERM back (main thread) for the two renames of an atomic write."""

    def __enter__(self) -> None:
        self.held = (threading.current_thread() is threading.main_thread()
                     and hasattr(signal, "pthread_sigmask"))
        if self.held:
            self.old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})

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


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _pair(meta: dict, key: str, path: Path, numbers: bool) -> tuple | None:
    v = meta.get(key)
    if v is None:
        return None
    ok = isinstance(v, list) and len(v) == 2 and all(
        _is_number(x) if numbers else isinstance(x, str) for x in v)
    if not ok:
        what = "two numbers [start, stop]" if numbers else "two signal names"
        raise ResultFileError(f"{path}: {key} = {json.dumps(v)}: expected {what} or null")
    return tuple(v)


_FIELDS: dict[str, tuple[type | tuple[type, ...], str]] = {
    "scenario": (str, "a string"), "controller": ((str, type(None)), "a string or null"),
    "coupling": (str, "a string"), "step": ((int, float), "a number"),
    "start_time": ((int, float), "a number"), "stop_time": ((int, float), "a number"),
    "description": (str, "a string"), "metric_energy": ((str, type(None)), "a string or null"),
    "paper_case": ((int, type(None)), "an integer or null"),
    "parameters": (dict, "an object {fmu: {name: value}}"), "completed": (bool, "true or false"),
    "error": ((str, type(None)), "a string or null"), "wall_time": ((int, float), "a number"),
    "rows": (int, "an integer"),
}


def read_meta(path: str | Path) -> dict[str, Any] | None:
    """The checked metadata beside a result CSV, or None when it has none."""
    mp = meta_path(path)
    if not mp.is_file():
        return None
    text = read_text(mp, "result metadata", ResultFileError)
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultFileError(f"{mp}: not readable JSON: {exc}") from None
    if not isinstance(meta, dict):
        raise ResultFileError(f"{mp}: expected a JSON object, got {type(meta).__name__}")
    for key, (types, what) in _FIELDS.items():
        if key in meta and (not isinstance(meta[key], types)
                            or (types is int and isinstance(meta[key], bool))):
            raise ResultFileError(f"{mp}: {key} = {json.dumps(meta[key])}: expected {what}")
    for fmu, values in meta.get("parameters", {}).items():
        if not isinstance(values, dict):
            raise ResultFileError(f"{mp}: parameters.{fmu}: expected an object {{name: value}}")
    meta["metric_window"] = _pair(meta, "metric_window", mp, numbers=True)
    meta["metric_error"] = _pair(meta, "metric_error", mp, numbers=False)
    return meta


def variable_units(model: Any, var: Any) -> tuple[str, dict[str, list[float]]]:
    """The unit of ``var`` (its own, else its declared type's; "" for none) and the display units
    ``model`` (an fmpy ModelDescription) defines for it, name -> [factor, offset]."""
    unit = var.unit or (getattr(var.declaredType, "unit", None) if var.declaredType else None)
    definition = next((u for u in model.unitDefinitions if u.name == unit), None)
    display = ({d.name: [float(d.factor or 1.0), float(d.offset or 0.0)]
                for d in definition.displayUnits}
               if definition is not None and definition.displayUnits else {})
    return unit or "", display


def annotate_from_model(result: Result, model: Any, prefix: str | None = None) -> list[str]:
    """Give the columns of ``result`` that ``model`` (an fmpy ModelDescription) declares their
    unit, description and display units, for a result read without metadata (a plain fmpy CSV).
    A column matches a variable by its name, or by ``<prefix>.<name>``; what the result already
    has is kept. Returns the columns annotated."""
    by_name = {v.name: v for v in model.modelVariables}
    done = []
    for col in result.columns[1:]:
        name = col[len(prefix) + 1:] if prefix and col.startswith(prefix + ".") else col
        var = by_name.get(name)
        if var is None or col in result.units:
            continue
        result.units[col], display = variable_units(model, var)
        result.descriptions.setdefault(col, var.description or "")
        if display:
            result.display_units.setdefault(col, display)
        done.append(col)
    return done


def read_result(path: str | Path) -> Result:
    """Read a result CSV (fmpy's format) and its ``.meta.json`` when there is one (see the
    module docstring), raising :class:`ResultFileError` when either cannot be used."""
    path = checked_file(path, "result CSV", CSV_LIMIT, ResultFileError)
    try:
        data = _read_mat(path) if path.suffix.lower() == ".mat" else read_csv(str(path))
    except OSError as exc:
        raise ResultFileError(f"cannot read {path}: {exc.strerror or exc}") from None
    except Exception as exc:   # fmpy/numpy parse errors come as several types
        raise ResultFileError(f"{path} is not a result CSV: {exc}") from None
    names = data.dtype.names or ()
    if not names or names[0] != "time":
        raise ResultFileError(f"{path}: expected a CSV whose first column is time, got"
                              f" {', '.join(names[:3]) or 'no columns'}")
    if len(data) == 0:
        raise ResultFileError(f"{path}: no rows")
    meta = read_meta(path)
    if meta is None:
        return Result(scenario=path.stem, data=data, controller=None,
                      start_time=float(data["time"][0]), stop_time=float(data["time"][-1]))
    rows = meta.pop("rows", None)
    if rows is not None and rows != len(data):
        raise ResultFileError(f"{path}: {len(data)} rows, but {meta_path(path).name} records"
                              f" {rows}: the CSV is incomplete or does not belong to it")
    known = set(Result.__dataclass_fields__) - {"data"}
    meta.setdefault("scenario", path.stem)
    return Result(data=data, **{k: v for k, v in meta.items() if k in known})
