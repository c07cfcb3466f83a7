"""The FMU unit: one FMU instance (FMI 2.0 or 3.0 co-simulation) loaded through fmpy.

Two call paths over the same instance:

* fast: the FMU's own fmi2/fmi3 functions as ctypes function objects without fmpy's checking
  wrapper, called with preallocated ctypes arguments; the caller checks the returned status
  (anything above Warning stops the run, as fmpy would);
* traced (``trace`` = a callable taking one line): every FMI call, lifecycle and step loop
  alike, is reported with its arguments and status (fmpy's ``fmiCallLogger`` for the lifecycle
  calls, a wrapper around the raw functions for the step loop). It is slower and meant for
  ``--fmi-log``.

The outputs the engine reads are slices of one ctypes array per ctype (the "bus"), each unit's
getter writing into its own slice; inputs have their own arrays, filled from the bus by numpy
fancy indexing (``links``).

Log messages are captured per instance in a :class:`LogBook`. FMI 2.0's logger is variadic:
fmpy's native formatting proxy forwards to one Python function per process, so that function is
a module-level constant without state that finds the log book through the
``componentEnvironment`` pointer the FMU hands back. FMI 3.0's logger is not variadic and gets a
callback per instance.
"""

from __future__ import annotations

import ctypes
import re
import sys
from collections import deque
from ctypes import byref, c_bool, c_double, c_int, c_size_t, c_void_p, sizeof
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from .description import FmuSpec, Value, kind_of

__all__ = ["FmuUnit", "LogBook", "Failure", "STATUS", "log_callbacks", "status_label"]

STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
WARNING, DISCARD = 1, 2
#: level names (CLI --log-level, message statuses) -> the lowest FMI status they include
LEVELS = {"debug": 0, "ok": 0, "info": 0, "warning": 1, "discard": 2, "error": 3, "fatal": 4,
          "pending": 5, "none": 99}


def status_label(status: int) -> str:
    return STATUS[status] if 0 <= status < len(STATUS) else f"status {status}"


# ---------------------------------------------------------------------------------------------
# logging

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


class LogBook:
    """The log messages of one FMU instance: the most recent ones in order, and a count per
    message kind (status, category and the message with its numbers blanked out), so that a
    warning repeated at every step is reported once with its count."""

    def __init__(self, instance: str, maxlen: int = 200, echo: bool = False):
        self.instance = instance
        self.messages: deque[tuple[int, str, str]] = deque(maxlen=maxlen)
        self.echo = echo
        self.kinds: dict[tuple[int, str, str], list[Any]] = {}   # -> [count, first message]

    def add(self, status: int, category: str, message: str) -> None:
        self.messages.append((status, category, message))
        key = (status, category, _NUMBER.sub("#", message))
        entry = self.kinds.get(key)
        if entry is None:
            self.kinds[key] = [1, message]
        else:
            entry[0] += 1
        if self.echo:
            print(f"[{self.instance}] [{status_label(status)}] {message}", file=sys.stderr)

    def last(self, min_status: int = 0) -> str | None:
        """The last message with status >= min_status, else the last message, else None."""
        for status, _, message in reversed(self.messages):
            if status >= min_status:
                return message
        return self.messages[-1][2] if self.messages else None

    def summary(self, min_status: int = WARNING) -> list[dict[str, Any]]:
        """One entry per message kind at or above ``min_status``: instance, status, category,
        the first message of that kind and how many there were."""
        return [{"fmu": self.instance, "status": status_label(st), "category": cat,
                 "message": first, "count": count}
                for (st, cat, _), (count, first) in self.kinds.items() if st >= min_status]

    def clear(self) -> None:
        self.messages.clear()
        self.kinds.clear()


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
    print(f"[{name}] [{status_label(status)}] {text}", file=sys.stderr)


# One process-wide native callback (fmpy's proxy keeps a single target); it keeps no state.
_LOGGER = fmi2CallbackLoggerTYPE(_route_log_message)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


def log_callbacks(book: LogBook | None) -> fmi2CallbackFunctions:
    """FMI 2.0 callbacks whose logger reaches ``book``. Installing them through fmpy's proxy
    also points the proxy's one target at our router again (other fmpy users may move it)."""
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
# failures


class Failure(Exception):
    """A failure located in one unit (the execution turns it into SimulationError)."""

    def __init__(self, unit: "FmuUnit", function: str, status: str, time: float,
                 detail: str | None = None):
        super().__init__(f"{unit.name}: {function} {status} at {time}")
        self.unit, self.function, self.status = unit, function, status
        self.time, self.detail = time, detail


