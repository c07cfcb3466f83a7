"""Every fmi2 function called in every FMI state of all three FMUs returns the status the FMI
2.0.x standard prescribes, and the instance still frees cleanly.

The table below is the one of FMI 2.0.x section 4.2.4, "State Machine of Calling Sequence from
Master to Slave" (co-simulation), restricted to what these FMUs can reach: they never return
fmi2Pending (no asynchronous steps), so StepInProgress and StepCanceled never occur, and never
fmi2Fatal. StepFailed is entered only when fmi2DoStep returns fmi2Discard, which none of the
models does; the test reaches it by deserializing a state whose FMI-state field is patched.

What the standard leaves to the FMU, decided here (fmu/common/core.c, fmi2_functions.c):
- an illegal call sequence returns fmi2Error with "Illegal call sequence" logged and leaves the
  instance in its state (section 4.2.4 forbids the call; there is nothing to compute);
- any other fmi2Error (refused argument, failed computation) moves the instance to Error
  (section 2.1.3: "the simulation cannot be continued with this FMU instance"); from there
  fmi2Get*, fmi2Get/SetFMUstate, fmi2Reset and fmi2FreeInstance are allowed;
- fmi2Terminate is allowed in StepComplete and StepFailed only, so in Error it is an illegal
  call (section 2.1.3 asks for fmi2Reset or fmi2FreeInstance after an error);
- the functions of capabilities declared false (directional derivatives, input and output
  derivatives) return fmi2Error where the table allows the call;
- fmi2GetStatus & co. return fmi2Discard for a status they cannot give (section 4.2.3), and
  give fmi2LastSuccessfulTime and fmi2Terminated (false).
"""
from __future__ import annotations

from ctypes import byref, c_char, c_double, c_int, c_size_t, c_void_p

import pytest

from fmi_harness import FMU_NAMES
from fmi_raw import (resealed, DISCARD, DO_STEP_STATUS, ERROR, LAST_SUCCESSFUL_TIME, OK, PENDING_STATUS,
                     STATUS_NAMES, TERMINATED, WARNING, Raw, vr_array)

I, INIT, DONE, FAILED, TERM, ERR = ("Instantiated", "InitializationMode", "StepComplete",
                                    "StepFailed", "Terminated", "Error")
STATES = (I, INIT, DONE, FAILED, TERM, ERR)
ALL = set(STATES)
FREE = {I, INIT, DONE, FAILED, TERM, ERR}  # the standard's column set of fmi2FreeInstance

# FMI 2.0.x section 4.2.4: the states in which each function may be called (StepInProgress,
# StepCanceled and Fatal left out, see above).
ALLOWED: dict[str, set[str]] = {
    "SetDebugLogging": ALL,
    "SetupExperiment": {I},
    "EnterInitializationMode": {I},
    "ExitInitializationMode": {INIT},
    "Terminate": {DONE, FAILED},
    "Reset": FREE,
    "GetReal": {INIT, DONE, FAILED, TERM, ERR},
    "GetInteger": {INIT, DONE, FAILED, TERM, ERR},
    "GetBoolean": {INIT, DONE, FAILED, TERM, ERR},
    "GetString": {INIT, DONE, FAILED, TERM, ERR},
    "SetReal": {I, INIT, DONE},
    "SetInteger": {I, INIT, DONE},
    "SetBoolean": {I, INIT, DONE},
    "SetString": {I, INIT, DONE},
    "GetFMUstate": FREE,
    "SetFMUstate": FREE,
    "FreeFMUstate": FREE,
    "SerializedFMUstateSize": FREE,
    "SerializeFMUstate": FREE,
    "DeSerializeFMUstate": FREE,
    "GetDirectionalDerivative": {INIT, DONE, FAILED, TERM, ERR},
    "SetRealInputDerivatives": {I, INIT, DONE},
    "GetRealOutputDerivatives": {DONE, FAILED, TERM, ERR},
    "DoStep": {DONE},
    "CancelStep": set(),  # StepInProgress only
    "GetStatus": {DONE, FAILED, TERM},
    "GetRealStatus": {DONE, FAILED, TERM},
    "GetIntegerStatus": {DONE, FAILED, TERM},
    "GetBooleanStatus": {DONE, FAILED, TERM},
    "GetStringStatus": {DONE, FAILED, TERM},
}

