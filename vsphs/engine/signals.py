"""Signals on inputs: an unconnected Real input follows a time signal during the run.

A signal is one or more sources summed; each source is ``offset + gain * s(t)`` with its shape
``s``:

- :class:`Table`: a time series (a CSV of time and one column, or arrays), interpolated as
  FMPy's ``simulate_fmu(input=...)`` sets inputs before each co-simulation step
  (``fmpy.simulation.Input.interpolate`` with ``after_event=True``): before the first time the
  first value, after the last the last; ``linear`` between samples, and at a time given twice
  (a jump) the value after the jump; ``hold`` the last sample at or before t;
- :class:`Step` 0 before ``time``, 1 from it; :class:`Ramp` 0 before ``start``, ``t - start``
  up to ``stop`` and held after; :class:`Sine` ``sin(2 pi f (t - start) + phase)`` from
  ``start``; :class:`Chirp` a linear chirp ``sin`` from ``f0`` at ``start`` to ``f1`` at
  ``stop`` (scipy.signal.chirp), 0 outside; :class:`Noise` seeded standard normal samples
  (numpy's default_rng), each held for ``sample_time`` (default the macro step) from
  ``start``.

The engine samples a signal at the communication points: the value at t_k is set before the
FMU steps from t_k and held over the step, as FMPy sets inputs before each doStep. Values are
computed per chunk of steps and handed to the compiled kernel with the chunk, so the kernel
keeps its speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

__all__ = ["Chirp", "InputSignal", "Noise", "Ramp", "Sine", "Source", "Step", "Table",
           "SOURCE_TYPES", "read_table_csv", "source_from_table"]


@dataclass(frozen=True)
class Source:
    offset: float = 0.0
    gain: float = 1.0

    def shape(self, t: np.ndarray, step: float) -> np.ndarray:
        raise NotImplementedError

    def values(self, t: np.ndarray, step: float) -> np.ndarray:
        return self.offset + self.gain * self.shape(np.asarray(t, dtype=np.float64), step)


@dataclass(frozen=True)
class Step(Source):
    time: float = 0.0

    def shape(self, t: np.ndarray, step: float) -> np.ndarray:
        # the timed events' rule: from the first communication point >= time - 1e-9*h
        return (t >= self.time - 1e-9 * step).astype(np.float64)


@dataclass(frozen=True)
class Ramp(Source):
    start: float = 0.0
    stop: float = math.inf

    def shape(self, t: np.ndarray, step: float) -> np.ndarray:
        return np.clip(t - self.start, 0.0, self.stop - self.start)


@dataclass(frozen=True)
class Sine(Source):
    frequency: float = 1.0      # Hz
    phase: float = 0.0          # rad
    start: float = 0.0

    def shape(self, t: np.ndarray, step: float) -> np.ndarray:
        s = np.sin(2.0 * math.pi * self.frequency * (t - self.start) + self.phase)
        return np.where(t >= self.start, s, 0.0)


@dataclass(frozen=True)
class Chirp(Source):
    f0: float = 0.1             # Hz at start
    f1: float = 1.0             # Hz at stop
    start: float = 0.0
    stop: float = 1.0

    def shape(self, t: np.ndarray, step: float) -> np.ndarray:
        from scipy.signal import chirp
        tau = t - self.start
        # scipy's chirp is a cosine; phi = -90 deg makes it the sine that starts at 0
        s = chirp(tau, f0=self.f0, t1=self.stop - self.start, f1=self.f1, method="linear",
                  phi=-90.0)
        return np.where((tau >= 0.0) & (t <= self.stop), s, 0.0)


@dataclass(frozen=True)
class Noise(Source):
    seed: int = 0
    sample_time: float | None = None
    start: float = 0.0

    def shape(self, t: np.ndarray, step: float) -> np.ndarray:
        dt = self.sample_time or step
        idx = np.floor((t - self.start) / dt + 1e-9).astype(np.int64)
        n = int(idx.max()) + 1 if len(idx) and idx.max() >= 0 else 0
        # the same draws whatever the chunk: sample i is the i-th of one seeded sequence
        draws = np.random.default_rng(self.seed).standard_normal(max(n, 1))
        return np.where(idx >= 0, draws[np.clip(idx, 0, None)], 0.0)


@dataclass(frozen=True)
class Table(Source):
    time: tuple[float, ...] = ()
    data: tuple[float, ...] = ()
    interpolation: str = "linear"    # or "hold"
    origin: str = ""                 # where the table came from (file and column), for messages

    def shape(self, t: np.ndarray, step: float) -> np.ndarray:
        # fmpy.simulation.Input.interpolate(after_event=True), what fmpy's co-simulation loop
        # applies before each doStep, for an array of times
        tt = np.asarray(self.time, dtype=np.float64)
        vv = np.asarray(self.data, dtype=np.float64)
        n = len(tt)
        if n < 2:
            return np.full(t.shape, vv[0] if len(vv) else 0.0)
        i0 = np.searchsorted(tt, t, side="left")
        first, last = i0 == 0, i0 == n
        if self.interpolation == "hold":
            # the last sample at or before t (a sample within isclose of t counts as reached)
            j = np.searchsorted(tt, t + 1e-9 * np.abs(t), side="right")
            out = vv[np.clip(j - 1, 0, n - 1)]
        else:
            j = np.clip(i0, 1, n - 1)
            t0, t1 = tt[j - 1], tt[j]
            w0 = (t1 - t) / (t1 - t0)
            out = w0 * vv[j - 1] + (1.0 - w0) * vv[j]
            # at a time given twice (a jump): the value after it, the last of the repeats
            at = np.minimum(i0, n - 1)
            repeat = _isclose(tt[:-1], tt[1:])
            last_of_run = np.arange(n)
            for k in range(n - 2, -1, -1):
                if repeat[k]:
                    last_of_run[k] = last_of_run[k + 1]
            jump = _isclose(t, tt[at]) & (at < n - 1) & repeat[np.minimum(at, n - 2)]
            out = np.where(jump, vv[last_of_run[at]], out)
        out = np.where(first, vv[0], out)
        return np.where(last, vv[-1], out)


def _isclose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """math.isclose's default (rel_tol 1e-9, abs_tol 0), elementwise, as fmpy compares."""
    return np.abs(a - b) <= 1e-9 * np.maximum(np.abs(a), np.abs(b))