def status_failure(unit: "FmuUnit", function: str, status: int, time: float) -> Failure:
    """The failure of an FMI call that returned ``status`` > Warning (checked by the caller)."""
    if status >= 4:
        unit.state = "fatal"
    return Failure(unit, function, status_label(status), time)


# ---------------------------------------------------------------------------------------------
# buffers

_FMI2_TYPES = {"Real": ("Real", c_double), "Integer": ("Integer", c_int),
               "Enumeration": ("Integer", c_int), "Boolean": ("Boolean", c_int)}
_FMI3_TYPES = {"Float64": ("Float64", c_double), "Float32": ("Float32", ctypes.c_float),
               "Int8": ("Int8", ctypes.c_int8), "UInt8": ("UInt8", ctypes.c_uint8),
               "Int16": ("Int16", ctypes.c_int16), "UInt16": ("UInt16", ctypes.c_uint16),
               "Int32": ("Int32", ctypes.c_int32), "UInt32": ("UInt32", ctypes.c_uint32),
               "Int64": ("Int64", ctypes.c_int64), "UInt64": ("UInt64", ctypes.c_uint64),
               "Enumeration": ("Int64", ctypes.c_int64), "Boolean": ("Boolean", c_bool)}


def bus_ctype(fmi_version: int, var_type: str) -> type:
    return (_FMI3_TYPES if fmi_version == 3 else _FMI2_TYPES)[var_type][1]


class Buffer:
    """Variables of one FMI function family (Real, Int32, ...) with ctypes storage and a numpy
    view; the storage is its own array, or ``n`` elements of ``bus`` from ``offset`` on."""

    def __init__(self, family: str, ctype: type, names: Sequence[str], vrs: Sequence[int],
                 bus: Any = None, offset: int = 0):
        self.family = family
        self.ctype = ctype
        self.names = list(names)
        self.index = {n: i for i, n in enumerate(self.names)}
        n = len(self.names)
        self.n = n
        self.offset = offset
        self.vr = (ctypes.c_uint * max(n, 1))(*vrs)
        self.nvr = c_size_t(n)
        if bus is None:
            self.values = (ctype * max(n, 1))()
        else:
            self.values = (ctype * n).from_buffer(bus, offset * sizeof(ctype))
        self.array = np.ctypeslib.as_array(self.values)[:n]


def _raw(dll: Any, name: str) -> Callable[..., int]:
    """The FMU's own ``name`` as a fresh ctypes function object that returns the status as an
    int and converts no arguments (so they must be ctypes objects of the right types)."""
    fn = dll[name]
    fn.argtypes = None
    fn.restype = c_int
    return fn


def _traced(fn: Callable[..., int], name: str, unit: "FmuUnit",
            trace: Callable[[str], None]) -> Callable[..., int]:
    def call(*args: Any) -> int:
        status = fn(*args)
        trace(f"[{unit.name}] {name}({_show_args(args[1:])}) -> {status_label(status).upper()}")
        return status
    return call


def _show_args(args: Sequence[Any]) -> str:
    out = []
    for a in args:
        if isinstance(a, (c_double, c_bool, c_int, c_size_t)):
            out.append(repr(a.value))
        elif isinstance(a, ctypes.Array):
            out.append("[" + ", ".join(repr(x) for x in a[:8]) + (", ..." if len(a) > 8 else "")
                       + "]")
        else:
            out.append(type(a).__name__)
    return ", ".join(out)


# ---------------------------------------------------------------------------------------------
# the unit

_LAST_SUCCESSFUL_TIME = 2   # fmi2StatusKind fmi2LastSuccessfulTime
_TERMINATED = 3             # fmi2StatusKind fmi2Terminated


