"""Co-simulation algorithms: how the FMUs advance from one communication point to the next.

Both step every FMU over ``[t_k, t_{k+1}]`` with ``fmi2DoStep(t_k, t_{k+1} - t_k)`` (FMI 3.0:
fmi3DoStep), on the communication points of :func:`vsphs.engine.execution.communication_points`.

* :class:`GaussSeidel`: the FMUs step one after another in the system's order; each one's
  inputs are set just before it steps, from the latest outputs.
* :class:`Jacobi`: all inputs are set from the outputs at t_k, then every FMU steps (what
  fixed-step engines such as OSP libcosim do).

A unit with ``substeps = m`` > 1 makes m equal steps inside the macro step, its inputs held.

``initialize()`` does what both share: start values in the phase FMI allows them (see
:meth:`Algorithm.initialize`) and the propagation of initial values through the connections.
``step(k)`` advances from t_k to t_{k+1}. A status above Warning raises
:class:`vsphs.engine.fmu.Failure`; a doStep that returns Discard too, with status "discard",
which the execution turns into a clean stop.
"""

from __future__ import annotations

from ctypes import c_double
from typing import Any, Mapping, Sequence

import numpy as np

from .description import Value, settable_phase
from .fmu import WARNING, Failure, FmuUnit, status_failure

__all__ = ["Algorithm", "GaussSeidel", "Jacobi", "ALGORITHMS", "MAX_INITIAL_PASSES"]

#: the propagation of initial values stops after this many passes (each pass: read every
#: connected output, set every connected input) even if values still change
MAX_INITIAL_PASSES = 10


class Algorithm:
    name = "?"

    def __init__(self, units: Sequence[FmuUnit], times: Any):
        """``times``: the communication points, t_k = times[k] (an execution's Grid, or an
        array)."""
        self.units = list(units)           # in stepping order
        self.times = times
        self.times_list = times
        self.t0 = float(times[0])
        self.plan = [(u, u.c, u.do_step, u.step_tail, u.links, u.set_calls, u.get_calls,
                      u.substeps) for u in self.units]
        self.initial_passes = 0

    # --- initialization
    def initialize(self, values: Mapping[str, Mapping[str, Value]], start: float,
                   stop: float) -> None:
        """Experiment setup, start values and initialization of every unit.

        ``values`` are the start values to apply per unit (what the system sets; the others
        stay at the FMU's start values). Parameters (and other variables FMI lets be set in
        the Instantiated state) are set before initialization, inputs in Initialization Mode.
        Then initial values propagate through the connections: every connected output is read
        and every connected input set, until no connected value changes (at most
        MAX_INITIAL_PASSES passes); then initialization ends and the outputs make row 0."""
        # the units may have been instantiated anew since __init__: bind to their current calls
        self.plan = [(u, u.c, u.do_step, u.step_tail, u.links, u.set_calls, u.get_calls,
                      u.substeps) for u in self.units]
        later: dict[str, list[tuple[str, Value]]] = {}
        for unit in self.units_by_definition:
            unit.setup(start, stop)
            for name, value in values.get(unit.name, {}).items():
                phase = settable_phase(unit.spec.variables[name])
                if phase == "initialization":
                    later.setdefault(unit.name, []).append((name, value))
                else:
                    unit.set_value(name, value, time=start)
        for unit in self.units_by_definition:
            unit.enter_initialization()
        for unit in self.units_by_definition:
            for name, value in later.get(unit.name, ()):
                unit.set_value(name, value, time=start)
        self._propagate(start)
        for unit in self.units_by_definition:
            unit.exit_initialization()
        for unit in self.units_by_definition:
            self._fetch(unit, start)

    @property
    def units_by_definition(self) -> list[FmuUnit]:
        return getattr(self, "_by_definition", self.units)

    def _propagate(self, time: float) -> None:
        units = self.units_by_definition
        previous: list[np.ndarray] | None = None
        for p in range(MAX_INITIAL_PASSES):
            for unit in units:
                self._fetch(unit, time)
            current = [src[si].copy() for u in units for _, src, si in u.links]
            if previous is not None and all(np.array_equal(a, b)
                                            for a, b in zip(previous, current)):
                break
            for unit in units:
                self._push(unit, time)
            previous = current
        self.initial_passes = p + 1

    def _fetch(self, unit: FmuUnit, time: float) -> None:
        for fn, name, args in unit.get_calls:
            if (st := fn(unit.c, *args)) > WARNING:
                raise status_failure(unit, name, st, time)

    def _push(self, unit: FmuUnit, time: float) -> None:
        for dst, src, si in unit.links:
            dst[:] = src[si]
        for fn, name, args in unit.set_calls:
            if (st := fn(unit.c, *args)) > WARNING:
                raise status_failure(unit, name, st, time)

    # --- stepping
    def step(self, k: int) -> None:
        raise NotImplementedError

    def _substeps(self, unit: FmuUnit, c: Any, do_step: Any, tail: tuple, m: int, t: float,
                  t1: float) -> None:
        for j in range(m):
            a = t + (t1 - t) * j / m
            b = t1 if j == m - 1 else t + (t1 - t) * (j + 1) / m
            if (st := do_step(c, c_double(a), c_double(b - a), *tail)) > WARNING:
                raise _step_failure(unit, st, a)


def _step_failure(unit: FmuUnit, status: int, t: float) -> Failure:
    f = status_failure(unit, "fmi3DoStep" if unit.version == 3 else "fmi2DoStep", status, t)
    return f


class GaussSeidel(Algorithm):
    """Each FMU steps on the latest outputs, in order."""

    name = "gauss-seidel"

    def step(self, k: int) -> None:
        times = self.times_list
        t = times[k]
        ct, ch = c_double(t), c_double(times[k + 1] - t)
        for unit, c, do_step, tail, links, set_calls, get_calls, m in self.plan:
            for dst, src, si in links:
                dst[:] = src[si]
            for fn, name, args in set_calls:
                if (st := fn(c, *args)) > WARNING:
                    raise status_failure(unit, name, st, t)
            if m == 1:
                if (st := do_step(c, ct, ch, *tail)) > WARNING:
                    raise _step_failure(unit, st, t)
            else:
                self._substeps(unit, c, do_step, tail, m, t, times[k + 1])
            for fn, name, args in get_calls:
                if (st := fn(c, *args)) > WARNING:
                    raise status_failure(unit, name, st, t)


class Jacobi(Algorithm):
    """Every FMU steps on the outputs of t_k."""

    name = "jacobi"

    def step(self, k: int) -> None:
        times = self.times_list
        t = times[k]
        ct, ch = c_double(t), c_double(times[k + 1] - t)
        plan = self.plan
        for unit, c, _, _, links, set_calls, _, _ in plan:
            for dst, src, si in links:
                dst[:] = src[si]
            for fn, name, args in set_calls:
                if (st := fn(c, *args)) > WARNING:
                    raise status_failure(unit, name, st, t)
        for unit, c, do_step, tail, _, _, _, m in plan:
            if m == 1:
                if (st := do_step(c, ct, ch, *tail)) > WARNING:
                    raise _step_failure(unit, st, t)
            else:
                self._substeps(unit, c, do_step, tail, m, t, times[k + 1])
        for unit, c, _, _, _, _, get_calls, _ in plan:
            for fn, name, args in get_calls:
                if (st := fn(c, *args)) > WARNING:
                    raise status_failure(unit, name, st, t)


ALGORITHMS: dict[str, type[Algorithm]] = {"gauss-seidel": GaussSeidel, "jacobi": Jacobi}