@dataclass(frozen=True)
class InputSignal:
    """The sources driving one input ("fmu.variable"), summed."""
    variable: str
    sources: tuple[Source, ...] = field(default_factory=tuple)

    def values(self, t: np.ndarray, step: float) -> np.ndarray:
        out = np.zeros(np.shape(t), dtype=np.float64)
        for s in self.sources:
            out += s.values(t, step)
        return out


SOURCE_TYPES: dict[str, type[Source]] = {"csv": Table, "step": Step, "ramp": Ramp,
                                         "sine": Sine, "chirp": Chirp, "noise": Noise}
_KEYS: dict[str, tuple[str, ...]] = {
    "csv": ("file", "column", "interpolation"), "step": ("time",), "ramp": ("start", "stop"),
    "sine": ("frequency", "phase", "start"), "chirp": ("f0", "f1", "start", "stop"),
    "noise": ("seed", "sample_time", "start")}


def read_table_csv(path: Path, column: str | None) -> tuple[np.ndarray, np.ndarray, str]:
    """(time, values, column name) of a CSV with a header row: time first, then one column
    (or ``column`` among several). Raises ValueError naming the file and what was wrong."""
    from fmpy.util import read_csv
    try:
        data = read_csv(str(path))
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except Exception as exc:   # numpy's parser raises several types on a malformed file
        raise ValueError(f"{path}: not a CSV with a header row ({exc})") from None
    names = data.dtype.names or ()
    if not names or names[0] != "time":
        raise ValueError(f"{path}: expected the first column to be 'time', got"
                         f" {names[0] if names else 'no header'!r}")
    others = [n for n in names if n != "time"]
    if column is None:
        if len(others) != 1:
            raise ValueError(f"{path}: {len(others)} columns besides time ({', '.join(others)});"
                             " name one with column = \"...\"")
        column = others[0]
    elif column not in others:
        raise ValueError(f"{path}: no column {column!r}; it has {', '.join(others)}")
    t = np.atleast_1d(np.asarray(data["time"], dtype=np.float64))
    v = np.atleast_1d(np.asarray(data[column], dtype=np.float64))
    if len(t) == 0:
        raise ValueError(f"{path}: no rows")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ValueError(f"{path}: column {column!r} or time holds a value that is not a finite"
                         " number")
    if np.any(np.diff(t) < 0):
        i = int(np.flatnonzero(np.diff(t) < 0)[0])
        raise ValueError(f"{path}: time decreases at line {i + 3} ({float(t[i])!r} ->"
                         f" {float(t[i + 1])!r});"
                         " expected non-decreasing times (a time twice is a jump)")
    return t, v, column


