"""Property-based tests (hypothesis): random sequences of FMI calls with random arguments and
values, made through fmpy's FMU2Slave as a Python master would, on all three FMUs.

Properties, after every call:
- no crash and no hang (each call returns within 2 s of CPU time);
- the status is one an FMU may return here: OK, Warning, Discard (status queries only) or
  Error, never Fatal or Pending;
- a call the FMI 2.0.x state machine forbids (the table of tests/fmu/test_fmi_matrix.py) returns
  fmi2Error with "Illegal call sequence" logged and leaves the state as it was; an allowed call
  that returns fmi2Error moves the instance to Error, with a logged reason; the FMU's state,
  read off the log of an fmi2CancelStep, is always the one this model of the standard expects;
- every Real output readable in that state is finite.
"""
from __future__ import annotations

import math
import os
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fmi_harness import FMU_NAMES, FMICallException, Instance, unzipped
from test_fmi_matrix import ALLOWED, DONE, ERR, I, INIT, TERM

OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3
# No call hangs: each returns within 2 s of this process's CPU time (the FMUs run in it). The
# largest call the strategies make is a step of at most 2 s: 2000 controller samples, about
# 0.4 ms of CPU time, or a plant step of a few hundred internal steps; the documented worst
# cases are 0.4 s (the controller's work bound) and a fraction of a second (the plant's step
# attempts), docs/fmi-interface-rules.md. CPU time, unlike wall time, does not grow with the
# load of a shared 2-core machine; sanitizer builds run up to about 10 times slower.
CALL_TIME_LIMIT = 2.0 * (10 if os.environ.get("VSPHS_SANITIZE") else 1)  # s of CPU time

SETTINGS = settings(max_examples=100, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# Reals: every kind of float, the nasty ones more often than chance would give them.
reals = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                  st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, math.nan, math.inf,
                                   -math.inf, 1.0, -1.0, 2600.0, 1e4, 2e4, 0.1]),
                  st.floats(-10.0, 10.0))
ints = st.one_of(st.integers(-2**31, 2**31 - 1), st.integers(-2, 8))
steps = st.one_of(st.sampled_from([1e-3, 1e-3, 1e-3, 0.0, -1e-3, math.nan, math.inf, 1e-12]),
                  st.floats(1e-9, 2.0))


def ops(name: str):
    """A strategy for one call: (function, arguments)."""
    _, md = unzipped(name)
    var = st.sampled_from(md.modelVariables)
    vr_of = lambda t: st.one_of(  # noqa: E731
        st.sampled_from([v.valueReference for v in md.modelVariables if v.type == t] or [0]),
        st.integers(0, 2**32 - 1))
    return st.one_of(
        st.tuples(st.just("setupExperiment"), st.one_of(st.just(0.0), reals),
                  st.one_of(st.none(), reals)),
        st.tuples(st.just("enterInitializationMode")),
        st.tuples(st.just("exitInitializationMode")),
        st.tuples(st.just("terminate")),
        st.tuples(st.just("reset")),
        st.tuples(st.just("doStep"), st.booleans(), steps),
        st.tuples(st.just("setReal"), st.lists(st.tuples(vr_of("Real"), reals), max_size=4)),
        st.tuples(st.just("setReal"), st.lists(st.tuples(var.filter(lambda v: v.type == "Real")
                                                         .map(lambda v: v.valueReference), reals),
                                               min_size=1, max_size=3)),
        st.tuples(st.just("setInteger"), st.lists(st.tuples(vr_of("Integer"), ints), max_size=3)),
        st.tuples(st.just("setBoolean"), st.lists(st.tuples(vr_of("Boolean"), st.booleans()),
                                                  max_size=2)),
        st.tuples(st.just("getReal"), st.lists(vr_of("Real"), max_size=5)),
        st.tuples(st.just("getInteger"), st.lists(vr_of("Integer"), max_size=3)),
        st.tuples(st.just("getFMUstate")),
        st.tuples(st.just("setFMUstate"), st.integers(0, 3)),
        st.tuples(st.just("serializeRoundTrip"), st.integers(0, 3), st.integers(0, 200)),
        st.tuples(st.just("setDebugLogging"), st.booleans(),
                  st.lists(st.sampled_from(["logEvents", "logCalls", "logStatusError", "bogus"]),
                           max_size=2)),
        st.tuples(st.just("getRealStatus"), st.integers(0, 4)),
        st.tuples(st.just("getBooleanStatus"), st.integers(0, 4)),
    )


