"""Contract of the shared FMI 2.0 co-simulation core (fmu/common), checked on all three FMUs."""
from __future__ import annotations

import math
import re
import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from fmi_harness import FMU_NAMES, FMICallException, Instance, fmu_path, unzipped
from vsphs.engine.fmu import LogBook, log_callbacks

FMI2_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
    "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
}
# FMI 2.0 section 3.2: exported too by the FMUs that carry Model Exchange (plant, reference)
FMI2_ME_FUNCTIONS = {
    "fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep", "fmi2SetTime", "fmi2SetContinuousStates",
    "fmi2GetDerivatives", "fmi2GetEventIndicators", "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
}


# Inputs that make each FMU do something non-trivial: a pump-speed profile that reverses, a
# measured angle that moves away from the reference.
def drive(inst: Instance, t: float) -> None:
    if inst.name == "vsphs_plant":
        inst.set(pump_speed_cmd=3000.0 * math.sin(2 * math.pi * 0.5 * t) + 300.0)
    elif inst.name == "vsphs_controller":
        inst.set(angle_meas=0.0872665 + 0.05 * math.sin(3 * t), angle_ref=0.0872665 + 0.1 * t,
                 angle_ref_der=0.1)


def outputs(inst: Instance) -> list[float]:
    names = [v.name for v in inst.md.modelVariables
             if v.causality == "output" and v.type == "Real"]
    return inst.get_reals(names)


def run(inst: Instance, t0: float, n: int, h: float = 1e-3) -> list[list[float]]:
    rows = []
    for k in range(n):
        t = t0 + k * h
        drive(inst, t)
        inst.slave.doStep(t, h)
        rows.append(outputs(inst))
    return rows


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmpy_validation_reports_nothing(name):
    assert validate_fmu(str(fmu_path(name))) == []


@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_real_declares_a_defined_unit(name):
    _, md = unzipped(name)
    defined = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        if v.type == "Real":
            assert v.unit in defined, f"{v.name} has unit {v.unit!r}, not among {defined}"
    assert re.fullmatch(r"\{[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}\}",
                        md.guid)


def test_guids_differ_between_fmus():
    assert len({unzipped(n)[1].guid for n in FMU_NAMES}) == len(FMU_NAMES)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_binary_exports_exactly_the_fmi2_functions(name):
    if shutil.which("nm") is None:
        pytest.skip("nm (binutils) not installed")
    directory, md = unzipped(name)
    so = f"{directory}/binaries/linux64/{md.coSimulation.modelIdentifier}.so"
    out = subprocess.run(["nm", "-D", "--defined-only", so], capture_output=True, text=True,
                         check=True).stdout
    symbols = {line.split()[-1] for line in out.splitlines() if line.split()[1] in "TtDdBb"}
    assert symbols == FMI2_FUNCTIONS | (FMI2_ME_FUNCTIONS if md.modelExchange else set())


@pytest.mark.parametrize("name", FMU_NAMES)
def test_source_fmu_lists_every_c_file_it_ships(name):
    directory, md = unzipped(name)
    shipped = {p.name for p in Path(directory, "sources").glob("*.c")}
    listed = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert sorted(listed) == sorted(shipped)


def test_wrong_guid_is_refused_with_both_guids_in_the_log():
    """Through fmpy, as a user's master: fmi2Instantiate with a wrong GUID fails, and the
    logger received one message naming the GUID expected and the GUID given."""
    directory, md = unzipped("vsphs_reference")
    wrong = "{00000000-0000-0000-0000-000000000000}"
    slave = FMU2Slave(guid=wrong, unzipDirectory=directory,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="wrong_guid")
    log = LogBook("wrong_guid", maxlen=100)
    callbacks = log_callbacks(log)
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave.instantiate(callbacks=callbacks)
    errors = [m for status, _c, m in log.messages if status >= 3]  # fmi2Error
    assert errors == [f"fmi2Instantiate: expected GUID {md.guid} but was {wrong}."], \
        list(log.messages)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_do_step_before_initialization_is_an_illegal_call(name):
    inst = Instance(name)
    with pytest.raises(FMICallException):
        inst.slave.doStep(0.0, 1e-3)
    assert ("Illegal call sequence: fmi2DoStep called in state Instantiated; allowed: "
            "StepComplete." in inst.last_error())
    # the instance is intact: it still initializes and steps
    inst.init()
    run(inst, 0.0, 3)
    inst.free()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_communication_point_mismatch_names_both_times(name):
    inst = Instance(name).init()
    inst.slave.doStep(0.0, 1e-3)
    state = inst.slave.getFMUstate()
    with pytest.raises(FMICallException):
        inst.slave.doStep(0.5, 1e-3)
    assert "expected currentCommunicationPoint = 0.001 but was 0.5" in inst.last_error()
    with pytest.raises(FMICallException):  # the refusal moved the instance to the Error state
        inst.slave.doStep(1e-3, 1e-3)
    assert "fmi2DoStep called in state Error" in inst.last_error()
    inst.slave.setFMUstate(state)  # FMI 2.0 section 2.1.3: recover from a stored state
    inst.slave.freeFMUstate(state)
    inst.slave.doStep(1e-3, 1e-3)  # the instance's time was unchanged by the refused call
    inst.free()