class FmuUnit:
    """One FMU instance: the fmpy slave, its log book, its buffers and its raw calls.

    After :meth:`bind` (which the execution calls once the buffers are planned):

    * ``get_calls``/``set_calls``: tuples (raw function, its name, args); the status of a call
      is ``fn(unit.c, *args)``;
    * ``do_step(unit.c, t, h, *unit.step_tail)``: the raw fmi2DoStep / fmi3DoStep;
    * ``links``: (input array, bus array, positions): ``inputs[:] = bus[positions]``.
    """

    def __init__(self, spec: FmuSpec, unzipdir: str, *, logging_on: bool = False,
                 echo_log: bool = False, trace: Callable[[str], None] | None = None):
        self.name = spec.name
        self.spec = spec
        self.version = spec.fmi_version
        self.unzipdir = unzipdir
        self.logging_on = logging_on
        self.trace = trace
        self.log = LogBook(spec.name, echo=echo_log)
        self.slave: Any = None
        self.state = "none"       # none, instantiated, initialized, terminated, error, fatal
        self.used = False
        self.substeps = max(1, int(spec.substeps))
        self.fetch: dict[str, Buffer] = {}
        self.inputs: dict[str, Buffer] = {}
        self.links: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.get_calls: list[tuple[Callable, str, tuple]] = []
        self.set_calls: list[tuple[Callable, str, tuple]] = []
        self.c = c_void_p()
        self._fmi2_callbacks = log_callbacks(self.log) if self.version == 2 else None
        self._fmi3_logger = None
        # FMI 3.0 doStep's output arguments
        self._event = c_bool()
        self._terminate = c_bool()
        self._early = c_bool()
        self._last_time = c_double()
        #: fmi3DoStep's output variables, in its argument order (the kernel writes them too)
        self.step_outputs = (self._event, self._terminate, self._early, self._last_time)

    # --- lifecycle
    def instantiate(self) -> None:
        """Load the binary and instantiate; raises Failure naming this unit."""
        md = self.spec.model
        fn = "fmi3InstantiateCoSimulation" if self.version == 3 else "fmi2Instantiate"
        logger = self._fmi_call_logger()
        try:
            if self.version == 3:
                from fmpy.fmi3 import FMU3Slave
                self.slave = FMU3Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                                       modelIdentifier=md.coSimulation.modelIdentifier,
                                       instanceName=self.name, fmiCallLogger=logger)
                book = self.log

                def log_message(env: Any, status: int, category: bytes | None,
                                message: bytes | None) -> None:
                    book.add(status, category.decode("utf-8", "replace") if category else "",
                             message.decode("utf-8", "replace") if message else "")
                self._fmi3_logger = log_message
                self.slave.instantiate(visible=False, loggingOn=self.logging_on,
                                       logMessage=log_message)
            else:
                self.slave = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                                       modelIdentifier=md.coSimulation.modelIdentifier,
                                       instanceName=self.name, fmiCallLogger=logger)
                self.slave.instantiate(visible=False, callbacks=self._fmi2_callbacks,
                                       loggingOn=self.logging_on)
        except Exception as exc:  # fmpy raises plain Exception/OSError here
            self.slave = None
            raise Failure(self, fn, "a failure", 0.0, self.log.last(1) or str(exc)) from None
        self.state = "instantiated"
        self.used = False
        self.bind()

    def _fmi_call_logger(self) -> Callable[[str], None] | None:
        if self.trace is None:
            return None
        trace, name = self.trace, self.name
        return lambda message: trace(f"[{name}] {message}")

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

    def call(self, fn: Callable, *args: Any, time: float = 0.0) -> Any:
        """A checked call outside the step loop through fmpy's wrapper."""
        try:
            return fn(*args)
        except FMICallException as exc:
            if exc.status >= 4:
                self.state = "fatal"
            raise Failure(self, exc.function, status_label(exc.status), time) from None

    def reset(self, time: float) -> None:
        self.call(self.slave.reset, time=time)
        self.state = "instantiated"

    def setup(self, start: float, stop: float) -> None:
        """FMI 2.0's fmi2SetupExperiment (FMI 3.0 has it in enter_initialization)."""
        self._start, self._stop = start, stop
        if self.version == 2:
            self.call(self.slave.setupExperiment, None, start, stop, time=start)

    def enter_initialization(self) -> None:
        s = self.slave
        if self.version == 3:
            self.call(s.enterInitializationMode, None, self._start, self._stop, time=self._start)
        else:
            self.call(s.enterInitializationMode, time=self._start)
        self.state = "initialized"

    def exit_initialization(self) -> None:
        self.call(self.slave.exitInitializationMode, time=self._start)

    def terminate(self, time: float) -> None:
        self.call(self.slave.terminate, time=time)
        self.state = "terminated"

    def set_value(self, name: str, value: Value, time: float = 0.0) -> None:
        """Set one variable by name through fmpy's checked wrapper."""
        var = self.spec.variables[name]
        vr = [var.valueReference]
        s = self.slave
        kind = kind_of(var)
        if self.version == 3:
            family = _FMI3_TYPES[var.type][0]
            conv = float if kind == "real" else bool if kind == "boolean" else int
            self.call(getattr(s, f"set{family}"), vr, [conv(value)], time=time)
        elif kind == "real":
            self.call(s.setReal, vr, [float(value)], time=time)
        elif kind == "integer":
            self.call(s.setInteger, vr, [int(value)], time=time)
        else:
            self.call(s.setBoolean, vr, [bool(value)], time=time)

    def last_successful_time(self, step_end: float, fallback: float) -> float:
        """After a discarded step: the time the FMU got to. FMI 3.0: doStep's
        lastSuccessfulTime. FMI 2.0: fmi2GetRealStatus(fmi2LastSuccessfulTime); an FMU that
        cannot tell but reports fmi2Terminated = true (fmi2GetBooleanStatus; the
        Reference-FMUs end a simulation that way) completed the step: ``step_end``. Else
        ``fallback`` (the step's start)."""
        if self.version == 3:
            return float(self._last_time.value)
        value = c_double()
        try:
            fn = _raw(self.slave.dll, "fmi2GetRealStatus")
            if fn(self.c, c_int(_LAST_SUCCESSFUL_TIME), byref(value)) <= WARNING:
                return float(value.value)
        except Exception:
            pass
        flag = c_int()
        try:
            fn = _raw(self.slave.dll, "fmi2GetBooleanStatus")
            if fn(self.c, c_int(_TERMINATED), byref(flag)) <= WARNING and flag.value:
                return step_end
        except Exception:
            pass
        return fallback

    @property
    def terminate_requested(self) -> bool:
        return self.version == 3 and bool(self._terminate.value)

    # --- buffers
    def by_family(self, names: Sequence[str]) -> list[tuple[str, type, list[str]]]:
        table = _FMI3_TYPES if self.version == 3 else _FMI2_TYPES
        groups: dict[str, tuple[type, list[str]]] = {}
        for n in names:
            family, ctype = table[self.spec.variables[n].type]
            groups.setdefault(family, (ctype, []))[1].append(n)
        return [(f, ct, sel) for f, (ct, sel) in groups.items()]

    def build_fetch(self, names: Sequence[str], buses: Mapping[type, Any],
                    offsets: dict[type, int]) -> None:
        """Buffers of the outputs to read, as slices of the per-ctype ``buses`` from
        ``offsets`` on (advanced past them)."""
        self.fetch = {}
        for family, ctype, sel in self.by_family(names):
            self.fetch[family] = Buffer(family, ctype, sel, self._vrs(sel), buses[ctype],
                                        offsets[ctype])
            offsets[ctype] += len(sel)

    def build_inputs(self, names: Sequence[str]) -> None:
        self.inputs = {f: Buffer(f, ct, sel, self._vrs(sel))
                       for f, ct, sel in self.by_family(names)}

    def buffer_of(self, variable: str) -> Buffer:
        for buf in self.fetch.values():
            if variable in buf.index:
                return buf
        raise KeyError(variable)

    def _vrs(self, names: Sequence[str]) -> list[int]:
        return [self.spec.variables[n].valueReference for n in names]

    def bind(self) -> None:
        """(Re)bind the raw calls to the current instance and buffers."""
        s = self.slave
        if s is None:
            return
        self.c = c_void_p(s.component)
        prefix = "fmi3" if self.version == 3 else "fmi2"

        def raw(name: str) -> Callable[..., int]:
            fn = _raw(s.dll, name)
            return _traced(fn, name, self, self.trace) if self.trace else fn

        def args(b: Buffer) -> tuple:
            return (b.vr, b.nvr, b.values, b.nvr) if self.version == 3 else (b.vr, b.nvr, b.values)

        self.do_step = raw(f"{prefix}DoStep")
        if self.version == 3:
            self.step_tail = (c_bool(True), byref(self._event), byref(self._terminate),
                              byref(self._early), byref(self._last_time))
        else:
            self.step_tail = (c_int(1),)
        self.get_calls = [(raw(f"{prefix}Get{f}"), f"{prefix}Get{f}", args(b))
                          for f, b in self.fetch.items()]
        self.set_calls = [(raw(f"{prefix}Set{f}"), f"{prefix}Set{f}", args(b))
                          for f, b in self.inputs.items()]
        self._setters: dict[str, Callable[..., int]] = {}
        self._raw = raw

    def setter(self, family: str) -> Callable[..., int]:
        prefix = "fmi3" if self.version == 3 else "fmi2"
        fn = self._setters.get(family)
        if fn is None:
            fn = self._setters[family] = self._raw(f"{prefix}Set{family}")
        return fn

    def family_of(self, variable: str) -> tuple[str, type]:
        table = _FMI3_TYPES if self.version == 3 else _FMI2_TYPES
        return table[self.spec.variables[variable].type]
