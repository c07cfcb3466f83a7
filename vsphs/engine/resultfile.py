"""Reading result files for the commands that only read them (``plot``, ``check``), with the
checks a hand-edited, truncated or foreign file needs.

:func:`load_result` reads a CSV (fmpy's format) and its ``.meta.json`` when there is one, and
raises :class:`ResultFileError` (one line, naming the file and what is wrong) when the CSV
cannot be parsed, the metadata is not a JSON object, a metadata field has the wrong type (for
example ``metric_window = 5``), or the CSV's row count differs from the ``rows`` its metadata
records (a result cut short after its metadata was written). A CSV without metadata, such as
fmpy's own, is read as it is.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from fmpy.util import read_csv

from .errors import UsageError
from .results import Result, meta_path

__all__ = ["ResultFileError", "load_result", "read_meta"]


class ResultFileError(UsageError):
    """A result file that cannot be used, with a message naming the file."""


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
    try:
        meta = json.loads(mp.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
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


def load_result(path: str | Path) -> Result:
    """Read a result CSV and its metadata with the checks of this module."""
    path = Path(path)
    try:
        data = read_csv(str(path))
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