# Where a legal call goes and what it returns: (status, next state; None = unchanged).
LEGAL: dict[str, tuple[int, str | None]] = {
    "EnterInitializationMode": (OK, INIT),
    "ExitInitializationMode": (OK, DONE),
    "Terminate": (OK, TERM),
    "Reset": (OK, I),
    "DoStep": (OK, DONE),
    "GetDirectionalDerivative": (ERROR, ERR),   # providesDirectionalDerivative = false
    "SetRealInputDerivatives": (ERROR, ERR),    # canInterpolateInputs = false
    "GetRealOutputDerivatives": (ERROR, ERR),   # maxOutputDerivativeOrder = 0
    "GetStatus": (DISCARD, None),               # fmi2DoStepStatus: only after fmi2Pending
    "GetIntegerStatus": (DISCARD, None),        # no Integer status kind exists
    "GetStringStatus": (DISCARD, None),         # fmi2PendingStatus: only after fmi2Pending
}


def first_var(inst: Raw, type_: str, causalities: tuple[str, ...]) -> list[int]:
    """The value reference of the first variable of that type and causality, or none."""
    for v in inst.md.modelVariables:
        if v.type == type_ and v.causality in causalities:
            return [v.valueReference]
    return []


def patched_blob(inst: Raw) -> bytes:
    """A serialized state of `inst` (in StepComplete) with its FMI state set to StepFailed. The
    field is found as the one 32-bit word that differs between the states serialized in
    StepComplete and in Terminated (fmu/common/core.h: StepComplete = 8, StepFailed = 16,
    Terminated = 32)."""
    blobs = []
    for step in (None, inst.Terminate):
        if step:
            assert step() == OK
        state = c_void_p()
        assert inst.GetFMUstate(byref(state)) == OK
        size = c_size_t()
        assert inst.SerializedFMUstateSize(state, byref(size)) == OK
        buf = (c_char * size.value)()
        assert inst.SerializeFMUstate(state, buf, size) == OK
        assert inst.FreeFMUstate(byref(state)) == OK
        blobs.append(bytes(buf))
    # the last 4 bytes are the CRC-32C of the rest (fmu/common/core.c), recomputed after the patch
    words = [i for i in range(0, len(blobs[0]) - 7, 4) if blobs[0][i:i + 4] != blobs[1][i:i + 4]]
    assert len(words) == 1, words
    i = words[0]
    assert int.from_bytes(blobs[0][i:i + 4], "little") == 8
    assert int.from_bytes(blobs[1][i:i + 4], "little") == 32
    return resealed(blobs[0][:i] + (16).to_bytes(4, "little") + blobs[0][i + 4:])


def enter(name: str, state: str) -> Raw:
    inst = Raw(name)
    assert inst.c, inst.last_error()
    if state == I:
        return inst
    assert inst.SetupExperiment(0, 0.0, 0.0, 0, 0.0) == OK
    assert inst.EnterInitializationMode() == OK
    if state == INIT:
        return inst
    assert inst.ExitInitializationMode() in (OK, WARNING)  # the controller warns (observer)
    if state == DONE:
        pass
    elif state == TERM:
        assert inst.Terminate() == OK
    elif state == ERR:
        out = first_var(inst, "Real", ("output",))
        assert inst.SetReal(vr_array(*out), 1, (c_double * 1)(1.0)) == ERROR  # an output
    elif state == FAILED:
        blob = patched_blob(inst)
        buf = (c_char * len(blob)).from_buffer_copy(blob)
        fs = c_void_p()
        assert inst.DeSerializeFMUstate(buf, len(blob), byref(fs)) == OK
        assert inst.SetFMUstate(fs) == OK
        assert inst.FreeFMUstate(byref(fs)) == OK
    assert inst.state_name() == state
    return inst


