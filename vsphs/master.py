"""The co-simulation master: fixed macro step, Gauss-Seidel or Jacobi coupling (SPEC 4).

FMUs are extracted once and instantiated once per :class:`System`; each :meth:`System.run`
resets them (fmi2Reset), sets the parameters, initializes and steps from start_time to
stop_time in ``n = round((stop - start)/h)`` steps between the communication points of
:func:`communication_points` (``t_k`` = the double nearest to ``t0 + k*h``), each
``fmi2DoStep(t_k, t_{k+1} - t_k)`` ending exactly where the next one starts.

Coupling:

* Gauss-Seidel: the FMUs step one after another in ``scenario.order``; each one's inputs are set
  just before it steps, from the latest outputs.
* Jacobi: all inputs are set from the outputs at t_k, then every FMU steps.

Initialization: after fmi2EnterInitializationMode every connected input is set once from its
producer's initial output, then fmi2ExitInitializationMode; the outputs then make row 0.

Timed events are applied at the first t_k >= t_event - 1e-9*h, before stepping from t_k.

An FMI call that fails (status discard, error or fatal: fmpy raises FMICallException, and the
step loop checks the statuses of its own calls alike), or an output that is not finite, stops
the run with :class:`SimulationError`, which names the FMU, the time, the status and the FMU's
last log message, and carries the rows recorded so far.

The steps run in chunks that end at events, progress updates and the end of the run. By
default a chunk runs in the compiled stepping kernel (kernel/stepper.c through vsphs/kernel.py),
which calls each FMU's fmi2 functions through the pointers of the library fmpy loaded; the
Python step loop (``kernel=False``, or VSPHS_KERNEL=off) is its reference implementation, doing
the same calls in the same order: both give the same bits (tests/test_kernel.py). The Python
loop calls each FMU's fmi2 functions directly (ctypes function objects of the loaded library,
without fmpy's checking wrapper) with preallocated ctypes arguments. Both check the returned
status themselves (anything above fmi2Warning stops the run, as fmpy would). The outputs that
the master reads live in one array per type (the "bus"), each FMU's getter writing into its own
slice of it; inputs are gathered from the bus and a result row is filled from it.
`bench/run_all.py` measures what this costs per macro step.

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
from ctypes import byref, c_double, c_int, c_size_t, c_void_p, sizeof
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

from .kernel import KernelDisabled, KernelError, KernelFmu, KernelPort, Stepper, function_addresses, \
    load_library
from .results import Result
from .scenario import COUPLINGS, FmuSpec, Scenario, ScenarioError, Value, controller_name, \
    parse_value_for

__all__ = ["LogBook", "SimulationError", "System", "communication_points", "simulate"]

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


def _status_failure(unit: "_Unit", function: str, status: int, time: float) -> _Failure:
    """The failure of an fmi2 call that returned ``status`` > fmi2Warning (checked by us)."""
    if status >= 4:
        unit.state = "fatal"
    return _Failure(unit, function, _label(status), time)


# ---------------------------------------------------------------------------------------------
# per-FMU plumbing

_CTYPE = {"Real": c_double, "Integer": c_int, "Boolean": c_int}
_FMI2_WARNING = 1
_ONE = c_size_t(1)
_TRUE = c_int(fmi2True)


class _Buffer:
    """A fixed set of variables of one type with ctypes storage and a numpy view on it; the
    storage is its own array, or ``n`` elements of ``bus`` from element ``offset`` on."""

    def __init__(self, type_: str, names: Sequence[str], vrs: Sequence[int],
                 bus: Any = None, offset: int = 0):
        self.type = type_
        self.names = list(names)
        self.index = {n: i for i, n in enumerate(self.names)}
        n = len(self.names)
        self.n = n
        self.offset = offset
        self.vr = (fmi2ValueReference * max(n, 1))(*vrs)
        self.nvr = c_size_t(n)
        ctype = _CTYPE[type_]
        if bus is None:
            self.values = (ctype * max(n, 1))()
        else:
            self.values = (ctype * n).from_buffer(bus, offset * sizeof(ctype))
        self.array = np.ctypeslib.as_array(self.values)[:n]


def _raw_function(slave: FMU2Slave, name: str) -> Callable[..., int]:
    """The FMU's own ``name`` as a fresh ctypes function object that returns the fmi2Status as
    an int and converts no arguments (so they must be ctypes objects of the right types)."""
    fn = slave.dll[name]
    fn.argtypes = None
    fn.restype = c_int
    return fn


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
        # per input type: inputs[...] = bus[positions of their sources]
        self.links: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.link_sources: dict[str, np.ndarray] = {}   # the same positions per input type
        # (raw fmi2 function, its name, vr array, nvr, values): status = fn(c, vr, nvr, values)
        self.get_calls: list[tuple[Callable, str, Any, Any, Any]] = []
        self.set_calls: list[tuple[Callable, str, Any, Any, Any]] = []
        self.c = c_void_p()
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
    def build_fetch(self, names: Sequence[str], buses: Mapping[str, Any],
                    offsets: dict[str, int]) -> None:
        """Buffers of the outputs to read, as slices of the per-type ``buses`` from
        ``offsets`` on (advanced past them)."""
        self.fetch = {}
        for type_, sel in self._by_type(names):
            self.fetch[type_] = _Buffer(type_, sel, self._vrs(sel), buses[type_], offsets[type_])
            offsets[type_] += len(sel)

    def build_inputs(self, names: Sequence[str]) -> None:
        self.inputs = {t: _Buffer(t, sel, self._vrs(sel)) for t, sel in self._by_type(names)}

    def _by_type(self, names: Sequence[str]) -> list[tuple[str, list[str]]]:
        out = []
        for type_ in ("Real", "Integer", "Boolean"):
            sel = [n for n in names if self.spec.variables[n].type == type_]
            if sel:
                out.append((type_, sel))
        return out

    def _vrs(self, names: Sequence[str]) -> list[int]:
        return [self.spec.variables[n].valueReference for n in names]

    def _bind_calls(self) -> None:
        s = self.slave
        self.c = c_void_p(s.component)
        raw = {name: _raw_function(s, name) for name in (
            "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2SetReal", "fmi2SetInteger",
            "fmi2SetBoolean", "fmi2DoStep")}
        self.do_step = raw["fmi2DoStep"]
        self.get_calls = [(raw[f"fmi2Get{t}"], f"fmi2Get{t}", b.vr, b.nvr, b.values)
                          for t, b in self.fetch.items()]
        self.set_calls = [(raw[f"fmi2Set{t}"], f"fmi2Set{t}", b.vr, b.nvr, b.values)
                          for t, b in self.inputs.items()]
        self.setters = {t: raw[f"fmi2Set{t}"] for t in ("Real", "Integer", "Boolean")}
        self.addresses = function_addresses(s.dll)

    def kernel_fmu(self) -> KernelFmu:
        """This instance as the compiled kernel sees it (its buffers, not copies)."""
        return KernelFmu(
            self.name, self.c.value, self.addresses,
            inputs={t: KernelPort(b.vr, b.values, b.n, self.link_sources[t])
                    for t, b in self.inputs.items()},
            outputs={t: KernelPort(b.vr, b.values, b.n) for t, b in self.fetch.items()})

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
    type: str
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

    def __init__(self, scenario: Scenario, *, logging_on: bool = False, echo_log: bool = False,
                 kernel: bool | None = None):
        """``kernel``: step with the compiled kernel (vsphs/kernel.py); None = when it is
        built (else the Python loop, with a warning), True = required (KernelError if it is
        missing), False = never (the Python reference loop)."""
        self.scenario = scenario
        self.kernel_library = None
        if kernel or kernel is None:
            try:
                self.kernel_library = load_library()
            except KernelError as exc:
                if kernel:
                    raise
                if not isinstance(exc, KernelDisabled):
                    import warnings
                    warnings.warn(f"{exc}; stepping in Python instead", RuntimeWarning,
                                  stacklevel=2)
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
        # one bus per type holds every output the master reads, FMU after FMU
        sizes = {t: 0 for t in _CTYPE}
        for name, unit in self.units.items():
            for type_, sel in unit._by_type(fetch[name]):
                sizes[type_] += len(sel)
        self.buses = {t: (_CTYPE[t] * max(n, 1))() for t, n in sizes.items()}
        self.bus_arrays = {t: np.ctypeslib.as_array(b)[:sizes[t]] for t, b in self.buses.items()}
        offsets = {t: 0 for t in _CTYPE}
        for name, unit in self.units.items():
            unit.build_fetch(fetch[name], self.buses, offsets)
            unit.build_inputs(inputs[name])
            unit._bind_calls()

        def bus_position(qualified: str) -> tuple[str, int]:
            fmu, var = qualified.split(".", 1)
            buf = self.units[fmu].fetch[sc.fmus[fmu].variables[var].type]
            return buf.type, buf.offset + buf.index[var]

        sources = {c.dst: c.src for c in sc.connections}
        for name, unit in self.units.items():
            unit.links = []
            unit.link_sources = {}
            for type_, buf in unit.inputs.items():
                pos = [bus_position(sources[f"{name}.{v}"])[1] for v in buf.names]
                unit.links.append((buf.array, self.bus_arrays[type_], np.array(pos, np.intp)))
                unit.link_sources[type_] = unit.links[-1][2]
        self.columns = ["time"] + list(sc.record)
        recorded: dict[str, tuple[list[int], list[int]]] = {}
        for col, q in enumerate(sc.record, start=1):
            type_, pos = bus_position(q)
            recorded.setdefault(type_, ([], []))[0].append(pos)
            recorded[type_][1].append(col)
        self.recorded = recorded
        self.bus_sizes = sizes
        self.record_map = [(self.bus_arrays[t], np.array(pos, np.intp), np.array(cols, np.intp))
                           for t, (pos, cols) in recorded.items()]
        self.real_bus = self.bus_arrays["Real"]

    # --- running
    def run(self, *, parameters: Mapping[str, Any] | None = None, coupling: str | None = None,
            progress: bool | None = None, csv: str | Path | None = None,
            check_finite: bool = True, kernel: bool | None = None) -> Result:
        """One run from start_time to stop_time.

        ``parameters`` ({"plant.load_mass": 12.0}) override the scenario's for this run only;
        ``coupling`` overrides the scenario's; ``progress`` None = a bar on long runs in a
        terminal; ``csv`` writes the result (also a partial one on failure); ``check_finite``
        stops the run when a Real variable read from an FMU is NaN or infinite; ``kernel``
        None = the System's choice, False = the Python loop for this run, True = the compiled
        kernel (KernelError when the System has none).
        Raises SimulationError, whose ``result`` holds the rows recorded before the failure."""
        sc = self.scenario
        if kernel and self.kernel_library is None:
            raise KernelError("this System steps in Python: the compiled kernel was not loaded")
        use_kernel = self.kernel_library is not None and kernel is not False
        coupling = (coupling or sc.coupling).lower()
        if coupling not in COUPLINGS:
            raise ValueError(f"coupling must be one of {', '.join(COUPLINGS)}, not {coupling!r}")
        values = self._parameters(parameters or {})
        n, h, t0 = sc.n_steps, sc.step, sc.start_time
        data = np.zeros(n + 1, dtype=[(c, np.float64) for c in self.columns])
        flat = data.view(np.float64).reshape(n + 1, len(self.columns))
        flat[:, 0] = communication_points(t0, h, n)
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
            self._loop(flat, coupling == "jacobi", self._events(), progress, check_finite,
                       use_kernel)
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

    def _check(self, unit: _Unit, function: str, status: int, time: float) -> None:
        if status > _FMI2_WARNING:
            raise _status_failure(unit, function, status, time)

    def _fetch(self, unit: _Unit) -> None:
        for fn, name, vr, nvr, vals in unit.get_calls:
            self._check(unit, name, fn(unit.c, vr, nvr, vals), self.scenario.start_time)

    def _push(self, unit: _Unit) -> None:
        for dst, src, si in unit.links:
            dst[:] = src[si]
        for fn, name, vr, nvr, vals in unit.set_calls:
            self._check(unit, name, fn(unit.c, vr, nvr, vals), self.scenario.start_time)

    def _record(self, flat: np.ndarray, k: int, check_finite: bool) -> None:
        row = flat[k]
        for src, si, cols in self.record_map:
            row[cols] = src[si]
        # NaN and inf survive the sum of squares (a false alarm above 1e154 finds nothing)
        if check_finite and not math.isfinite(self.real_bus.dot(self.real_bus)):
            self._non_finite(flat, k)

    def _non_finite(self, flat: np.ndarray, k: int) -> None:
        """Raise the failure of the first FMU (in stepping order) with a non-finite Real on
        the bus after row k was recorded; return if there is none."""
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
            actions.append(_EventAction(k, unit, ev.variable, var.type, vr, val))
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
              progress: bool | None, check_finite: bool, use_kernel: bool) -> None:
        """Steps 0 .. n-1 in chunks that end at events, progress updates and the end; each
        chunk runs in the compiled kernel or, without it, in :meth:`_python_steps`."""
        sc = self.scenario
        n = sc.n_steps
        order = [self.units[name] for name in sc.order]
        bar = self._progress(n, progress)
        chunk = max(1, n // 200) if bar is not None else n
        ev_i, n_ev = 0, len(events)
        times_arr = np.ascontiguousarray(flat[:, 0])   # communication_points(t0, h, n)
        times = times_arr.tolist()
        stepper = self._stepper(order, jacobi, check_finite) if use_kernel else None
        plan = [(u, u.c, u.do_step, u.links, u.set_calls, u.get_calls) for u in order]
        k = 0
        try:
            while k < n:
                while ev_i < n_ev and events[ev_i].k <= k:
                    a = events[ev_i]
                    st = a.unit.setters[a.type](a.unit.c, a.vr, _ONE, a.value)
                    if st > _FMI2_WARNING:
                        raise _status_failure(a.unit, f"setting {a.variable} (event)", st,
                                              times[k])
                    ev_i += 1
                end = min(n, (k // chunk + 1) * chunk)
                if ev_i < n_ev:
                    end = min(end, events[ev_i].k)
                if stepper is not None:
                    self._kernel_steps(stepper, order, flat, times_arr, k, end)
                else:
                    self._python_steps(plan, flat, times, k, end, jacobi, check_finite)
                if bar is not None:
                    bar.update(end - k)
                k = end
        finally:
            if bar is not None:
                bar.close()

    def _stepper(self, order: list[_Unit], jacobi: bool, check_finite: bool) -> Stepper:
        return Stepper([u.kernel_fmu() for u in order], self.buses, self.bus_sizes,
                       len(self.columns), self.recorded, jacobi=jacobi,
                       check_finite=check_finite, library=self.kernel_library)

    def _kernel_steps(self, stepper: Stepper, order: list[_Unit], flat: np.ndarray,
                      times: np.ndarray, k0: int, k1: int) -> None:
        out = stepper.run(times, flat, k0, k1)
        k = k0 + out.steps_done
        self._rows = k + 1
        if out.ok:
            return
        if out.function == "output check":
            self._non_finite(flat, k + 1)
            raise AssertionError("the kernel found a non-finite output that Python did not")
        raise _status_failure(order[out.fmu], out.function, out.status, float(times[k]))

    def _python_steps(self, plan: list, flat: np.ndarray, times: list[float], k0: int, k1: int,
                      jacobi: bool, check_finite: bool) -> None:
        """The reference implementation of the kernel's steps k0 .. k1-1."""
        for k in range(k0, k1):
            t = times[k]
            ct, ch = c_double(t), c_double(times[k + 1] - t)
            if jacobi:
                # every FMU steps on the outputs of t_k
                for unit, c, _, links, set_calls, _ in plan:
                    for dst, src, si in links:
                        dst[:] = src[si]
                    for fn, name, vr, nvr, vals in set_calls:
                        if (st := fn(c, vr, nvr, vals)) > _FMI2_WARNING:
                            raise _status_failure(unit, name, st, t)
                for unit, c, do_step, _, _, _ in plan:
                    if (st := do_step(c, ct, ch, _TRUE)) > _FMI2_WARNING:
                        raise _status_failure(unit, "fmi2DoStep", st, t)
                for unit, c, _, _, _, get_calls in plan:
                    for fn, name, vr, nvr, vals in get_calls:
                        if (st := fn(c, vr, nvr, vals)) > _FMI2_WARNING:
                            raise _status_failure(unit, name, st, t)
            else:
                # each FMU steps on the latest outputs, in order
                for unit, c, do_step, links, set_calls, get_calls in plan:
                    for dst, src, si in links:
                        dst[:] = src[si]
                    for fn, name, vr, nvr, vals in set_calls:
                        if (st := fn(c, vr, nvr, vals)) > _FMI2_WARNING:
                            raise _status_failure(unit, name, st, t)
                    if (st := do_step(c, ct, ch, _TRUE)) > _FMI2_WARNING:
                        raise _status_failure(unit, "fmi2DoStep", st, t)
                    for fn, name, vr, nvr, vals in get_calls:
                        if (st := fn(c, vr, nvr, vals)) > _FMI2_WARNING:
                            raise _status_failure(unit, name, st, t)
            self._record(flat, k + 1, check_finite)
            self._rows = k + 2


