"""Raw ctypes access to the fmi2 functions of one of the project's FMUs: every call returns the
plain fmi2Status (no exception), pointers and array sizes are the caller's to choose, and the
log messages reach a :class:`vsphs.engine.fmu.LogBook` through the master's callbacks.

This is what an FMI importer written in C sees; the tests for misuse (call sequences, NULL
pointers, array sizes, bad GUIDs) use it instead of fmpy's checked wrappers.
"""
from __future__ import annotations

import ctypes
from ctypes import POINTER, byref, c_char, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

from fmi_harness import unzipped
from vsphs.engine.fmu import LogBook, log_callbacks

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
MODEL_EXCHANGE, CO_SIMULATION = 0, 1
# fmi2StatusKind
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = range(4)

VR = c_uint
VRP = POINTER(VR)
DP = POINTER(c_double)
IP = POINTER(c_int)
C = c_void_p  # fmi2Component

# name: (restype, argtypes); fmi2Boolean is an int, fmi2String a char*, fmi2FMUstate a void*
SIGNATURES: dict[str, tuple[object, list[object]]] = {
    "fmi2GetTypesPlatform": (c_char_p, []),
    "fmi2GetVersion": (c_char_p, []),
    "fmi2SetDebugLogging": (c_int, [C, c_int, c_size_t, POINTER(c_char_p)]),
    "fmi2Instantiate": (C, [c_char_p, c_int, c_char_p, c_char_p, c_void_p, c_int, c_int]),
    "fmi2FreeInstance": (None, [C]),
    "fmi2SetupExperiment": (c_int, [C, c_int, c_double, c_double, c_int, c_double]),
    "fmi2EnterInitializationMode": (c_int, [C]),
    "fmi2ExitInitializationMode": (c_int, [C]),
    "fmi2Terminate": (c_int, [C]),
    "fmi2Reset": (c_int, [C]),
    "fmi2GetReal": (c_int, [C, VRP, c_size_t, DP]),
    "fmi2GetInteger": (c_int, [C, VRP, c_size_t, IP]),
    "fmi2GetBoolean": (c_int, [C, VRP, c_size_t, IP]),
    "fmi2GetString": (c_int, [C, VRP, c_size_t, POINTER(c_char_p)]),
    "fmi2SetReal": (c_int, [C, VRP, c_size_t, DP]),
    "fmi2SetInteger": (c_int, [C, VRP, c_size_t, IP]),
    "fmi2SetBoolean": (c_int, [C, VRP, c_size_t, IP]),
    "fmi2SetString": (c_int, [C, VRP, c_size_t, POINTER(c_char_p)]),
    "fmi2GetFMUstate": (c_int, [C, POINTER(c_void_p)]),
    "fmi2SetFMUstate": (c_int, [C, c_void_p]),
    "fmi2FreeFMUstate": (c_int, [C, POINTER(c_void_p)]),
    "fmi2SerializedFMUstateSize": (c_int, [C, c_void_p, POINTER(c_size_t)]),
    "fmi2SerializeFMUstate": (c_int, [C, c_void_p, POINTER(c_char), c_size_t]),
    "fmi2DeSerializeFMUstate": (c_int, [C, POINTER(c_char), c_size_t, POINTER(c_void_p)]),
    "fmi2GetDirectionalDerivative": (c_int, [C, VRP, c_size_t, VRP, c_size_t, DP, DP]),
    "fmi2SetRealInputDerivatives": (c_int, [C, VRP, c_size_t, IP, DP]),
    "fmi2GetRealOutputDerivatives": (c_int, [C, VRP, c_size_t, IP, DP]),
    "fmi2DoStep": (c_int, [C, c_double, c_double, c_int]),
    "fmi2CancelStep": (c_int, [C]),
    "fmi2GetStatus": (c_int, [C, c_int, IP]),
    "fmi2GetRealStatus": (c_int, [C, c_int, DP]),
    "fmi2GetIntegerStatus": (c_int, [C, c_int, IP]),
    "fmi2GetBooleanStatus": (c_int, [C, c_int, IP]),
    "fmi2GetStringStatus": (c_int, [C, c_int, POINTER(c_char_p)]),
    # Model Exchange (the plant and the reference)
    "fmi2EnterEventMode": (c_int, [C]),
    "fmi2NewDiscreteStates": (c_int, [C, c_void_p]),
    "fmi2EnterContinuousTimeMode": (c_int, [C]),
    "fmi2CompletedIntegratorStep": (c_int, [C, c_int, IP, IP]),
    "fmi2SetTime": (c_int, [C, c_double]),
    "fmi2SetContinuousStates": (c_int, [C, DP, c_size_t]),
    "fmi2GetDerivatives": (c_int, [C, DP, c_size_t]),
    "fmi2GetEventIndicators": (c_int, [C, DP, c_size_t]),
    "fmi2GetContinuousStates": (c_int, [C, DP, c_size_t]),
    "fmi2GetNominalsOfContinuousStates": (c_int, [C, DP, c_size_t]),
}
# the functions only models with Model Exchange export
ME_ONLY = {"fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
           "fmi2CompletedIntegratorStep", "fmi2SetTime", "fmi2SetContinuousStates",
           "fmi2GetDerivatives", "fmi2GetEventIndicators", "fmi2GetContinuousStates",
           "fmi2GetNominalsOfContinuousStates"}