class Model:
    """The instance under test and the FMI state the standard says it is in."""

    def __init__(self, name: str):
        self.inst = Instance(name, instance_name="prop")
        self.name = name
        self.state = I
        self.time = 0.0
        self.states: list[tuple[object, str, float]] = []  # FMU states and their FMI state, time
        _, md = unzipped(name)
        self.outputs = [v.valueReference for v in md.modelVariables
                        if v.causality == "output" and v.type == "Real"]

    # FMI function of the standard's table behind each operation
    TABLE = {"setupExperiment": "SetupExperiment", "enterInitializationMode":
             "EnterInitializationMode", "exitInitializationMode": "ExitInitializationMode",
             "terminate": "Terminate", "reset": "Reset", "doStep": "DoStep", "setReal": "SetReal",
             "setInteger": "SetInteger", "setBoolean": "SetBoolean", "getReal": "GetReal",
             "getInteger": "GetInteger", "getFMUstate": "GetFMUstate",
             "setFMUstate": "SetFMUstate", "serializeRoundTrip": "SerializeFMUstate",
             "setDebugLogging": "SetDebugLogging", "getRealStatus": "GetRealStatus",
             "getBooleanStatus": "GetBooleanStatus"}

    def call(self, op: tuple) -> int:
        s, fn = self.inst.slave, op[0]
        if fn == "setupExperiment":
            s.setupExperiment(startTime=op[1], stopTime=op[2])
            if self.state == I and math.isfinite(op[1]):
                self.time = op[1]
        elif fn in ("enterInitializationMode", "exitInitializationMode", "terminate"):
            getattr(s, fn)()
        elif fn == "reset":
            s.reset()
            self.time = 0.0
        elif fn == "doStep":
            t = self.time if op[1] else self.time + 0.5
            s.doStep(t, op[2])
            self.time = t + op[2]
        elif fn in ("setReal", "setInteger", "setBoolean"):
            getattr(s, fn)([vr for vr, _ in op[1]], [x for _, x in op[1]])
        elif fn in ("getReal", "getInteger"):
            values = getattr(s, fn)(op[1])
            if fn == "getReal":
                for vr, x in zip(op[1], values):
                    assert vr not in self.outputs or math.isfinite(x), (vr, x)
        elif fn == "getFMUstate":
            self.states.append((s.getFMUstate(), self.state, self.time))
        elif fn == "setFMUstate":
            if not self.states:
                return OK
            state, fmi_state, t = self.states[op[1] % len(self.states)]
            s.setFMUstate(state)
            self.restored = (fmi_state, t)
        elif fn == "serializeRoundTrip":
            if not self.states:
                return OK
            state = self.states[op[1] % len(self.states)][0]
            blob = bytearray(s.serializeFMUstate(state))
            if op[2] < len(blob):
                blob[op[2]] ^= 0x5A  # corrupt one byte of the header or of the numbers
            other = s.deSerializeFMUstate(bytes(blob))
            s.freeFMUstate(other)
        elif fn == "setDebugLogging":
            s.setDebugLogging(op[1], op[2])
        elif fn == "getRealStatus":
            s.getRealStatus(op[1])
        elif fn == "getBooleanStatus":
            s.getBooleanStatus(op[1])
        return OK

    def probe_state(self) -> str:
        n = len(self.inst.log.messages)
        with pytest.raises(FMICallException):
            self.inst.slave.cancelStep()
        msg = [m for _s, _c, m in list(self.inst.log.messages)[n:] if "Illegal call" in m][-1]
        return msg.split(" in state ")[1].split(";")[0]

    def outputs_finite(self) -> None:
        """Reads every Real output where the state allows it. In initialization mode that
        computes the initial outputs, which fails (and moves to Error) if a parameter set
        before is refused."""
        if self.state in (INIT, DONE, TERM, ERR):
            try:
                values = self.inst.slave.getReal(self.outputs)
            except FMICallException as exc:
                assert self.state == INIT and exc.status == ERROR, exc
                self.state = ERR
                assert self.probe_state() == ERR
                values = self.inst.slave.getReal(self.outputs)
            assert all(math.isfinite(x) for x in values), values

    def free(self) -> None:
        for state, _, _ in self.states:
            self.inst.slave.freeFMUstate(state)
        self.inst.free()


