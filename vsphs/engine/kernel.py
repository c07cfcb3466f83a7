"""Python binding of the compiled stepping kernel (kernel/stepper.c, built by CMake beside the
FMUs as ``vsphs_stepper.so``; ``.dll`` on Windows, ``.dylib`` on macOS).

The kernel runs a chunk of macro steps in one call: for each step the copy of connected values
from the bus, fmi2Set*/fmi3Set*, fmi2DoStep/fmi3DoStep (with the unit's substeps),
fmi2Get*/fmi3Get* into the bus (Gauss-Seidel or Jacobi), the non-finite check, the result row
and FMI 3.0's request to terminate, through the FMUs' own function pointers (taken from the
libraries fmpy loaded). FMI 2.0 and 3.0 FMUs mix freely; the families are Real, Integer and
Boolean (FMI 3.0: Float64, Int32, Boolean; a system with another FMI 3.0 type connected or
recorded steps in Python). It is generic: FMUs, value references, connections and recorded
columns are arrays that the engine prepares; it knows nothing of the models.

The engine keeps everything else: instantiation, initialization, events, progress and the error
report (the kernel returns which FMU, which function, which status and the time; the engine
adds the FMU's last log message, which reached its log book through the usual callback while
the kernel ran). The Python step loop stays as the reference implementation and the traced path.

Where the library is looked for, first found wins: ``$VSPHS_KERNEL`` (a file), the FMU folder
``$VSPHS_FMU_DIR``, the package folder (a wheel installs it there), ``<checkout>/build``.
``VSPHS_KERNEL=off`` turns the kernel off for every run of the process and its workers (the
benchmark's "before" figures; a way around a suspected kernel fault).
"""

from __future__ import annotations

import ctypes
import os
import sys
from ctypes import POINTER, Structure, c_double, c_int32, c_int64, c_size_t, c_void_p, sizeof
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import VsphsError

__all__ = ["ABI_VERSION", "FMI3_FUNCTIONS", "FUNCTIONS", "KernelDisabled", "KernelError", "KernelFmu",
           "KernelPort", "KernelRecord", "LIBRARY_NAME", "Outcome", "Stepper", "disabled",
           "find_library", "function_addresses", "function_names", "load_library"]

ABI_VERSION = 4
FAMILIES = ("Real", "Integer", "Boolean")
#: the same three families in FMI 3.0, slot for slot
FMI3_FAMILIES = ("Float64", "Int32", "Boolean")
NON_FINITE = 8
BAD_ARGUMENTS = 9
TERMINATED = 10
# element types of ports and buses (stepper.h: VK_DOUBLE, VK_INT32, VK_BOOL8)
_ELEMENT = {c_double: 0, ctypes.c_int: 1, ctypes.c_bool: 2}
# vk_outcome.function -> the fmi2 function (or check) that failed; FMI3_FUNCTIONS for FMI 3.0
FUNCTIONS = {1: "fmi2SetReal", 2: "fmi2SetInteger", 3: "fmi2SetBoolean", 4: "fmi2DoStep",
             5: "fmi2GetReal", 6: "fmi2GetInteger", 7: "fmi2GetBoolean",
             NON_FINITE: "output check", BAD_ARGUMENTS: "kernel arguments"}
FMI3_FUNCTIONS = {1: "fmi3SetFloat64", 2: "fmi3SetInt32", 3: "fmi3SetBoolean", 4: "fmi3DoStep",
                  5: "fmi3GetFloat64", 6: "fmi3GetInt32", 7: "fmi3GetBoolean",
                  NON_FINITE: "output check", BAD_ARGUMENTS: "kernel arguments",
                  TERMINATED: "fmi3DoStep"}
