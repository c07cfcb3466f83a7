"""Python binding of the compiled stepping kernel (kernel/stepper.c, built by CMake beside the
FMUs as ``vsphs_stepper.so``; ``.dll`` on Windows, ``.dylib`` on macOS).

The kernel runs a chunk of macro steps in one call: for each step the copy of connected values
from the bus, fmi2Set*, fmi2DoStep, fmi2Get* into the bus (Gauss-Seidel or Jacobi), the result
row and the non-finite check, through the FMUs' own fmi2 function pointers (taken from the
libraries fmpy loaded). It is generic: FMUs, value references, connections and recorded columns
are arrays that the master prepares; it knows nothing of the models.

The master keeps everything else: instantiation, initialization, events, progress and the error
report (the kernel returns which FMU, which function and which status; the master adds the time
and the FMU's last log message, which reached its log book through the usual callback while the
kernel ran). The Python step loop stays as the reference implementation and for traced runs.

Where the library is looked for, first found wins: ``$VSPHS_KERNEL`` (a file), the FMU folder
``$VSPHS_FMU_DIR``, the package folder (a wheel installs it there), ``<checkout>/build``.
``VSPHS_KERNEL=off`` turns the kernel off for every System of the process and its workers (the
benchmark's "before" figures; a way around a suspected kernel fault).
"""

from __future__ import annotations

import ctypes
import os
import sys
from ctypes import POINTER, Structure, c_double, c_int, c_int32, c_int64, c_size_t, c_void_p, \
    sizeof
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["ABI_VERSION", "FUNCTIONS", "KernelDisabled", "KernelError", "KernelFmu", "KernelPort", "Outcome",
           "Stepper", "TYPES", "find_library", "load_library"]

ABI_VERSION = 1
TYPES = ("Real", "Integer", "Boolean")
NON_FINITE = 8
BAD_ARGUMENTS = 9
# vk_outcome.function -> the fmi2 function (or check) that failed
FUNCTIONS = {1: "fmi2SetReal", 2: "fmi2SetInteger", 3: "fmi2SetBoolean", 4: "fmi2DoStep",
             5: "fmi2GetReal", 6: "fmi2GetInteger", 7: "fmi2GetBoolean",
             NON_FINITE: "output check", BAD_ARGUMENTS: "kernel arguments"}
_SUFFIX = {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")
LIBRARY_NAME = "vsphs_stepper" + _SUFFIX
_CTYPE = {"Real": c_double, "Integer": c_int, "Boolean": c_int}


class KernelError(RuntimeError):
    """The kernel library is missing, stale (another ABI) or was handed inconsistent arrays."""


class KernelDisabled(KernelError):
    """VSPHS_KERNEL=off."""


def disabled() -> bool:
    return os.environ.get("VSPHS_KERNEL", "").strip().lower() in ("off", "0", "no", "python")


class _Port(Structure):
    _fields_ = [("n", c_size_t), ("vr", c_void_p), ("values", c_void_p), ("source", c_void_p)]


class _Fmu(Structure):
    _fields_ = [("component", c_void_p), ("do_step", c_void_p),
                ("set_real", c_void_p), ("set_integer", c_void_p), ("set_boolean", c_void_p),
                ("get_real", c_void_p), ("get_integer", c_void_p), ("get_boolean", c_void_p),
                ("inputs", _Port * 3), ("outputs", _Port * 3)]


class _System(Structure):
    _fields_ = [("n_fmus", c_size_t), ("fmus", c_void_p), ("jacobi", c_int32),
                ("check_finite", c_int32), ("bus", c_void_p * 3), ("bus_size", c_size_t * 3),
                ("n_columns", c_size_t), ("n_record", c_size_t * 3),
                ("record_bus", c_void_p * 3), ("record_column", c_void_p * 3)]


class _Outcome(Structure):
    _fields_ = [("steps_done", c_int64), ("function", c_int32), ("fmu", c_int32),
                ("status", c_int32), ("index", c_int32)]


_LAYOUT = (_System, _Fmu, _Port, _Outcome)


def find_library() -> Path | None:
    """The kernel library's path (see the module docstring for the search order), or None."""
    here = Path(__file__).resolve().parent
    candidates: list[Path] = []
    if os.environ.get("VSPHS_KERNEL") and not disabled():
        candidates.append(Path(os.environ["VSPHS_KERNEL"]))
    if os.environ.get("VSPHS_FMU_DIR"):
        candidates.append(Path(os.environ["VSPHS_FMU_DIR"]) / LIBRARY_NAME)
    candidates += [here / LIBRARY_NAME, here.parent / "build" / LIBRARY_NAME]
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
                                      POINTER(_Outcome)]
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


@dataclass
class KernelPort:
    """The variables of one type that an FMU sets or gets in each step. ``values`` is a ctypes
    array of the type (an input buffer, or the FMU's slice of the bus for outputs); ``vr`` a
    ctypes array of fmi2ValueReference; ``source`` (inputs only) the bus position of each
    value's producer."""
    vr: Any
    values: Any
    n: int
    source: Sequence[int] | None = None


@dataclass
class KernelFmu:
    """One FMU instance for the kernel: its fmi2Component, the addresses of its fmi2DoStep,
    fmi2Set*/fmi2Get* (``functions``: name -> address), and its ports per type."""
    name: str
    component: int
    functions: dict[str, int]
    inputs: dict[str, KernelPort] = field(default_factory=dict)
    outputs: dict[str, KernelPort] = field(default_factory=dict)


