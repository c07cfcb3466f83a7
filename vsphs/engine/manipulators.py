"""Manipulators: what changes values during a run. Timed events set an unconnected input or a
tunable parameter at the first communication point t_k >= t_event - 1e-9*h, before the FMUs
step from t_k."""

from __future__ import annotations

import math
from ctypes import c_size_t, c_uint
from dataclasses import dataclass
from typing import Mapping, Sequence

from .description import Event
from .fmu import WARNING, FmuUnit, status_failure

__all__ = ["TimedEvents", "event_step"]

_ONE = c_size_t(1)


def event_step(time: float, t0: float, h: float) -> int:
    """The index k of the first communication point t0 + k*h >= time - 1e-9*h."""
    threshold = time - 1e-9 * h
    k = max(0, math.ceil((time - t0) / h) - 2)
    while t0 + k * h < threshold:
        k += 1
    return k


@dataclass
class _Action:
    k: int
    unit: FmuUnit
    variable: str
    family: str
    args: tuple


class TimedEvents:
    """The scenario's timed events as raw set calls, sorted by communication point."""

    def __init__(self, events: Sequence[Event], units: Mapping[str, FmuUnit], t0: float,
                 h: float):
        actions = []
        for ev in events:
            fmu, name = ev.variable.split(".", 1)
            unit = units[fmu]
            var = unit.spec.variables[name]
            family, ctype = unit.family_of(name)
            vr = (c_uint * 1)(var.valueReference)
            val = (ctype * 1)(ev.value)
            args = (vr, _ONE, val, _ONE) if unit.version == 3 else (vr, _ONE, val)
            actions.append(_Action(event_step(ev.time, t0, h), unit, ev.variable, family, args))
        actions.sort(key=lambda a: a.k)
        self.actions = actions
        self.i = 0

    def next_stop(self, k: int) -> int | None:
        """The communication point of the next event after ``k`` (None: no more)."""
        for a in self.actions[self.i:]:
            if a.k > k:
                return a.k
        return None

    def apply(self, k: int, t: float) -> None:
        acts, n = self.actions, len(self.actions)
        while self.i < n and acts[self.i].k <= k:
            a = acts[self.i]
            # the unit's current setter: it may have been instantiated anew since
            st = a.unit.setter(a.family)(a.unit.c, *a.args)
            if st > WARNING:
                raise status_failure(a.unit, f"setting {a.variable} (event)", st, t)
            self.i += 1