def check_one(model: Model, op: tuple) -> None:
    fn = Model.TABLE[op[0]]
    legal = model.state in ALLOWED[fn]
    n = len(model.inst.log.messages)
    model.restored = None
    t0 = time.process_time()
    try:
        status = model.call(op)
    except FMICallException as exc:
        status = exc.status
    assert time.process_time() - t0 < CALL_TIME_LIMIT, op
    assert status in (OK, WARNING, DISCARD, ERROR), (op, status)
    new = list(model.inst.log.messages)[n:]
    if status == ERROR:
        assert any(s >= ERROR for s, _c, _m in new), (op, "fmi2Error without a reason")
    if not legal:
        assert status == ERROR, op
        assert any("Illegal call sequence" in m for _s, _c, m in new), (op, new)
    elif status == ERROR:
        model.state = ERR
    elif status == DISCARD:
        assert fn.endswith("Status"), op  # fmi2DoStep never discards
    else:
        model.state = {"EnterInitializationMode": INIT, "ExitInitializationMode": DONE,
                       "Terminate": TERM, "Reset": I}.get(fn, model.state)
        if model.restored:
            model.state, model.time = model.restored
    assert model.probe_state() == model.state, (op, new)
    model.outputs_finite()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_random_call_sequences_keep_to_the_state_machine(name):
    @SETTINGS
    @given(st.lists(ops(name), min_size=1, max_size=30))
    def run(sequence):
        model = Model(name)
        try:
            for op in sequence:
                check_one(model, op)
        finally:
            model.free()

    run()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_random_sequences_after_a_proper_start(name):
    """The same from a properly initialized instance, where stepping, sets and gets dominate."""
    @SETTINGS
    @given(st.lists(ops(name), min_size=1, max_size=30))
    def run(sequence):
        model = Model(name)
        try:
            for op in (("setupExperiment", 0.0, None), ("enterInitializationMode",),
                       ("exitInitializationMode",)):
                check_one(model, op)
            for op in sequence:
                check_one(model, op)
        finally:
            model.free()

    run()


# random parameter sets: every Real and Integer parameter drawn at once

@pytest.mark.parametrize("name", FMU_NAMES)
def test_random_parameters_initialize_or_refuse_and_never_give_nan(name):
    _, md = unzipped(name)
    params = [v for v in md.modelVariables if v.causality == "parameter" and v.type != "Boolean"]

    def around(v):
        start = float(v.start)
        if v.type == "Integer":
            return st.one_of(st.just(int(start)), ints)
        return st.one_of(st.just(start), st.floats(-10.0, 10.0).map(lambda k: start * 10.0 ** k),
                         st.floats(-2 * abs(start) - 1, 2 * abs(start) + 1), reals)

    @SETTINGS
    @given(st.fixed_dictionaries({}, optional={v.name: around(v) for v in params}),
           st.lists(reals, min_size=1, max_size=5))
    def run(values, inputs):
        model = Model(name)
        try:
            check_one(model, ("setupExperiment", 0.0, None))
            for vname, value in values.items():
                v = next(p for p in params if p.name == vname)
                check_one(model, ("setReal" if v.type == "Real" else "setInteger",
                                  [(v.valueReference, value)]))
            check_one(model, ("enterInitializationMode",))
            check_one(model, ("exitInitializationMode",))
            ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
            for k, u in enumerate(inputs * 4):
                if ins:
                    check_one(model, ("setReal", [(ins[k % len(ins)], u)]))
                check_one(model, ("doStep", True, 1e-3))
        finally:
            model.free()

    run()