def function_addresses(dll: Any) -> dict[str, int]:
    """The addresses of the fmi2 functions the kernel calls, from a loaded FMU library (the
    ctypes.CDLL fmpy opened: ``FMU2Slave.dll``)."""
    out = {}
    for name in ("fmi2DoStep", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
                 "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean"):
        try:
            out[name] = ctypes.cast(dll[name], c_void_p).value
        except AttributeError:
            raise KernelError(f"{getattr(dll, '_name', dll)}: no {name} exported") from None
    return out


@dataclass
class Outcome:
    """What one chunk did: ``steps_done`` steps completed; on failure ``function`` (an fmi2
    function name or "output check"), the index ``fmu`` into the stepping order, ``status``
    (fmi2Status), and for the output check the first non-finite bus position ``index``."""
    steps_done: int
    function: str | None
    fmu: int
    status: int
    index: int

    @property
    def ok(self) -> bool:
        return self.function is None


class Stepper:
    """The kernel set up for one system: FMUs in stepping order, the per-type buses (ctypes
    arrays the FMUs' outputs are read into), and the recorded columns (per type: bus positions
    and column numbers of a row whose column 0 is time)."""

    def __init__(self, fmus: Sequence[KernelFmu], buses: dict[str, Any],
                 bus_sizes: dict[str, int], n_columns: int,
                 record: dict[str, tuple[Sequence[int], Sequence[int]]], *, jacobi: bool,
                 check_finite: bool, library: ctypes.CDLL | None = None):
        self.lib = library or load_library()
        self.n_columns = n_columns
        self._keep: list[Any] = []            # every array the structures point into
        self._fmus = (_Fmu * max(len(fmus), 1))()
        for i, f in enumerate(fmus):
            c = self._fmus[i]
            c.component = f.component
            fn = f.functions
            c.do_step = fn["fmi2DoStep"]
            c.set_real, c.set_integer, c.set_boolean = (fn[f"fmi2Set{t}"] for t in TYPES)
            c.get_real, c.get_integer, c.get_boolean = (fn[f"fmi2Get{t}"] for t in TYPES)
            for j, type_ in enumerate(TYPES):
                if type_ in f.inputs:
                    self._port(c.inputs[j], f.inputs[type_], type_, bus_sizes[type_], f.name)
                if type_ in f.outputs:
                    self._port(c.outputs[j], f.outputs[type_], type_, None, f.name)
        s = self._system = _System()
        s.n_fmus = len(fmus)
        s.fmus = ctypes.addressof(self._fmus)
        s.jacobi = int(bool(jacobi))
        s.check_finite = int(bool(check_finite))
        s.n_columns = n_columns
        for j, type_ in enumerate(TYPES):
            s.bus[j] = ctypes.addressof(buses[type_])
            s.bus_size[j] = bus_sizes[type_]
            pos, cols = record.get(type_, ((), ()))
            if len(pos) != len(cols):
                raise KernelError(f"recorded {type_} columns: {len(pos)} bus positions for"
                                  f" {len(cols)} columns")
            if any(not 0 <= p < bus_sizes[type_] for p in pos) or \
                    any(not 0 < c < n_columns for c in cols):
                raise KernelError(f"recorded {type_} columns out of range")
            s.n_record[j] = len(pos)
            s.record_bus[j] = self._array(pos)
            s.record_column[j] = self._array(cols)
        self._outcome = _Outcome()
        self._ref_system = ctypes.byref(self._system)
        self._ref_outcome = ctypes.byref(self._outcome)

    def _array(self, values: Sequence[int]) -> int | None:
        a = np.ascontiguousarray(np.asarray(values, dtype=np.uintp))
        self._keep.append(a)
        return a.ctypes.data if len(a) else None

    def _port(self, c: _Port, port: KernelPort, type_: str, bus_size: int | None,
              fmu: str) -> None:
        if port.n == 0:
            return
        if len(port.vr) < port.n or len(port.values) < port.n:
            raise KernelError(f"FMU '{fmu}': {type_} port shorter than its {port.n} variables")
        c.n = port.n
        c.vr = ctypes.addressof(port.vr)
        c.values = ctypes.addressof(port.values)
        self._keep += [port.vr, port.values]
        if bus_size is not None:
            src = port.source if port.source is not None else ()
            if len(src) != port.n or any(not 0 <= p < bus_size for p in src):
                raise KernelError(f"FMU '{fmu}': {type_} inputs need {port.n} bus positions"
                                  f" below {bus_size}")
            c.source = self._array(src)

    def run(self, times: np.ndarray, rows: np.ndarray, k_begin: int, k_end: int) -> Outcome:
        """Steps k_begin .. k_end - 1 (from times[k] to times[k + 1]), rows k_begin + 1 ..
        written into ``rows`` (C-contiguous float64, n_columns wide). The arrays must stay
        alive and unmoved during the call (they are the caller's)."""
        if not (0 <= k_begin <= k_end and k_end < len(times) and k_end < len(rows)):
            raise KernelError(f"steps {k_begin}..{k_end} outside the {len(times)} times and"
                              f" {len(rows)} rows")
        if rows.dtype != np.float64 or rows.ndim != 2 or rows.shape[1] != self.n_columns \
                or not rows.flags.c_contiguous or times.dtype != np.float64 \
                or not times.flags.c_contiguous:
            raise KernelError("rows must be C-contiguous float64 (n, n_columns), times float64")
        o = self._outcome
        self.lib.vk_step_chunk(self._ref_system, times.ctypes.data, rows.ctypes.data,
                               k_begin, k_end, self._ref_outcome)
        if o.function == BAD_ARGUMENTS:
            raise KernelError("the kernel refused its arguments (null pointer or position out"
                              " of range)")
        return Outcome(int(o.steps_done), FUNCTIONS.get(o.function) if o.function else None,
                       int(o.fmu), int(o.status), int(o.index))
