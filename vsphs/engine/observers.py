"""Observers: what watches a run. The recorder fills the result rows from the bus, the finite
check stops a run whose real outputs are NaN or infinite, the progress bar shows how far it is.

The execution calls ``observe(k)`` on each step observer after communication point ``k`` has
been reached (k = 0 after initialization); a compiled stepping kernel may do the recorder's and
the finite check's work itself for a chunk of steps, with the same arrays (see
:meth:`vsphs.engine.execution.Execution.advance`).
"""

from __future__ import annotations

import math
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from .fmu import Failure

if TYPE_CHECKING:
    from .execution import Plan

__all__ = ["Recorder", "FiniteCheck", "ProgressBar"]


class Recorder:
    """The result rows: time and the recorded columns of every ``every``-th communication
    point (and the last one), read from the bus with one numpy operation per type."""

    def __init__(self, plan: "Plan", times: Any, every: int = 1):
        """``times``: the communication points (an execution's Grid, or an array)."""
        self.columns = ["time"] + list(plan.record)
        self.every = max(1, int(every))
        n = len(times) - 1
        self.n = n
        rows = n // self.every + 1 + (1 if n % self.every else 0)
        self.data = np.zeros(rows, dtype=[(c, np.float64) for c in self.columns])
        self.flat = self.data.view(np.float64).reshape(rows, len(self.columns))
        ks = np.arange(0, n + 1, self.every)
        if ks[-1] != n:
            ks = np.append(ks, n)
        self.ks = ks
        self.flat[:, 0] = times.at(ks) if hasattr(times, "at") else times[ks]
        self.record_map = plan.record_map
        self.rows = 0          # rows filled

    def observe(self, k: int) -> None:
        if k % self.every and k != self.n:
            return
        row = self.flat[self.rows]
        for src, si, cols in self.record_map:
            row[cols] = src[si]
        self.rows += 1

    def force(self, k: int, time: float) -> None:
        """Record point k although it is not on the recording grid (a failure's last row)."""
        if self.rows and self.ks[self.rows - 1] == k:
            return
        if self.rows < len(self.flat):
            self.ks[self.rows] = k
            self.flat[self.rows, 0] = time
            self.observe_unconditionally()

    def observe_unconditionally(self) -> None:
        row = self.flat[self.rows]
        for src, si, cols in self.record_map:
            row[cols] = src[si]
        self.rows += 1

    def result_data(self) -> np.ndarray:
        """The rows filled (a view: a run cut short costs no copy)."""
        return self.data if self.rows == len(self.data) else self.data[:self.rows]


class FiniteCheck:
    """Stops the run when a real output the engine reads is NaN or infinite, naming the FMU,
    the variables and the time."""

    def __init__(self, plan: "Plan", times: Any, recorder: Recorder | None = None):
        self.real_bus = plan.real_bus
        self.units = plan.ordered_units
        self.times = times
        self.recorder = recorder

    def observe(self, k: int) -> None:
        bus = self.real_bus
        # NaN and inf survive the sum of squares (a false alarm above 1e154 finds nothing)
        if math.isfinite(bus.dot(bus)):
            return
        for unit in self.units:
            for buf in unit.fetch.values():
                if buf.array.dtype.kind != "f":
                    continue
                bad = [f"{nm} = {x!r}" for nm, x in zip(buf.names, buf.array.tolist())
                       if not math.isfinite(x)]
                if bad:
                    if self.recorder is not None:  # keep the offending row: it shows what went wrong
                        self.recorder.force(k, float(self.times[k]))
                    raise Failure(unit, "output check", "a non-finite value",
                                  float(self.times[k]), ", ".join(bad))


class ProgressBar:
    """A tqdm bar on stderr, updated once per chunk (about 200 updates per run)."""

    def __init__(self, n: int, desc: str, enabled: bool | None = None):
        if enabled is None:
            enabled = sys.stderr.isatty() and n >= 5000
        self.interval = max(1, n // 200)
        self.bar: Any = None
        self.done = 0
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=n, unit="step", desc=desc, leave=False, file=sys.stderr,
                            mininterval=0.25)

    def next_stop(self, k: int) -> int | None:
        """The next communication point at which the bar wants to be updated."""
        if self.bar is None:
            return None
        return (k // self.interval + 1) * self.interval

    def update(self, k: int) -> None:
        if self.bar is not None and k > self.done:
            self.bar.update(k - self.done)
            self.done = k

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