def test_variable_steps_end_exactly_at_t_plus_h():
    # the reference's outputs are a function of time alone: after steps of uneven length
    # they must equal the trajectory at exactly the sum of the steps
    inst = Instance("vsphs_reference").init(shape=4, amplitude=1.0, omega=7.0, offset=0.0)
    t = 0.0
    for h in (1e-4, 3.7e-4, 1.3e-3, 0.25, 1e-7, 0.1234567):
        inst.slave.doStep(t, h)
        t += h
        assert inst.get("angle_ref") == pytest.approx(math.sin(7.0 * t), rel=0, abs=1e-15)
    inst.free()


def test_fixed_parameter_cannot_change_after_initialization():
    inst = Instance("vsphs_plant").init()
    with pytest.raises(FMICallException):
        inst.set(J_A=0.2)
    assert "cannot set J_A: it is a fixed parameter" in inst.last_error()
    inst.free()


def test_output_cannot_be_set():
    inst = Instance("vsphs_controller")
    with pytest.raises(FMICallException):
        inst.set(pump_speed_cmd=1.0)
    assert "cannot set pump_speed_cmd: it is an output" in inst.last_error()
    inst.free()


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_refused_by_name(value):
    inst = Instance("vsphs_plant").init()
    with pytest.raises(FMICallException):
        inst.set(pump_speed_cmd=value)
    assert "pump_speed_cmd" in inst.last_error() and "expected a finite number" in inst.last_error()
    inst.free()


def test_rejected_tunable_parameter_is_rolled_back_and_reset_recovers():
    inst = Instance("vsphs_plant").init()
    with pytest.raises(FMICallException):
        inst.set(load_mass=-1.0)
    assert "load_mass = -1" in inst.last_error()
    assert inst.get("load_mass") == 10.0  # readable in the Error state, and unchanged
    with pytest.raises(FMICallException):
        inst.slave.doStep(0.0, 1e-3)  # the Error state allows no stepping
    inst.slave.reset()
    inst.init()
    run(inst, 0.0, 2)
    inst.free()


def test_unknown_value_reference_and_type_mismatch():
    inst = Instance("vsphs_controller").init()
    with pytest.raises(FMICallException):
        inst.slave.getReal([99999])
    assert "unknown value reference 99999" in inst.last_error()
    with pytest.raises(FMICallException):
        inst.slave.getReal([inst.vr("mode")])
    assert "mode (vr 100) is of type Integer, not Real" in inst.last_error()
    inst.free()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_reset_returns_to_the_just_instantiated_state(name):
    fresh = Instance(name).init()
    expected = run(fresh, 0.0, 20)
    fresh.free()
    inst = Instance(name).init()
    run(inst, 0.0, 35)
    inst.slave.reset()
    inst.init()
    assert run(inst, 0.0, 20) == expected
    inst.free()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_serialized_state_continues_bit_identically_in_another_instance(name):
    a = Instance(name, instance_name="a").init()
    run(a, 0.0, 250)
    state = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(state)
    a.slave.freeFMUstate(state)

    b = Instance(name, instance_name="b")  # only instantiated: the state brings the rest
    state_b = b.slave.deSerializeFMUstate(blob)
    b.slave.setFMUstate(state_b)
    b.slave.freeFMUstate(state_b)
    assert run(b, 0.25, 300) == run(a, 0.25, 300)
    a.free()
    b.free()