_SUFFIX = {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")
LIBRARY_NAME = "vsphs_stepper" + _SUFFIX


class KernelError(VsphsError, RuntimeError):
    """The kernel library is missing, stale (another ABI) or was handed inconsistent arrays."""


class KernelDisabled(KernelError):
    """VSPHS_KERNEL=off."""


def disabled() -> bool:
    return os.environ.get("VSPHS_KERNEL", "").strip().lower() in ("off", "0", "no", "python")


class _Port(Structure):
    _fields_ = [("n", c_size_t), ("vr", c_void_p), ("values", c_void_p), ("type", c_int32),
                ("bus_type", c_int32), ("bus", c_void_p), ("bus_size", c_size_t),
                ("source", c_void_p)]


class _Fmu(Structure):
    _fields_ = [("component", c_void_p), ("fmi_version", c_int32), ("do_step", c_void_p),
                ("set", c_void_p * 3), ("get", c_void_p * 3),
                ("substeps", c_int64), ("inputs", _Port * 3), ("outputs", _Port * 3),
                ("event_handling_needed", c_void_p), ("terminate_simulation", c_void_p),
                ("early_return", c_void_p), ("last_successful_time", c_void_p)]


class _Record(Structure):
    _fields_ = [("type", c_int32), ("bus", c_void_p), ("bus_size", c_size_t), ("n", c_size_t),
                ("position", c_void_p), ("column", c_void_p)]


class _System(Structure):
    _fields_ = [("n_fmus", c_size_t), ("fmus", c_void_p), ("jacobi", c_int32),
                ("check_finite", c_int32), ("real_bus", c_void_p), ("real_bus_size", c_size_t),
                ("n_records", c_size_t), ("records", c_void_p), ("n_columns", c_size_t),
                ("n_rows", c_size_t), ("n_steps", c_int64), ("record_every", c_int64),
                ("n_sources", c_size_t), ("source_position", c_void_p),
                ("source_values", c_void_p), ("source_bus", c_void_p)]


class _Outcome(Structure):
    _fields_ = [("steps_done", c_int64), ("rows_done", c_int64), ("function", c_int32),
                ("fmu", c_int32), ("status", c_int32), ("index", c_int32), ("time", c_double)]


_LAYOUT = (_System, _Fmu, _Port, _Record, _Outcome)


def find_library() -> Path | None:
    """The kernel library's path (see the module docstring for the search order), or None."""
    here = Path(__file__).resolve().parent
    package = here.parent if here.name == "engine" else here
    candidates: list[Path] = []
    if os.environ.get("VSPHS_KERNEL") and not disabled():
        candidates.append(Path(os.environ["VSPHS_KERNEL"]))
    if os.environ.get("VSPHS_FMU_DIR"):
        candidates.append(Path(os.environ["VSPHS_FMU_DIR"]) / LIBRARY_NAME)
    candidates += [package / LIBRARY_NAME, package.parent / "build" / LIBRARY_NAME]
    return next((p for p in candidates if p.is_file()), None)


def load_library(path: str | Path | None = None) -> ctypes.CDLL:
    """Load the kernel and check that its ABI and structure layout are the binding's.
    Raises KernelError saying what is missing and how to build it."""
    if path is None and disabled():
        raise KernelDisabled("the stepping kernel is off (VSPHS_KERNEL="
                             f"{os.environ.get('VSPHS_KERNEL')})")
    path = Path(path) if path is not None else find_library()
    if path is None:
        raise KernelError(f"the stepping kernel {LIBRARY_NAME} was not found ($VSPHS_KERNEL,"
                          " $VSPHS_FMU_DIR, the vsphs package folder, <checkout>/build): build"
                          " it with `make fmus`")
    try:
        lib = ctypes.CDLL(str(path))     # CDLL: the GIL is released while a chunk runs
    except OSError as exc:
        raise KernelError(f"{path}: cannot load the stepping kernel: {exc}") from None
    try:
        lib.vk_abi_version.restype = c_int32
        lib.vk_abi_version.argtypes = []
        lib.vk_sizeof.restype = c_size_t
        lib.vk_sizeof.argtypes = [c_int32]
        lib.vk_step_chunk.restype = c_int32
        lib.vk_step_chunk.argtypes = [POINTER(_System), c_void_p, c_void_p, c_int64, c_int64,
                                      c_int64, POINTER(_Outcome)]
    except AttributeError as exc:
        raise KernelError(f"{path}: not the vsphs stepping kernel ({exc})") from None
    version = lib.vk_abi_version()
    if version != ABI_VERSION:
        raise KernelError(f"{path}: kernel ABI version {version}, expected {ABI_VERSION}:"
                          " rebuild it with `make fmus`")
    for i, struct in enumerate(_LAYOUT):
        if lib.vk_sizeof(i) != sizeof(struct):
            raise KernelError(f"{path}: sizeof({struct.__name__}) is {lib.vk_sizeof(i)} in C,"
                              f" {sizeof(struct)} in the binding: rebuild it with `make fmus`")
    return lib


def function_names(fmi_version: int = 2) -> tuple[str, ...]:
    """The functions the kernel calls: doStep, then Set and Get of each family."""
    prefix, families = ("fmi3", FMI3_FAMILIES) if fmi_version == 3 else ("fmi2", FAMILIES)
    return ((f"{prefix}DoStep",) + tuple(f"{prefix}Set{t}" for t in families)
            + tuple(f"{prefix}Get{t}" for t in families))


def function_addresses(dll: Any, fmi_version: int = 2) -> dict[str, int]:
    """The addresses of the fmi2 (or fmi3) functions the kernel calls, from a loaded FMU
    library (the ctypes.CDLL fmpy opened: ``FMU2Slave.dll``, ``FMU3Slave.dll``)."""
    out = {}
    for name in function_names(fmi_version):
        try:
            out[name] = ctypes.cast(dll[name], c_void_p).value
        except AttributeError:
            raise KernelError(f"{getattr(dll, '_name', dll)}: no {name} exported") from None
    return out


@dataclass
class KernelPort:
    """The variables of one family that an FMU sets or gets in each step: ``vr`` a ctypes array
    of fmi2ValueReference, ``values`` a ctypes array of the family's type (an input buffer, or
    the FMU's slice of a bus for outputs). Inputs: ``bus`` (a ctypes array) and ``source``, the
    position on it of each value's producer."""
    vr: Any
    values: Any
    n: int
    bus: Any = None
    source: Sequence[int] | None = None


@dataclass
class KernelFmu:
    """One FMU instance for the kernel: its fmi2Component (fmi3Instance), the addresses of its
    doStep and Set*/Get* functions (``functions``: name -> address, :func:`function_names`),
    its substeps and its ports per family ("Real", "Integer", "Boolean"; FMI 3.0 "Float64",
    "Int32", "Boolean"). FMI 3.0: ``step_outputs``, the four ctypes variables fmi3DoStep writes
    (eventHandlingNeeded, terminateSimulation, earlyReturn: c_bool; lastSuccessfulTime:
    c_double), which the caller reads after a chunk."""
    name: str
    component: int
    functions: dict[str, int]
    substeps: int = 1
    inputs: dict[str, KernelPort] = field(default_factory=dict)
    outputs: dict[str, KernelPort] = field(default_factory=dict)
    fmi_version: int = 2
    step_outputs: tuple[Any, Any, Any, Any] | None = None


@dataclass
class KernelRecord:
    """Recorded columns read from one bus (a ctypes array of c_double, or of c_int):
    ``row[columns[j]] = bus[positions[j]]``."""
    bus: Any
    positions: Sequence[int]
    columns: Sequence[int]


@dataclass
class Outcome:
    """What one chunk did: ``steps_done`` steps and ``rows_done`` rows; on failure
    ``function`` (an fmi2 function name or "output check"), the index ``fmu`` into the stepping
    order, ``status`` (fmi2Status), ``time`` (the start of the failing step or substep; for the
    output check the point that went non-finite) and for the output check the first non-finite
    position ``index`` on the Real bus. ``terminated``: an FMI 3.0 FMU (``fmu``) asked to
    terminate in the step starting at ``time`` (``function`` fmi3DoStep, the step completed
    and counted in ``steps_done``)."""
    steps_done: int
    rows_done: int
    function: str | None
    fmu: int
    status: int
    index: int
    time: float
    terminated: bool = False

    @property
    def ok(self) -> bool:
        return self.function is None


def _length(array: Any) -> int:
    return len(array) if array is not None else 0


class Stepper:
    """The kernel set up for one run: FMUs in stepping order, the Real bus of the finite check,
    the recorded columns, the result's shape and its recording grid (every ``record_every``-th
    communication point and the last, ``n_steps``)."""

    def __init__(self, fmus: Sequence[KernelFmu], real_bus: Any, records: Sequence[KernelRecord],
                 *, n_columns: int, n_rows: int, n_steps: int, record_every: int = 1,
                 jacobi: bool, check_finite: bool, real_bus_size: int | None = None,
                 library: ctypes.CDLL | None = None,
                 source_positions: Sequence[int] = ()):
        self.lib = library or load_library()
        self.versions = [f.fmi_version for f in fmus]
        self.n_columns, self.n_rows, self.n_steps = n_columns, n_rows, n_steps
        self._keep: list[Any] = []            # every array the structures point into
        self._fmus = (_Fmu * max(len(fmus), 1))()
        for i, f in enumerate(fmus):
            c = self._fmus[i]
            c.component = f.component
            if f.fmi_version not in (2, 3):
                raise KernelError(f"FMU '{f.name}': FMI {f.fmi_version}: 2 or 3 expected")
            c.fmi_version = f.fmi_version
            names = function_names(f.fmi_version)
            try:
                c.do_step = f.functions[names[0]]
                c.set[:] = [f.functions[n] for n in names[1:4]]
                c.get[:] = [f.functions[n] for n in names[4:7]]
            except KeyError as exc:
                raise KernelError(f"FMU '{f.name}': no address of {exc.args[0]}") from None
            if int(f.substeps) < 1:
                raise KernelError(f"FMU '{f.name}': substeps must be >= 1, not {f.substeps}")
            c.substeps = int(f.substeps)
            families = FMI3_FAMILIES if f.fmi_version == 3 else FAMILIES
            for family in set(f.inputs) | set(f.outputs):
                if family not in families:
                    raise KernelError(f"FMU '{f.name}': the kernel has no {family} family"
                                      f" (FMI {f.fmi_version}.0: {', '.join(families)})")
            if f.fmi_version == 3:
                outs = f.step_outputs
                if outs is None or [type(o) for o in outs] != [ctypes.c_bool] * 3 + [c_double]:
                    raise KernelError(f"FMU '{f.name}': FMI 3.0 needs fmi3DoStep's output"
                                      " variables (3 x c_bool, c_double)")
                (c.event_handling_needed, c.terminate_simulation, c.early_return,
                 c.last_successful_time) = (ctypes.addressof(o) for o in outs)
                self._keep += list(outs)
            for j, family in enumerate(families):
                if family in f.inputs:
                    self._port(c.inputs[j], f.inputs[family], family, f.name, True)
                if family in f.outputs:
                    self._port(c.outputs[j], f.outputs[family], family, f.name, False)
        self._records = (_Record * max(len(records), 1))()
        for g, r in enumerate(records):
            c = self._records[g]
            if r.bus._type_ not in _ELEMENT:
                raise KernelError(f"a recorded bus of {r.bus._type_.__name__}: c_double,"
                                  " c_int or c_bool expected")
            if len(r.positions) != len(r.columns):
                raise KernelError(f"recorded columns: {len(r.positions)} bus positions for"
                                  f" {len(r.columns)} columns")
            if any(not 0 <= p < len(r.bus) for p in r.positions) or \
                    any(not 0 < col < n_columns for col in r.columns):
                raise KernelError("recorded columns out of range")
            c.type = _ELEMENT[r.bus._type_]
            c.bus = ctypes.addressof(r.bus)
            c.bus_size = len(r.bus)
            c.n = len(r.positions)
            c.position = self._array(r.positions)
            c.column = self._array(r.columns)
            self._keep.append(r.bus)
        s = self._system = _System()
        s.n_fmus = len(fmus)
        s.fmus = ctypes.addressof(self._fmus)
        s.jacobi = int(bool(jacobi))
        s.check_finite = int(bool(check_finite))
        s.real_bus = ctypes.addressof(real_bus)
        s.real_bus_size = len(real_bus) if real_bus_size is None else real_bus_size
        if not 0 <= s.real_bus_size <= len(real_bus):
            raise KernelError("real_bus_size beyond the Real bus")
        self._keep.append(real_bus)
        s.n_records = len(records)
        s.records = ctypes.addressof(self._records)
        s.n_columns, s.n_rows, s.n_steps = n_columns, n_rows, n_steps
        s.record_every = max(1, int(record_every))
        # input signals: written onto the Real bus before each step (values given per chunk)
        self.n_sources = len(source_positions)
        if any(not 0 <= p < s.real_bus_size for p in source_positions):
            raise KernelError("input signal positions beyond the Real bus")
        s.n_sources = self.n_sources
        s.source_position = self._array(source_positions)
        s.source_bus = ctypes.addressof(real_bus) if self.n_sources else None
        self._outcome = _Outcome()
        self._ref_system = ctypes.byref(self._system)
        self._ref_outcome = ctypes.byref(self._outcome)

    def _array(self, values: Sequence[int]) -> int | None:
        a = np.ascontiguousarray(np.asarray(values, dtype=np.uintp))
        self._keep.append(a)
        return a.ctypes.data if len(a) else None

    def _port(self, c: _Port, port: KernelPort, family: str, fmu: str, is_input: bool) -> None:
        if port.n == 0:
            return
        if _length(port.vr) < port.n or _length(port.values) < port.n:
            raise KernelError(f"FMU '{fmu}': {family} port shorter than its {port.n} variables")
        want = {"Real": c_double, "Float64": c_double, "Integer": ctypes.c_int,
                "Int32": ctypes.c_int}.get(family, ctypes.c_bool if family == "Boolean"
                                           and port.values._type_ is ctypes.c_bool
                                           else ctypes.c_int)
        if port.values._type_ is not want:
            raise KernelError(f"FMU '{fmu}': {family} values of {port.values._type_.__name__}")
        c.n = port.n
        c.vr = ctypes.addressof(port.vr)
        c.values = ctypes.addressof(port.values)
        c.type = _ELEMENT[want]
        self._keep += [port.vr, port.values]
        if is_input:
            src = port.source if port.source is not None else ()
            # a Boolean input may come from the other Boolean representation (c_int, c_bool)
            buses = (ctypes.c_int, ctypes.c_bool) if family == "Boolean" else (want,)
            if port.bus is None or port.bus._type_ not in buses:
                raise KernelError(f"FMU '{fmu}': {family} inputs need a bus of"
                                  f" {' or '.join(b.__name__ for b in buses)}")
            c.bus_type = _ELEMENT[port.bus._type_]
            if len(src) != port.n or any(not 0 <= p < len(port.bus) for p in src):
                raise KernelError(f"FMU '{fmu}': {family} inputs need {port.n} bus positions"
                                  f" below {len(port.bus)}")
            c.bus = ctypes.addressof(port.bus)
            c.bus_size = len(port.bus)
            c.source = self._array(src)
            self._keep.append(port.bus)

    def run(self, times: np.ndarray, rows: np.ndarray, k_begin: int, k_end: int,
            row_begin: int, sources: np.ndarray | None = None) -> Outcome:
        """Steps k_begin .. k_end - 1 (from t_k to t_{k+1}); ``times`` holds the chunk's
        communication points t_{k_begin} .. t_{k_end} (times[0] is t_{k_begin}); the rows of
        the grid points among k_begin + 1 .. k_end are written into ``rows`` from
        ``row_begin`` on (C-contiguous float64, n_rows x n_columns). The arrays must stay
        alive and unmoved during the call (they are the caller's). ``sources``: the input
        signals' values for the chunk, (k_end - k_begin) x n_sources C-contiguous float64."""
        if not (0 <= k_begin <= k_end <= self.n_steps and len(times) > k_end - k_begin):
            raise KernelError(f"steps {k_begin}..{k_end} outside the run's {self.n_steps}"
                              f" steps, or fewer than {k_end - k_begin + 1} times given"
                              f" ({len(times)})")
        if rows.dtype != np.float64 or rows.shape != (self.n_rows, self.n_columns) \
                or not rows.flags.c_contiguous or times.dtype != np.float64 \
                or not times.flags.c_contiguous:
            raise KernelError(f"rows must be C-contiguous float64 ({self.n_rows},"
                              f" {self.n_columns}), times float64")
        if self.n_sources:
            if sources is None or sources.dtype != np.float64 or not sources.flags.c_contiguous \
                    or sources.shape != (k_end - k_begin, self.n_sources):
                raise KernelError(f"sources must be C-contiguous float64 ({k_end - k_begin},"
                                  f" {self.n_sources})")
            self._system.source_values = sources.ctypes.data
        o = self._outcome
        self.lib.vk_step_chunk(self._ref_system, times.ctypes.data, rows.ctypes.data,
                               k_begin, k_end, row_begin, self._ref_outcome)
        if o.function == BAD_ARGUMENTS:
            raise KernelError("the kernel refused its arguments (a null pointer, a position or"
                              " a row out of range)")
        names = FMI3_FUNCTIONS if 0 <= o.fmu < len(self.versions) \
            and self.versions[o.fmu] == 3 else FUNCTIONS
        return Outcome(int(o.steps_done), int(o.rows_done),
                       names.get(o.function) if o.function else None, int(o.fmu),
                       int(o.status), int(o.index), float(o.time), o.function == TERMINATED)