_LIBS: dict[str, ctypes.CDLL] = {}


def library(name: str) -> ctypes.CDLL:
    """The FMU's shared library with every fmi2 function typed (loaded once per session, from
    the same unzipped copy fmi_harness uses, so it is the library fmpy loads too)."""
    if name not in _LIBS:
        directory, md = unzipped(name)
        so = Path(directory, "binaries", "linux64", md.coSimulation.modelIdentifier + ".so")
        lib = ctypes.CDLL(str(so))
        for fn, (restype, argtypes) in SIGNATURES.items():
            if fn in ME_ONLY and not hasattr(lib, fn):
                continue
            f = getattr(lib, fn)
            f.restype = restype
            f.argtypes = argtypes
        _LIBS[name] = lib
    return _LIBS[name]


def crc32c(data: bytes) -> int:
    """CRC-32C (Castagnoli, reflected 0x82f63b78), written from its definition, for tests that
    craft serialized FMU states (fmu/common/core.c appends it to each one)."""
    crc = 0xFFFFFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ (0x82F63B78 if crc & 1 else 0)
    return crc ^ 0xFFFFFFFF


def resealed(blob: bytes) -> bytes:
    """A serialized state with its trailing CRC-32C recomputed over the bytes before it."""
    return blob[:-4] + crc32c(blob[:-4]).to_bytes(4, "little")


def vr_array(*vrs: int):
    return (VR * max(len(vrs), 1))(*vrs)


class Raw:
    """One instance of FMU `name`, called through ctypes. ``self.c`` is the fmi2Component (None
    if fmi2Instantiate refused); every fmi2 function is an attribute without the "fmi2" prefix
    that takes the arguments after the component."""

    def __init__(self, name: str, guid: str | None = None, instance_name: bytes | None = b"raw",
                 resource: bytes | None = b"file:///nonexistent/resources",
                 fmu_type: int = CO_SIMULATION, callbacks: bool = True, logging_on: bool = False):
        self.name = name
        self.lib = library(name)
        _, self.md = unzipped(name)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log = LogBook(name, maxlen=100000)
        self._callbacks = log_callbacks(self.log)
        cb = byref(self._callbacks) if callbacks else None
        g = (guid if guid is not None else self.md.guid).encode()
        self.c = self.lib.fmi2Instantiate(instance_name, fmu_type, g, resource, cb, 0,
                                          int(logging_on))

    def __getattr__(self, fn: str):
        f = getattr(self.lib, "fmi2" + fn)
        return lambda *args: f(self.c, *args)

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def free(self) -> None:
        if self.c:
            self.lib.fmi2FreeInstance(self.c)
            self.c = None

    # -- the usual sequence
    def initialize(self, start: float = 0.0) -> "Raw":
        assert self.SetupExperiment(0, 0.0, start, 0, 0.0) == OK
        assert self.EnterInitializationMode() == OK
        assert self.ExitInitializationMode() <= WARNING, self.last_error()
        return self

    def set_real(self, name: str, value: float) -> int:
        return self.SetReal(vr_array(self.vr(name)), 1, (c_double * 1)(value))

    def get_real(self, name: str) -> tuple[int, float]:
        out = (c_double * 1)()
        st = self.GetReal(vr_array(self.vr(name)), 1, out)
        return st, out[0]

    def get_reals(self, names) -> tuple[int, list[float]]:
        out = (c_double * len(names))()
        st = self.GetReal(vr_array(*[self.vr(n) for n in names]), len(names), out)
        return st, list(out)

    def state_name(self) -> str:
        """The FMI state, read off the log of fmi2CancelStep, which is illegal in every state
        (no asynchronous steps) and so changes nothing."""
        n = len(self.log.messages)
        assert self.CancelStep() == ERROR
        msg = [m for _s, _c, m in list(self.log.messages)[n:] if "Illegal call sequence" in m]
        assert msg, list(self.log.messages)[n:]
        return msg[-1].split(" in state ")[1].split(";")[0]

    def errors_since(self, n: int) -> list[str]:
        return [m for s, _c, m in list(self.log.messages)[n:] if s >= ERROR]

    def last_error(self) -> str:
        errors = [m for s, _c, m in self.log.messages if s >= ERROR]
        return errors[-1] if errors else ""