def source_from_table(table: Mapping[str, Any], *, base_dir: Path,
                      number: Callable[[str, Any], float]) -> Source:
    """One source of an ``[[inputs]]`` table (``type``: csv, step, ramp, sine, chirp, noise;
    ``offset``, ``gain``; the type's own keys). ``number(key, value)`` turns a value of the
    input's dimension (offset, gain: a number or a number with a unit) into a float; times
    and frequencies are plain numbers in s and Hz. Raises ValueError naming the key."""
    kind = table.get("type", "csv" if "file" in table else None)
    if kind not in SOURCE_TYPES:
        raise ValueError(f"type: expected one of {', '.join(SOURCE_TYPES)}, got {kind!r}")
    allowed = {"variable", "type", "offset", "gain", *_KEYS[kind]}
    for key in table:
        if key not in allowed:
            raise ValueError(f"{key}: unknown key for a {kind} source; expected"
                             f" {', '.join(sorted(allowed))}")
    common = {"offset": number("offset", table.get("offset", 0.0)),
              "gain": number("gain", table.get("gain", 1.0))}

    def plain(key: str, default: Any) -> Any:
        v = table.get(key, default)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{key}: expected a finite number, got {v!r}")
        return float(v)

    if kind == "csv":
        if not isinstance(table.get("file"), str):
            raise ValueError("file: expected the path of a CSV (time, value)")
        interp = table.get("interpolation", "linear")
        if interp not in ("linear", "hold"):
            raise ValueError(f"interpolation: expected linear or hold, got {interp!r}")
        col = table.get("column")
        if col is not None and not isinstance(col, str):
            raise ValueError(f"column: expected a column name, got {col!r}")
        path = Path(table["file"])
        path = path if path.is_absolute() else base_dir / path
        t, v, col = read_table_csv(path, col)
        return Table(time=tuple(t.tolist()), data=tuple(v.tolist()), interpolation=interp,
                     origin=f"{path}:{col}", **common)
    if kind == "step":
        return Step(time=plain("time", 0.0), **common)
    if kind == "ramp":
        start, stop = plain("start", 0.0), plain("stop", math.inf)
        if stop <= start:
            raise ValueError(f"stop: expected stop > start = {start!r}, got {stop!r}")
        return Ramp(start=start, stop=stop, **common)
    if kind == "sine":
        f = plain("frequency", None)
        if f is None or f <= 0:
            raise ValueError(f"frequency: expected a frequency > 0 in Hz, got {f!r}")
        return Sine(frequency=f, phase=plain("phase", 0.0), start=plain("start", 0.0), **common)
    if kind == "chirp":
        f0, f1 = plain("f0", None), plain("f1", None)
        start, stop = plain("start", 0.0), plain("stop", None)
        if f0 is None or f1 is None or f0 < 0 or f1 <= 0:
            raise ValueError(f"f0, f1: expected frequencies in Hz (f0 >= 0, f1 > 0), got"
                             f" {f0!r}, {f1!r}")
        if stop is None or stop <= start:
            raise ValueError(f"stop: expected the chirp's end time > start = {start!r}, got"
                             f" {stop!r}")
        return Chirp(f0=f0, f1=f1, start=start, stop=stop, **common)
    seed = table.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    dt = plain("sample_time", None)
    if dt is not None and dt <= 0:
        raise ValueError(f"sample_time: expected a time > 0 in s, got {dt!r}")
    return Noise(seed=seed, sample_time=dt, start=plain("start", 0.0), **common)