def communication_points(t0: float, h: float, n: int) -> np.ndarray:
    """t_0 .. t_n: the doubles nearest to the exact times ``t0 + k*h``.

    When t0 and h are whole numbers of nanoseconds (1e-3 s is), t_k = (t0_ns + k*h_ns)/1e9,
    one correctly rounded division of exact integers: the grid OSP libcosim steps on (its
    times are integer nanoseconds), so that the same FMUs give bit-identical results in both.
    Otherwise t_k = t0 + k*h. Either way the master steps ``fmi2DoStep(t_k, t_{k+1} - t_k)``,
    whose end is exactly the next communication point; ``t_k + h`` with a constant h would
    drift from ``t0 + (k+1)*h`` by an ulp, which the closed loop amplifies (SPEC 4)."""
    t0_ns, h_ns = round(t0 * 1e9), round(h * 1e9)
    whole = (h_ns > 0 and abs(h_ns - h * 1e9) <= 1e-3 and abs(t0_ns - t0 * 1e9) <= 1e-3
             and abs(t0_ns) + n * h_ns < 2**53)
    if whole:
        return (t0_ns + np.arange(n + 1, dtype=np.int64) * h_ns) / 1e9
    return t0 + np.arange(n + 1, dtype=np.float64) * h


def simulate(scenario: Scenario, **run_options: Any) -> Result:
    """Run a scenario once (System + run + close)."""
    with System(scenario) as system:
        return system.run(**run_options)
