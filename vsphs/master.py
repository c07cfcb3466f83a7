"""The co-simulation master: fixed macro step, Gauss-Seidel or Jacobi coupling (SPEC 4).

FMUs are extracted once and instantiated once per :class:`System`; each :meth:`System.run`
resets them (fmi2Reset), sets the parameters, initializes and steps from start_time to
stop_time in ``n = round((stop - start)/h)`` steps at ``t_k = t0 + k*h``.

Coupling:

* Gauss-Seidel: the FMUs step one after another in ``scenario.order``; each one's inputs are set
  just before it steps, from the latest outputs.
* Jacobi: all inputs are set from the outputs at t_k, then every FMU steps.

Initialization: after fmi2EnterInitializationMode every connected input is set once from its
producer's initial output, then fmi2ExitInitializationMode; the outputs then make row 0.

Timed events are applied at the first t_k >= t_event - 1e-9*h, before stepping from t_k.

An FMI call that fails (fmpy raises FMICallException for status discard, error or fatal), or an
output that is not finite, stops the run with :class:`SimulationError`, which names the FMU,
the time, the status and the FMU's last log message, and carries the rows recorded so far.

The FMUs' log messages are captured per instance: each instance gets its own callback structure
whose ``componentEnvironment`` points to its :class:`LogBook`. fmpy's native formatting proxy
(needed because the FMI logger is variadic) forwards to one Python function per process, so
that function is a module-level constant without state; it finds the log book through the
pointer the FMU hands back.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import sys
import time as _time
from collections import deque
from ctypes import byref, c_double, c_int, c_void_p
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import fmpy
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2True,
                       fmi2ValueReference)

from .results import Result
from .scenario import COUPLINGS, FmuSpec, Scenario, ScenarioError, Value, controller_name, \
    parse_value_for

__all__ = ["LogBook", "SimulationError", "System", "simulate"]

_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


# ---------------------------------------------------------------------------------------------
# logging


class LogBook:
    """The most recent log messages of one FMU instance."""

    def __init__(self, instance: str, maxlen: int = 200, echo: bool = False):
        self.instance = instance
        self.messages: deque[tuple[int, str, str]] = deque(maxlen=maxlen)
        self.echo = echo

    def add(self, status: int, category: str, message: str) -> None:
        self.messages.append((status, category, message))
        if self.echo:
            print(f"[{self.instance}] [{_label(status)}] {message}", file=sys.stderr)

    def last(self, min_status: int = 0) -> str | None:
        """The last message with status >= min_status, else the last message, else None."""
        for status, _, message in reversed(self.messages):
            if status >= min_status:
                return message
        return self.messages[-1][2] if self.messages else None

    def clear(self) -> None:
        self.messages.clear()


def _label(status: int) -> str:
    return _STATUS[status] if 0 <= status < len(_STATUS) else f"status {status}"


def _route_log_message(env: int | None, instance: bytes | None, status: int,
                       category: bytes | None, message: bytes | None) -> None:
    text = message.decode("utf-8", "replace") if message else ""
    cat = category.decode("utf-8", "replace") if category else ""
    if env:
        book = ctypes.cast(c_void_p(env), ctypes.py_object).value
        if isinstance(book, LogBook):
            book.add(status, cat, text)
            return
    name = instance.decode("utf-8", "replace") if instance else "?"
    print(f"[{name}] [{_label(status)}] {text}", file=sys.stderr)


# One process-wide native callback (fmpy's proxy keeps a single target); it keeps no state.
_LOGGER = fmi2CallbackLoggerTYPE(_route_log_message)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


def log_callbacks(book: LogBook | None) -> fmi2CallbackFunctions:
    """Callbacks whose logger reaches ``book``. Installing them through fmpy's proxy also
    points the proxy's one target at our router again (other fmpy users may have moved it)."""
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER
    cb.allocateMemory = _ALLOCATE
    cb.freeMemory = _FREE
    cb.componentEnvironment = id(book) if book is not None else None
    try:
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(byref(cb))
    except Exception:  # no native proxy on this platform: messages arrive unformatted
        pass
    return cb