@pytest.mark.parametrize("corrupt, reason", [
    (lambda blob: blob[: len(blob) // 2], "size differs"),
    (lambda blob: b"X" + blob[1:], "not a serialized state of this project"),
    (lambda blob: blob[:8] + b"\x63" + blob[9:], "serialization version differs"),
])
def test_bad_serialized_state_is_refused(corrupt, reason):
    a = Instance("vsphs_plant").init()
    state = a.slave.getFMUstate()
    blob = bytes(a.slave.serializeFMUstate(state))
    with pytest.raises(FMICallException):
        a.slave.deSerializeFMUstate(corrupt(blob))
    assert reason in a.last_error()
    a.free()


def test_state_of_another_fmu_is_refused():
    ctl = Instance("vsphs_controller").init()
    state = ctl.slave.getFMUstate()
    blob = bytes(ctl.slave.serializeFMUstate(state))
    plant = Instance("vsphs_plant")
    with pytest.raises(FMICallException):
        plant.slave.deSerializeFMUstate(blob)
    assert "differs" in plant.last_error()
    ctl.free()
    plant.free()


def test_instances_in_one_process_are_independent():
    # two instances of one loaded library, interleaved with different inputs, against each
    # run alone: any shared mutable state would make them differ
    alone = []
    for amplitude in (1000.0, -2000.0):
        inst = Instance("vsphs_plant").init()
        rows = []
        for k in range(200):
            inst.set(pump_speed_cmd=amplitude)
            inst.slave.doStep(k * 1e-3, 1e-3)
            rows.append(outputs(inst))
        alone.append(rows)
        inst.free()
    a, b = Instance("vsphs_plant").init(), Instance("vsphs_plant").init()
    together = [[], []]
    for k in range(200):
        for inst, amplitude, rows in ((a, 1000.0, together[0]), (b, -2000.0, together[1])):
            inst.set(pump_speed_cmd=amplitude)
            inst.slave.doStep(k * 1e-3, 1e-3)
            rows.append(outputs(inst))
    assert together == alone
    a.free()
    b.free()


def test_instances_in_threads_match_sequential_runs():
    """Four plant instances stepped concurrently, each on its own pump profile (amplitudes
    1000 to 4000 rad/s, phases apart), equal their sequential runs bit for bit; the profiles
    give four different trajectories, so an instance reading another's values would show."""
    def profile(i: int, t: float) -> float:
        return 1000.0 * (i + 1) * math.sin(2 * math.pi * 0.5 * t + i) + 300.0 * i

    def job(inst, i, out):
        for k in range(300):
            t = k * 1e-3
            inst.set(pump_speed_cmd=profile(i, t))
            inst.slave.doStep(t, 1e-3)
            out.append(outputs(inst))

    sequential = []
    for i in range(4):
        inst = Instance("vsphs_plant").init()
        rows: list[list[float]] = []
        job(inst, i, rows)
        sequential.append(rows)
        inst.free()
    assert all(sequential[i][-1] != sequential[j][-1] for i in range(4) for j in range(i))
    instances = [Instance("vsphs_plant", instance_name=f"t{i}").init() for i in range(4)]
    results: list[list[list[float]]] = [[] for _ in instances]
    threads = [threading.Thread(target=job, args=(inst, i, r))
               for i, (inst, r) in enumerate(zip(instances, results))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert results == sequential
    for inst in instances:
        inst.free()


def test_debug_logging_categories():
    inst = Instance("vsphs_reference", logging_on=True)
    inst.slave.setDebugLogging(True, ["logCalls"])
    inst.init()
    inst.slave.doStep(0.0, 1e-3)
    assert any(m == "fmi2DoStep" for _s, c, m in inst.messages if c == "logCalls")
    with pytest.raises(FMICallException):
        inst.slave.setDebugLogging(True, ["noSuchCategory"])
    assert 'unknown log category "noSuchCategory"' in inst.last_error()
    inst.free()


def test_capabilities_declared_false_answer_with_an_error():
    inst = Instance("vsphs_plant").init()
    with pytest.raises(FMICallException):
        inst.slave.getDirectionalDerivative([inst.vr("angle")], [inst.vr("pump_speed_cmd")], [1.0])
    assert "providesDirectionalDerivative = false" in inst.last_error()
    inst.free()


def test_outputs_are_available_in_initialization_mode():
    inst = Instance("vsphs_plant")
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    inst.set(load_mass=12.0)
    p1, p2 = inst.get_reals(["p1", "p2"])
    # equilibrium initialization: D_A*(p1 - p2) = m*g*r_d
    assert np.isclose(5.8442e-6 * (p1 - p2), 12.0 * 9.81 * 0.05, rtol=1e-12)
    inst.slave.exitInitializationMode()
    inst.free()