class Call:
    """Calls one fmi2 function with valid arguments for `inst`; FMU states it needs come from
    a helper instance in StepComplete when `inst` itself may not provide them."""

    def __init__(self, inst: Raw):
        self.inst = inst
        self.helper = Raw(inst.name).initialize()
        self.helper_state = c_void_p()
        assert self.helper.GetFMUstate(byref(self.helper_state)) == OK

    def close(self) -> None:
        assert self.helper.FreeFMUstate(byref(self.helper_state)) == OK
        self.helper.free()

    def a_state(self) -> c_void_p:
        return self.helper_state

    def __call__(self, fn: str) -> int:
        inst = self.inst
        real_out = first_var(inst, "Real", ("output",))
        real_in = first_var(inst, "Real", ("input",))
        int_any = first_var(inst, "Integer", ("output", "parameter"))
        bool_any = first_var(inst, "Boolean", ("parameter",))
        if fn == "SetDebugLogging":
            return inst.SetDebugLogging(1, 0, None)
        if fn == "SetupExperiment":
            return inst.SetupExperiment(0, 0.0, 0.0, 0, 0.0)
        if fn in ("EnterInitializationMode", "ExitInitializationMode", "Terminate", "Reset",
                  "CancelStep"):
            return getattr(inst, fn)()
        if fn == "GetReal":
            return inst.GetReal(vr_array(*real_out), len(real_out), (c_double * 1)())
        if fn == "GetInteger":
            return inst.GetInteger(vr_array(*int_any), len(int_any), (c_int * 1)())
        if fn == "GetBoolean":
            return inst.GetBoolean(vr_array(*bool_any), len(bool_any), (c_int * 1)())
        if fn in ("GetString", "SetString", "SetInteger", "SetBoolean"):
            return getattr(inst, fn)(None, 0, None)
        if fn == "SetReal":
            return inst.SetReal(vr_array(*real_in), len(real_in), (c_double * 1)(0.0))
        if fn == "GetFMUstate":
            s = c_void_p()
            st = inst.GetFMUstate(byref(s))
            if s.value:
                assert inst.FreeFMUstate(byref(s)) == OK
            return st
        if fn == "SetFMUstate":
            # a state of the instance itself where it can give one (setting it changes
            # nothing), else one of the helper (the call is then illegal and not applied)
            s = c_void_p()
            if inst.GetFMUstate(byref(s)) != OK:
                return inst.SetFMUstate(self.a_state())
            st = inst.SetFMUstate(s)
            inst.FreeFMUstate(byref(s))
            return st
        if fn == "FreeFMUstate":
            s = c_void_p()
            return inst.FreeFMUstate(byref(s))
        if fn == "SerializedFMUstateSize":
            size = c_size_t()
            return inst.SerializedFMUstateSize(self.a_state(), byref(size))
        if fn == "SerializeFMUstate":
            # a state of the instance itself where it can give one (a state is its instance's),
            # else one of the helper (the call is then illegal and not applied)
            size = c_size_t()
            assert self.helper.SerializedFMUstateSize(self.a_state(), byref(size)) == OK
            s = c_void_p()
            if inst.GetFMUstate(byref(s)) != OK:
                return inst.SerializeFMUstate(self.a_state(), (c_char * size.value)(), size)
            st = inst.SerializeFMUstate(s, (c_char * size.value)(), size)
            inst.FreeFMUstate(byref(s))
            return st
        if fn == "DeSerializeFMUstate":
            size = c_size_t()
            assert self.helper.SerializedFMUstateSize(self.a_state(), byref(size)) == OK
            buf = (c_char * size.value)()
            assert self.helper.SerializeFMUstate(self.a_state(), buf, size) == OK
            s = c_void_p()
            st = inst.DeSerializeFMUstate(buf, size, byref(s))
            if s.value:
                assert inst.FreeFMUstate(byref(s)) == OK
            return st
        if fn == "GetDirectionalDerivative":
            return inst.GetDirectionalDerivative(None, 0, None, 0, None, None)
        if fn in ("SetRealInputDerivatives", "GetRealOutputDerivatives"):
            return getattr(inst, fn)(None, 0, None, None)
        if fn == "DoStep":
            return inst.DoStep(0.0, 1e-3, 1)
        if fn == "GetStatus":
            return inst.GetStatus(DO_STEP_STATUS, byref(c_int()))
        if fn == "GetRealStatus":
            t = c_double(-1.0)
            st = inst.GetRealStatus(LAST_SUCCESSFUL_TIME, byref(t))
            assert st != OK or t.value == 0.0
            return st
        if fn == "GetIntegerStatus":
            return inst.GetIntegerStatus(DO_STEP_STATUS, byref(c_int()))
        if fn == "GetBooleanStatus":
            b = c_int(7)
            st = inst.GetBooleanStatus(TERMINATED, byref(b))
            assert st != OK or b.value == 0
            return st
        if fn == "GetStringStatus":
            from ctypes import c_char_p
            return inst.GetStringStatus(PENDING_STATUS, byref(c_char_p()))
        raise AssertionError(fn)


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("fn", sorted(ALLOWED))
@pytest.mark.parametrize("name", FMU_NAMES)
def test_call_in_state_returns_the_prescribed_status(name, fn, state):
    inst = enter(name, state)
    call = Call(inst)
    n = len(inst.log.messages)
    try:
        status = call(fn)
        if state in ALLOWED[fn]:
            want, after = LEGAL.get(fn, (OK, None))
            after = after or state
        else:
            want, after = ERROR, state
        warned = any(s == WARNING for s, _c, _m in list(inst.log.messages)[n:])
        if want == OK and status == WARNING:  # fmi2OK with a logged warning
            assert warned
        else:
            assert STATUS_NAMES[status] == STATUS_NAMES[want], inst.errors_since(n)
        errors = inst.errors_since(n)
        if status == ERROR:
            assert errors, "fmi2Error without a logged reason"
            if state not in ALLOWED[fn]:
                assert any(f"Illegal call sequence: fmi2{fn} called in state {state}" in e
                           for e in errors), errors
        else:
            assert not errors, errors
        assert inst.state_name() == after
    finally:
        call.close()
        inst.free()  # frees cleanly in every state (ASan and valgrind runs check the memory)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_function_refuses_a_null_instance(name):
    """StartAndEnd: without an instance only fmi2Instantiate, fmi2GetVersion and
    fmi2GetTypesPlatform mean anything; every other function given NULL returns fmi2Error
    (fmi2FreeInstance does nothing) instead of crashing."""
    lib = Raw(name).lib
    assert lib.fmi2GetVersion() == b"2.0"
    assert lib.fmi2GetTypesPlatform() == b"default"
    lib.fmi2FreeInstance(None)
    args = {"SetDebugLogging": (1, 0, None), "SetupExperiment": (0, 0.0, 0.0, 0, 0.0),
            "GetDirectionalDerivative": (None, 0, None, 0, None, None),
            "SetRealInputDerivatives": (None, 0, None, None),
            "GetRealOutputDerivatives": (None, 0, None, None), "DoStep": (0.0, 1e-3, 1),
            "GetFMUstate": (None,), "SetFMUstate": (None,), "FreeFMUstate": (None,),
            "SerializedFMUstateSize": (None, None), "SerializeFMUstate": (None, None, 0),
            "DeSerializeFMUstate": (None, 0, None)}
    for fn in sorted(ALLOWED):
        if fn.startswith(("Get", "Set")) and fn.endswith(("Real", "Integer", "Boolean", "String")):
            a = (None, 0, None)
        elif fn.endswith("Status"):
            a = (0, None)
        else:
            a = args.get(fn, ())
        assert getattr(lib, "fmi2" + fn)(None, *a) == ERROR, fn