# ---------------------------------------------------------------------------------------------
# errors


class SimulationError(Exception):
    """An FMU failed during a run. ``result`` holds the rows recorded before the failure."""

    def __init__(self, fmu: str, time: float, status: str, function: str,
                 log_message: str | None, result: Result | None = None):
        self.fmu = fmu
        self.time = time
        self.status = status
        self.function = function
        self.log_message = log_message
        self.result = result
        msg = f"FMU '{fmu}': {function} returned {status} at t = {time:.9g} s"
        if log_message:
            msg += f": {log_message}"
        super().__init__(msg)


class _Failure(Exception):
    """Internal: a failure located in one unit, turned into SimulationError by run()."""

    def __init__(self, unit: "_Unit", function: str, status: str, time: float,
                 detail: str | None = None):
        self.unit, self.function, self.status = unit, function, status
        self.time, self.detail = time, detail


# ---------------------------------------------------------------------------------------------
# per-FMU plumbing

_CTYPE = {"Real": c_double, "Integer": c_int, "Boolean": c_int}


class _Buffer:
    """A fixed set of variables of one type with ctypes storage and a numpy view on it."""

    def __init__(self, type_: str, names: Sequence[str], vrs: Sequence[int]):
        self.type = type_
        self.names = list(names)
        self.index = {n: i for i, n in enumerate(self.names)}
        n = len(self.names)
        self.n = n
        self.vr = (fmi2ValueReference * max(n, 1))(*vrs)
        self.values = (_CTYPE[type_] * max(n, 1))()
        self.array = np.ctypeslib.as_array(self.values)[:n]


class _Unit:
    """One FMU instance: the fmpy slave, its log book and its precomputed buffers."""

    def __init__(self, spec: FmuSpec, unzipdir: str, logging_on: bool, echo_log: bool):
        self.name = spec.name
        self.spec = spec
        self.unzipdir = unzipdir
        self.logging_on = logging_on
        self.log = LogBook(spec.name, echo=echo_log)
        self.slave: FMU2Slave | None = None
        self.state = "none"       # none, instantiated, initialized, terminated, error, fatal
        self.used = False
        self.fetch: dict[str, _Buffer] = {}
        self.inputs: dict[str, _Buffer] = {}
        self.links: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self.get_calls: list[tuple[Callable, Any, int, Any]] = []
        self.set_calls: list[tuple[Callable, Any, int, Any]] = []
        self.record_map: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._callbacks = log_callbacks(self.log)

    # lifecycle
    def instantiate(self) -> None:
        """Load the binary and fmi2Instantiate; raises _Failure naming this unit."""
        md = self.spec.model
        try:
            self.slave = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                                   modelIdentifier=md.coSimulation.modelIdentifier,
                                   instanceName=self.name)
            self.slave.instantiate(visible=False, callbacks=self._callbacks,
                                   loggingOn=self.logging_on)
        except Exception as exc:  # fmpy raises plain Exception/OSError here
            self.slave = None
            raise _Failure(self, "fmi2Instantiate", "a failure", 0.0,
                           self.log.last(1) or str(exc)) from None
        self.state = "instantiated"
        self.used = False
        self._bind_calls()

    def free(self) -> None:
        if self.slave is None:
            return
        try:
            if self.state == "initialized":
                self.slave.terminate()
        except Exception:
            pass
        try:
            self.slave.freeInstance()
        except Exception:
            pass
        self.slave = None
        self.state = "none"

    # buffers
    def build_fetch(self, names: Sequence[str]) -> None:
        self.fetch = self._group(names)

    def build_inputs(self, names: Sequence[str]) -> None:
        self.inputs = self._group(names)

    def _group(self, names: Sequence[str]) -> dict[str, _Buffer]:
        out: dict[str, _Buffer] = {}
        for type_ in ("Real", "Integer", "Boolean"):
            sel = [n for n in names if self.spec.variables[n].type == type_]
            if sel:
                out[type_] = _Buffer(type_, sel, [self.spec.variables[n].valueReference
                                                  for n in sel])
        return out

    def _bind_calls(self) -> None:
        s = self.slave
        getters = {"Real": s.fmi2GetReal, "Integer": s.fmi2GetInteger, "Boolean": s.fmi2GetBoolean}
        setters = {"Real": s.fmi2SetReal, "Integer": s.fmi2SetInteger, "Boolean": s.fmi2SetBoolean}
        self.get_calls = [(getters[t], b.vr, b.n, b.values) for t, b in self.fetch.items()]
        self.set_calls = [(setters[t], b.vr, b.n, b.values) for t, b in self.inputs.items()]
        self.setters = setters

    # typed set by name (not in the step loop)
    def set_value(self, name: str, value: Value) -> None:
        var = self.spec.variables[name]
        vr = [var.valueReference]
        if var.type == "Real":
            self.slave.setReal(vr, [float(value)])
        elif var.type == "Integer":
            self.slave.setInteger(vr, [int(value)])
        else:
            self.slave.setBoolean(vr, [bool(value)])


@dataclass
class _EventAction:
    k: int
    unit: _Unit
    variable: str
    setter: Callable
    vr: Any
    value: Any


# ---------------------------------------------------------------------------------------------
# the system


class System:
    """The FMUs of a scenario, extracted and instantiated once, ready to run repeatedly.

    Use as a context manager so that instances are always freed::

        with System(scenario) as system:
            result = system.run()
            other = system.run(parameters={"plant.load_mass": 15.0})
    """

    def __init__(self, scenario: Scenario, *, logging_on: bool = False, echo_log: bool = False):
        self.scenario = scenario
        self._dirs: dict[Path, str] = {}
        self.units: dict[str, _Unit] = {}
        try:
            for spec in scenario.fmus.values():
                if spec.path not in self._dirs:
                    self._dirs[spec.path] = fmpy.extract(spec.path)
                unit = _Unit(spec, self._dirs[spec.path], logging_on, echo_log)
                self.units[spec.name] = unit
                unit.instantiate()
            self._plan()
        except _Failure as f:
            self.close()
            raise SimulationError(f.unit.name, scenario.start_time, f.status, f.function,
                                  f.detail) from None
        except BaseException:
            self.close()
            raise

    # --- context management
    def __enter__(self) -> "System":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        for unit in self.units.values():
            unit.free()
        self.units = {}
        for d in self._dirs.values():
            shutil.rmtree(d, ignore_errors=True)
        self._dirs = {}

    def __del__(self) -> None:  # last resort; close() is the way
        try:
            self.close()
        except Exception:
            pass

    # --- precomputation
    def _plan(self) -> None:
        sc = self.scenario
        fetch: dict[str, list[str]] = {n: [] for n in sc.fmus}
        inputs: dict[str, list[str]] = {n: [] for n in sc.fmus}
        for c in sc.connections:
            sv = c.src.split(".", 1)[1]
            dv = c.dst.split(".", 1)[1]
            if sv not in fetch[c.src_fmu]:
                fetch[c.src_fmu].append(sv)
            inputs[c.dst_fmu].append(dv)
        for q in sc.record:
            f, v = q.split(".", 1)
            if v not in fetch[f]:
                fetch[f].append(v)
        for name, unit in self.units.items():
            unit.build_fetch(fetch[name])
            unit.build_inputs(inputs[name])
            unit._bind_calls()
        for name, unit in self.units.items():
            unit.links = []
            by_src: dict[tuple[str, str], tuple[list[int], list[int]]] = {}
            for c in sc.connections:
                if c.dst_fmu != name:
                    continue
                sv = c.src.split(".", 1)[1]
                dv = c.dst.split(".", 1)[1]
                type_ = sc.fmus[name].variables[dv].type
                di, si = by_src.setdefault((c.src_fmu, type_), ([], []))
                di.append(unit.inputs[type_].index[dv])
                si.append(self.units[c.src_fmu].fetch[type_].index[sv])
            for (src_name, type_), (di, si) in by_src.items():
                unit.links.append((unit.inputs[type_].array, np.array(di, dtype=np.intp),
                                   self.units[src_name].fetch[type_].array,
                                   np.array(si, dtype=np.intp)))
        self.columns = ["time"] + list(sc.record)
        col = {c: i for i, c in enumerate(self.columns)}
        for name, unit in self.units.items():
            unit.record_map = []
            for type_, buf in unit.fetch.items():
                pairs = [(buf.index[v], col[f"{name}.{v}"]) for v in buf.names
                         if f"{name}.{v}" in col]
                if pairs:
                    unit.record_map.append((buf.array, np.array([p[0] for p in pairs], np.intp),
                                            np.array([p[1] for p in pairs], np.intp)))

    # --- running
    def run(self, *, parameters: Mapping[str, Any] | None = None, coupling: str | None = None,
            progress: bool | None = None, csv: str | Path | None = None,
            check_finite: bool = True) -> Result:
        """One run from start_time to stop_time.

        ``parameters`` ({"plant.load_mass": 12.0}) override the scenario's for this run only;
        ``coupling`` overrides the scenario's; ``progress`` None = a bar on long runs in a
        terminal; ``csv`` writes the result (also a partial one on failure); ``check_finite``
        stops the run when a Real variable read from an FMU is NaN or infinite.
        Raises SimulationError, whose ``result`` holds the rows recorded before the failure."""
        sc = self.scenario
        coupling = (coupling or sc.coupling).lower()
        if coupling not in COUPLINGS:
            raise ValueError(f"coupling must be one of {', '.join(COUPLINGS)}, not {coupling!r}")
        values = self._parameters(parameters or {})
        n, h, t0 = sc.n_steps, sc.step, sc.start_time
        data = np.zeros(n + 1, dtype=[(c, np.float64) for c in self.columns])
        flat = data.view(np.float64).reshape(n + 1, len(self.columns))
        flat[:, 0] = t0 + np.arange(n + 1, dtype=np.float64) * h
        mode = values.get("controller", {}).get("mode")
        result = Result(scenario=sc.name, data=data, description=sc.description,
                        controller=controller_name(int(mode)) if mode is not None else None,
                        coupling=coupling, step=h, start_time=t0, stop_time=sc.stop_time,
                        metric_window=sc.metrics.window, metric_error=sc.metrics.error,
                        metric_energy=sc.metrics.energy, paper_case=sc.metrics.paper_case,
                        parameters=values)
        wall = _time.perf_counter()
        self._rows = 0
        log_callbacks(None)  # reclaim fmpy's logger proxy for this run
        try:
            self._initialize(values)
            self._record(flat, 0, check_finite)
            self._rows = 1
            self._loop(flat, coupling == "jacobi", self._events(), progress, check_finite)
            for unit in self.units.values():
                self._call(unit, unit.slave.terminate)
                unit.state = "terminated"
        except _Failure as f:
            err = self._fail(f, data, result, wall)
            if csv is not None:
                err.result.write(csv)
            raise err from None
        result.wall_time = _time.perf_counter() - wall
        if csv is not None:
            result.write(csv)
        return result

    def _fail(self, f: _Failure, data: np.ndarray, result: Result, wall: float
              ) -> SimulationError:
        unit = f.unit
        if unit.state != "fatal":
            unit.state = "error"
        log = f.detail or unit.log.last(min_status=1)
        result.data = data[:self._rows].copy()
        result.completed = False
        result.wall_time = _time.perf_counter() - wall
        err = SimulationError(unit.name, f.time, f.status, f.function, log, result)
        result.error = str(err)
        return err

    def _parameters(self, overrides: Mapping[str, Any]) -> dict[str, dict[str, Value]]:
        """Every parameter's value for this run (scenario, then overrides, else the start
        value), plus the input start values the scenario sets."""
        sc = self.scenario
        explicit = {name: dict(spec.parameters) for name, spec in sc.fmus.items()}
        for qualified, value in overrides.items():
            if not isinstance(qualified, str) or "." not in qualified:
                raise ScenarioError(f"{sc.path}: run parameter {qualified!r}: expected"
                                    " \"fmu.variable\"")
            fmu, name = qualified.split(".", 1)
            spec = sc.fmus.get(fmu)
            var = spec.variables.get(name) if spec else None
            if var is None or var.causality not in ("parameter", "input"):
                raise ScenarioError(f"{sc.path}: run parameter {qualified}: expected a parameter"
                                    " or input of one of the scenario's FMUs")
            try:
                explicit[fmu][name] = parse_value_for(var, value)
            except ValueError as exc:
                raise ScenarioError(f"{sc.path}: run parameter {qualified}: {exc}") from None
        self._explicit = explicit
        values: dict[str, dict[str, Value]] = {}
        for name, spec in sc.fmus.items():
            full: dict[str, Value] = {}
            for var in spec.model.modelVariables:
                if var.causality == "parameter" and var.start is not None \
                        and var.type in ("Real", "Integer", "Boolean"):
                    full[var.name] = spec.start_value(var.name)
            full.update(explicit[name])
            values[name] = full
        return values

    def _call(self, unit: _Unit, fn: Callable, *args: Any) -> Any:
        """An FMI call outside the step loop (time = start time)."""
        try:
            return fn(*args)
        except FMICallException as exc:
            if exc.status >= 4:
                unit.state = "fatal"
            raise _Failure(unit, exc.function, _label(exc.status),
                           self.scenario.start_time) from None

    def _initialize(self, values: Mapping[str, Mapping[str, Value]]) -> None:
        sc = self.scenario
        for unit in self.units.values():
            unit.log.clear()
            if unit.state == "fatal" or unit.slave is None:
                unit.free()
                try:
                    unit.instantiate()
                except _Failure as f:
                    f.time = sc.start_time
                    raise
            elif unit.used:
                self._call(unit, unit.slave.reset)
                unit.state = "instantiated"
            unit.used = True
            self._call(unit, unit.slave.setupExperiment, None, sc.start_time, sc.stop_time)
            # only what the scenario sets: the others are at their start values already
            for name, value in self._explicit[unit.name].items():
                self._call(unit, unit.set_value, name, value)
        for unit in self.units.values():
            self._call(unit, unit.slave.enterInitializationMode)
            unit.state = "initialized"
        for unit in self.units.values():
            self._fetch(unit)
        for unit in self.units.values():
            self._push(unit)
        for unit in self.units.values():
            self._call(unit, unit.slave.exitInitializationMode)
        for unit in self.units.values():
            self._fetch(unit)

    def _fetch(self, unit: _Unit) -> None:
        c = unit.slave.component
        for fn, vr, nvr, vals in unit.get_calls:
            self._call(unit, fn, c, vr, nvr, vals)

    def _push(self, unit: _Unit) -> None:
        c = unit.slave.component
        for dst, di, src, si in unit.links:
            dst[di] = src[si]
        for fn, vr, nvr, vals in unit.set_calls:
            self._call(unit, fn, c, vr, nvr, vals)

    def _record(self, flat: np.ndarray, k: int, check_finite: bool) -> None:
        row = flat[k]
        for unit in self.units.values():
            for src, si, cols in unit.record_map:
                row[cols] = src[si]
        if check_finite and not math.isfinite(row.sum()):
            self._rows = k + 1  # keep the offending row: it shows what went wrong
            for name in self.scenario.order:
                unit = self.units[name]
                buf = unit.fetch.get("Real")
                bad = [f"{nm} = {x!r}" for nm, x in zip(buf.names, buf.array.tolist())
                       if not math.isfinite(x)] if buf is not None else []
                if bad:
                    raise _Failure(unit, "output check", "a non-finite value",
                                   float(flat[k, 0]), ", ".join(bad))

    def _events(self) -> list[_EventAction]:
        sc = self.scenario
        h, t0 = sc.step, sc.start_time
        actions = []
        for ev in sc.events:
            fmu, name = ev.variable.split(".", 1)
            unit = self.units[fmu]
            var = unit.spec.variables[name]
            threshold = ev.time - 1e-9 * h
            k = max(0, math.ceil((ev.time - t0) / h) - 2)
            while t0 + k * h < threshold:
                k += 1
            vr = (fmi2ValueReference * 1)(var.valueReference)
            val = (_CTYPE[var.type] * 1)(ev.value)
            actions.append(_EventAction(k, unit, ev.variable, unit.setters[var.type], vr, val))
        actions.sort(key=lambda a: a.k)
        return actions

    def _progress(self, n: int, progress: bool | None):
        if progress is None:
            progress = sys.stderr.isatty() and n >= 5000
        if not progress:
            return None
        from tqdm import tqdm
        return tqdm(total=n, unit="step", desc=self.scenario.name, leave=False, file=sys.stderr,
                    mininterval=0.25)

    def _loop(self, flat: np.ndarray, jacobi: bool, events: list[_EventAction],
              progress: bool | None, check_finite: bool) -> None:
        sc = self.scenario
        n, h, t0 = sc.n_steps, sc.step, sc.start_time
        order = [self.units[name] for name in sc.order]
        plan = [(u, u.slave.component, u.slave.fmi2DoStep, u.links, u.set_calls, u.get_calls)
                for u in order]
        bar = self._progress(n, progress)
        chunk = max(1, n // 200)
        ev_i, n_ev = 0, len(events)
        unit, fn_name, t = order[0], "", t0
        try:
            for k in range(n):
                t = t0 + k * h
                while ev_i < n_ev and events[ev_i].k <= k:
                    a = events[ev_i]
                    unit, fn_name = a.unit, f"setting {a.variable} (event)"
                    a.setter(unit.slave.component, a.vr, 1, a.value)
                    ev_i += 1
                fn_name = ""
                if jacobi:
                    # every FMU steps on the outputs of t_k
                    for unit, c, _, links, set_calls, _ in plan:
                        for dst, di, src, si in links:
                            dst[di] = src[si]
                        for fn, vr, nvr, vals in set_calls:
                            fn(c, vr, nvr, vals)
                    for unit, c, do_step, _, _, _ in plan:
                        do_step(c, t, h, fmi2True)
                    for unit, c, _, _, _, get_calls in plan:
                        for fn, vr, nvr, vals in get_calls:
                            fn(c, vr, nvr, vals)
                else:
                    # each FMU steps on the latest outputs, in order
                    for unit, c, do_step, links, set_calls, get_calls in plan:
                        for dst, di, src, si in links:
                            dst[di] = src[si]
                        for fn, vr, nvr, vals in set_calls:
                            fn(c, vr, nvr, vals)
                        do_step(c, t, h, fmi2True)
                        for fn, vr, nvr, vals in get_calls:
                            fn(c, vr, nvr, vals)
                self._record(flat, k + 1, check_finite)
                self._rows = k + 2
                if bar is not None and (k + 1) % chunk == 0:
                    bar.update(chunk)
        except FMICallException as exc:
            if exc.status >= 4:
                unit.state = "fatal"
            raise _Failure(unit, fn_name or exc.function, _label(exc.status), t) from None
        finally:
            if bar is not None:
                bar.close()


def simulate(scenario: Scenario, **run_options: Any) -> Result:
    """Run a scenario once (System + run + close)."""
    with System(scenario) as system:
        return system.run(**run_options)
