"""Bad input of every kind, on all three FMUs: NaN, Inf and absurd values for every input and
parameter, unknown value references, wrong array sizes, NULL pointers, wrong GUIDs, odd
resource locations and missing callbacks. Each gives a clear fmi2Error with a logged reason
(or, for a pump command beyond w_max, the clipping docs/model.md prescribes, with a logged
warning), and no output ever becomes NaN or infinite, whatever was refused or accepted.

Called through ctypes (tests/fmi_raw.py), as a C importer would call the FMUs.
"""
from __future__ import annotations

import math
from ctypes import Structure, byref, c_char, c_char_p, c_double, c_int, c_void_p

import pytest

from fmi_harness import FMU_NAMES, unzipped
from fmi_raw import CO_SIMULATION, ERROR, MODEL_EXCHANGE, OK, WARNING, Raw, vr_array

NON_FINITE = (math.nan, math.inf, -math.inf)
# Finite but absurd: every Real parameter refuses +-1e300 by name; the others may be accepted
# where they are physical (a friction of 1e-300 N*m is merely small).
ABSURD_REAL = (1e300, -1e300, 1e30, -1e30, 1e-300, -1e-300, 0.0, -1.0)
ABSURD_INT = (-2**31, -1, 0, 7, 2**31 - 1)
MUST_REFUSE = (1e300, -1e300)

# A typical input for each FMU while stepping (the reference has none).
TYPICAL = {"vsphs_plant": {"pump_speed_cmd": 2600.0},
           "vsphs_controller": {"angle_meas": 0.1, "angle_ref": 0.12, "angle_ref_der": 0.05},
           "vsphs_reference": {}}


def variables(name: str, causality: str, type_: str = "Real") -> list[str]:
    _, md = unzipped(name)
    return [v.name for v in md.modelVariables if v.causality == causality and v.type == type_]


def real_outputs(inst: Raw) -> list[str]:
    return variables(inst.name, "output")


def assert_outputs_finite(inst: Raw) -> None:
    """Every Real output is finite; fmi2GetReal is allowed (and must answer) in every state
    reached after initialization, the Error state included."""
    st, values = inst.get_reals(real_outputs(inst))
    assert st in (OK, WARNING), inst.last_error()
    bad = {n: x for n, x in zip(real_outputs(inst), values) if not math.isfinite(x)}
    assert not bad, bad


def drive(inst: Raw, steps: int = 50, h: float = 1e-3) -> list[int]:
    """Steps with typical inputs until done or an error; returns the statuses. An error comes
    with a logged reason; the outputs stay finite after every call."""
    statuses = []
    for k in range(steps):
        for var, value in TYPICAL[inst.name].items():
            assert inst.set_real(var, value) == OK, inst.last_error()
        n = len(inst.log.messages)
        st = inst.DoStep(k * h, h, 1)
        statuses.append(st)
        assert_outputs_finite(inst)
        if st >= ERROR:
            assert inst.errors_since(n), "fmi2Error without a logged reason"
            break
    return statuses


def initialize_with(name: str, var: str, value, type_: str = "Real") -> tuple[Raw, int]:
    inst = Raw(name)
    if type_ == "Real":
        assert inst.set_real(var, value) == OK, inst.last_error()
    else:  # an Integer outside its declared range is refused at once (fmi2SetInteger)
        st = inst.SetInteger(vr_array(inst.vr(var)), 1, (c_int * 1)(value))
        if st != OK:
            return inst, st
    assert inst.SetupExperiment(0, 0.0, 0.0, 0, 0.0) == OK
    assert inst.EnterInitializationMode() == OK
    return inst, inst.ExitInitializationMode()


# --------------------------------------------------------------------- NaN and Inf


@pytest.mark.parametrize("name", FMU_NAMES)
@pytest.mark.parametrize("value", NON_FINITE, ids=("nan", "inf", "-inf"))
def test_non_finite_values_are_refused_by_name(name, value):
    """fmi2SetReal refuses NaN and +-Inf for every Real parameter and input, naming it; the
    instance is then in the Error state and fmi2Reset brings it back."""
    for var in variables(name, "parameter") + variables(name, "input"):
        inst = Raw(name)
        assert inst.set_real(var, value) == ERROR
        assert f"{var} = " in inst.last_error() and "expected a finite number" in inst.last_error()
        assert inst.state_name() == "Error"
        assert inst.Reset() == OK
        inst.initialize()
        assert_outputs_finite(inst)
        inst.free()


@pytest.mark.parametrize("name", [n for n in FMU_NAMES if TYPICAL[n]])
@pytest.mark.parametrize("value", NON_FINITE, ids=("nan", "inf", "-inf"))
def test_non_finite_input_during_the_run_is_refused(name, value):
    for var in variables(name, "input"):
        inst = Raw(name).initialize()
        drive(inst, 5)
        assert inst.set_real(var, value) == ERROR
        assert var in inst.last_error()
        assert_outputs_finite(inst)
        inst.free()


# ------------------------------------------------------------------- absurd values


def reals_and_ints(name: str) -> list[tuple[str, str]]:
    return ([(v, "Real") for v in variables(name, "parameter")]
            + [(v, "Integer") for v in variables(name, "parameter", "Integer")])


@pytest.mark.parametrize("name", FMU_NAMES)
def test_absurd_parameters_are_refused_or_harmless(name):
    """For every parameter and absurd value: refused at fmi2ExitInitializationMode with a
    message naming the parameter (always so for +-1e300), or accepted, and then 50 steps either
    run or stop with a logged fmi2Error; no output is ever non-finite."""
    accepted = []
    for var, type_ in reals_and_ints(name):
        for value in (ABSURD_REAL if type_ == "Real" else ABSURD_INT):
            inst, st = initialize_with(name, var, value, type_)
            if st >= ERROR:
                msg = inst.last_error()
                assert var in msg and "expected" in msg, (var, value, msg)
                assert inst.state_name() == "Error"
            else:
                assert not (type_ == "Real" and value in MUST_REFUSE), (var, value)
                assert_outputs_finite(inst)
                drive(inst)
                accepted.append((var, value))
            assert_outputs_finite(inst)
            inst.free()
    assert accepted  # the physical ones (zero friction, tiny leakage, ...) run


@pytest.mark.parametrize("value", (1e9, -1e9, 1e6, 2e4))
def test_pump_command_beyond_w_max_is_clipped_with_a_warning(value):
    """docs/model.md: w_p = sat(u, w_max). The first step of each stretch of clipping returns
    fmi2Warning with a logged reason; the pump then runs at +-w_max. (Beyond the input's
    declared range, +-1e9 rad/s, the step is refused: test_input_beyond_its_declared_range.)"""
    inst = Raw("vsphs_plant").initialize()
    statuses = []
    for k in range(4):
        assert inst.set_real("pump_speed_cmd", value) == OK
        statuses.append(inst.DoStep(k * 1e-3, 1e-3, 1))
    assert statuses == [WARNING, OK, OK, OK], statuses
    warnings = [m for s, _c, m in inst.log.messages if s == WARNING]
    assert len(warnings) == 1 and "exceeds w_max" in warnings[0]
    assert inst.get_real("pump_speed")[1] == math.copysign(1e4, value)
    assert_outputs_finite(inst)
    inst.set_real("pump_speed_cmd", 0.0)
    assert inst.DoStep(4e-3, 1e-3, 1) == OK  # back within the limit: no message
    inst.set_real("pump_speed_cmd", value)
    assert inst.DoStep(5e-3, 1e-3, 1) == WARNING  # a new stretch warns again
    inst.free()


@pytest.mark.parametrize("name", [n for n in FMU_NAMES if TYPICAL[n]])
@pytest.mark.parametrize("value", (1e300, -1e300, 1e30, 1e-300, -1e-300, 1e5))
def test_absurd_inputs_are_refused_or_harmless(name, value):
    """An absurd finite input either steps (the plant's torque input accelerates the vane into
    its stop; the controller clips its command) or the step fails with a logged fmi2Error;
    the outputs stay finite, and the instance frees."""
    for var in variables(name, "input"):
        inst = Raw(name).initialize()
        drive(inst, 3)
        assert inst.set_real(var, value) == OK
        n = len(inst.log.messages)
        st = inst.DoStep(3e-3, 1e-3, 1)
        if st >= ERROR:
            assert inst.errors_since(n)
        assert_outputs_finite(inst)
        inst.free()


def test_controller_refuses_inputs_beyond_its_bounds():
    inst = Raw("vsphs_controller").initialize()
    drive(inst, 2)
    inst.set_real("angle_ref", 1e300)
    assert inst.DoStep(2e-3, 1e-3, 1) == ERROR
    assert "angle_ref = 1e+300: expected a value in [-10000, 10000]" in inst.last_error()
    assert_outputs_finite(inst)
    inst.free()


@pytest.mark.parametrize("name, var, value, fragment", [
    ("vsphs_plant", "load_mass", 1e30, "load_mass = 1e+30: expected a value in [0, 1000000] (its declared min and max)"),
    ("vsphs_plant", "phi_min", -3.0, "chamber 1 volume at the lower end stop"),
    ("vsphs_plant", "phi_max", -2.0, "phi_max"),
    ("vsphs_plant", "atol", 1e-300, "atol = 1e-300: expected a value in [1e-14, 1]"),
    ("vsphs_controller", "Ts", 1e-300, "Ts = 1e-300: expected a value in [1e-06, 1]"),
    ("vsphs_controller", "KP", 1e300, "KP = 1e+300"),
    ("vsphs_reference", "t_rise", 1e-300, "t_rise = 1e-300"),
    ("vsphs_reference", "omega", 1e30, "omega = 1e+30: expected a value in [0, 1000000]"),
])
def test_range_checks_name_the_parameter_and_its_range(name, var, value, fragment):
    inst, st = initialize_with(name, var, value)
    assert st == ERROR
    assert fragment in inst.last_error(), inst.last_error()
    inst.free()


def test_tunable_parameter_out_of_range_is_rolled_back():
    inst = Raw("vsphs_plant").initialize()
    drive(inst, 2)
    assert inst.set_real("load_mass", 1e30) == ERROR
    assert "load_mass" in inst.last_error()
    assert inst.get_real("load_mass") == (OK, 10.0)
    inst.free()


def test_controller_refuses_a_step_of_more_than_2e6_samples():
    """A step that would take hours of samples is refused instead of holding the importer
    (the default's 32 automatic observer sub-steps per sample count)."""
    inst = Raw("vsphs_controller").initialize()
    assert inst.DoStep(0.0, 1e5, 1) == ERROR
    assert "would need 100000000 samples of Ts = 0.001 x 32 observer sub-steps = 3.2e+09; " \
           "expected at most 2000000 per call" in inst.last_error()
    inst.free()


def test_controller_bounds_samples_times_observer_substeps():
    """The work of one call, samples x observer sub-steps, is bounded by 2e6
    (fmu/controller/model.h: at most about 0.4 s of CPU time): with 1000 sub-steps, 2000
    samples (h = 2 s) run, one more sample or h = 1000 s is refused."""
    for h, ok in ((2.0, True), (2.001, False), (1000.0, False)):
        inst = Raw("vsphs_controller")
        assert inst.SetInteger(vr_array(inst.vr("observer_substeps")), 1, (c_int * 1)(1000)) == OK
        inst.initialize()
        st = inst.DoStep(0.0, h, 1)
        if ok:
            assert st == OK, inst.last_error()
        else:
            assert st == ERROR
            assert "x 1000 observer sub-steps" in inst.last_error(), inst.last_error()
        inst.free()


@pytest.mark.parametrize("name", FMU_NAMES)
@pytest.mark.parametrize("h, fragment", [
    (0.0, "expected communicationStepSize > 0"), (-1e-3, "expected communicationStepSize > 0"),
    (math.nan, "expected communicationStepSize > 0"), (math.inf, "expected communicationStepSize > 0"),
])
def test_bad_step_sizes_are_refused(name, h, fragment):
    inst = Raw(name).initialize()
    assert inst.DoStep(0.0, h, 1) == ERROR
    assert fragment in inst.last_error()
    inst.free()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_a_step_below_the_time_resolution_is_refused(name):
    """At t = 1e20 s a step of 1 ms does not advance the time: refused rather than looping."""
    inst = Raw(name).initialize(start=1e20)
    assert inst.DoStep(1e20, 1e-3, 1) == ERROR
    assert "below the resolution" in inst.last_error()
    inst.free()


@pytest.mark.parametrize("args", [
    (0, 0.0, math.nan, 0, 0.0), (0, 0.0, math.inf, 0, 0.0), (0, 0.0, 1.0, 1, 0.5),
    (0, 0.0, 0.0, 1, math.nan),
])
def test_bad_experiment_times_are_refused(args):
    inst = Raw("vsphs_reference")
    assert inst.SetupExperiment(*args) == ERROR
    assert "expected finite startTime <= stopTime" in inst.last_error()
    assert inst.Reset() == OK
    inst.initialize()
    inst.free()


# --------------------------------------------------------- references and arrays


@pytest.mark.parametrize("name", FMU_NAMES)
def test_unknown_value_references_are_refused(name):
    inst = Raw(name).initialize()
    for fn, buf in (("GetReal", c_double), ("SetReal", c_double), ("GetInteger", c_int),
                    ("SetInteger", c_int), ("GetBoolean", c_int), ("SetBoolean", c_int)):
        assert inst.Reset() == OK
        inst.initialize()
        assert getattr(inst, fn)(vr_array(4000000000), 1, (buf * 1)()) == ERROR
        assert "unknown value reference 4000000000" in inst.last_error()
    for fn in ("GetString", "SetString"):
        assert inst.Reset() == OK
        inst.initialize()
        assert getattr(inst, fn)(vr_array(1), 1, (c_char_p * 1)()) == ERROR
        assert "no String variables" in inst.last_error()
    inst.free()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_empty_arrays_may_be_null_and_nonempty_may_not(name):
    """nvr = 0 with NULL arrays is a valid call (FMI 2.0.x section 2.1.7); NULL arrays with
    nvr > 0 are refused."""
    inst = Raw(name).initialize()
    for fn in ("GetReal", "GetInteger", "GetBoolean", "GetString", "SetReal", "SetInteger",
               "SetBoolean", "SetString"):
        assert getattr(inst, fn)(None, 0, None) == OK, fn
    out = variables(name, "output")[0]
    for vr, values in ((None, (c_double * 1)()), (vr_array(inst.vr(out)), None)):
        assert inst.Reset() == OK
        inst.initialize()
        assert inst.GetReal(vr, 1, values) == ERROR
        assert "NULL array with nvr = 1" in inst.last_error()
    inst.free()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_getter_writes_exactly_nvr_values(name):
    """Arrays longer than nvr: only the first nvr values are written, the rest stays as the
    caller left it; a refused call (an unknown reference among them) writes none."""
    inst = Raw(name).initialize()
    outs = real_outputs(inst)
    vrs = vr_array(*[inst.vr(n) for n in outs], 4000000000)
    buf = (c_double * (len(outs) + 3))(*([-7.0] * (len(outs) + 3)))
    assert inst.GetReal(vrs, 2, buf) == OK
    assert list(buf)[2:] == [-7.0] * (len(outs) + 1)
    buf = (c_double * (len(outs) + 1))(*([-7.0] * (len(outs) + 1)))
    assert inst.GetReal(vrs, len(outs) + 1, buf) == ERROR
    assert list(buf) == [-7.0] * (len(outs) + 1)
    inst.free()


def test_setter_with_a_bad_reference_changes_nothing():
    inst = Raw("vsphs_plant")
    vrs = vr_array(inst.vr("load_mass"), inst.vr("B"), 4000000000)
    assert inst.SetReal(vrs, 3, (c_double * 3)(20.0, 60.0, 1.0)) == ERROR
    assert inst.Reset() == OK
    inst.initialize()
    assert inst.get_reals(["load_mass", "B"]) == (OK, [10.0, 50.0])
    inst.free()


# ------------------------------------------------------------------ instantiation


@pytest.mark.parametrize("name", FMU_NAMES)
@pytest.mark.parametrize("guid", ["{00000000-0000-0000-0000-000000000000}", "", "garbage"])
def test_wrong_guid_is_refused_with_both_guids_logged(name, guid):
    inst = Raw(name, guid=guid)
    assert not inst.c
    _, md = unzipped(name)
    assert f"expected GUID {md.guid} but was {guid}" in inst.last_error()


def test_null_guid_and_instance_name_and_model_exchange_are_refused():
    lib = Raw("vsphs_plant").lib
    # the plant and the reference carry Model Exchange too; the controller only co-simulation
    for name, kwargs, fragment in (
            ("vsphs_plant", {"instance_name": None}, "instanceName is missing"),
            ("vsphs_plant", {"instance_name": b""}, "instanceName is missing"),
            ("vsphs_controller", {"fmu_type": MODEL_EXCHANGE}, "fmi2ModelExchange"),
            ("vsphs_plant", {"fmu_type": 7}, "fmuType is unknown (7)")):
        inst = Raw(name, **kwargs)
        assert not inst.c and fragment in inst.last_error(), inst.last_error()
    inst = Raw("vsphs_plant")
    assert lib.fmi2Instantiate(b"x", CO_SIMULATION, None, None,
                               byref(inst._callbacks), 0, 0) is None
    assert "but was (null)" in inst.last_error()
    inst.free()


@pytest.mark.parametrize("resource", [None, b"", b"file:///does/not/exist", b"\xff\xfe not a URI"])
def test_any_resource_location_is_accepted(resource):
    """The FMUs read no resources, so fmuResourceLocation is never looked at: NULL, empty, a
    missing folder or garbage all instantiate and run."""
    for name in FMU_NAMES:
        inst = Raw(name, resource=resource)
        assert inst.c
        inst.initialize()
        drive(inst, 3)
        inst.free()


def test_missing_callbacks_are_refused():
    """Without callbacks, or without a logger, fmi2Instantiate returns NULL: there would be no
    way to report anything (FMI 2.0.x section 2.1.5 requires the logger)."""
    assert not Raw("vsphs_plant", callbacks=False).c
    inst = Raw("vsphs_plant")
    inst.free()
    cb = inst._callbacks
    saved = cb.logger
    cb.logger = type(cb.logger)()  # NULL function pointer
    try:
        assert inst.lib.fmi2Instantiate(b"x", CO_SIMULATION, inst.md.guid.encode(), None,
                                        byref(cb), 0, 0) is None
    finally:
        cb.logger = saved


class Callbacks(Structure):
    _fields_ = [("logger", c_void_p), ("allocateMemory", c_void_p), ("freeMemory", c_void_p),
                ("stepFinished", c_void_p), ("componentEnvironment", c_void_p)]


def test_half_given_memory_callbacks_fall_back_to_the_fmus_own():
    """Only allocateMemory or only freeMemory given: the FMU uses calloc/free for both, so that
    memory is never freed by the other allocator."""
    base = Raw("vsphs_plant")
    base.free()
    full = base._callbacks
    for drop in ("allocateMemory", "freeMemory"):
        cb = Callbacks(ctypes_addr(full.logger), ctypes_addr(full.allocateMemory),
                       ctypes_addr(full.freeMemory), None, None)
        setattr(cb, drop, None)
        c = base.lib.fmi2Instantiate(b"x", CO_SIMULATION, base.md.guid.encode(), None,
                                     byref(cb), 0, 0)
        assert c
        st = c_void_p()
        assert base.lib.fmi2GetFMUstate(c, byref(st)) == OK
        assert base.lib.fmi2FreeFMUstate(c, byref(st)) == OK
        base.lib.fmi2FreeInstance(c)


def ctypes_addr(fn) -> int:
    return c_void_p.from_buffer(fn).value


# ------------------------------------------------------------------ FMU states


def test_foreign_or_garbage_fmu_state_pointers_are_refused():
    """fmi2SetFMUstate with a state of another FMU, or a pointer to something else, is refused
    (each state carries a tag of its FMU)."""
    plant = Raw("vsphs_plant").initialize()
    ctl = Raw("vsphs_controller").initialize()
    s = c_void_p()
    assert ctl.GetFMUstate(byref(s)) == OK
    assert plant.SetFMUstate(s) == ERROR
    assert "not a live state of this instance" in plant.last_error()
    junk = (c_double * 4096)()
    assert plant.Reset() == OK
    assert plant.SetFMUstate(junk) == ERROR
    assert ctl.FreeFMUstate(byref(s)) == OK
    plant.free()
    ctl.free()


def test_a_freed_fmu_state_is_refused_without_reading_its_memory():
    """A state is looked up among its instance's live states by its address, never by a tag
    read through the pointer: with a freeMemory callback that keeps the block intact (as many
    allocators do, for a while), a freed state still holds its tag, and a check that read it
    would restore it. Here fmi2SetFMUstate, fmi2SerializeFMUstate and fmi2FreeFMUstate of a
    freed state are refused, and so is a live state of another instance of the same FMU."""
    from fmpy.fmi2 import fmi2CallbackFreeMemoryTYPE

    kept = []
    keep = fmi2CallbackFreeMemoryTYPE(lambda p: kept.append(p))  # freed, never released
    inst = Raw("vsphs_controller")
    inst.free()
    inst._callbacks.freeMemory = keep
    inst.c = inst.lib.fmi2Instantiate(b"x", CO_SIMULATION, inst.md.guid.encode(), None,
                                      byref(inst._callbacks), 0, 0)
    inst.initialize()
    s = c_void_p()
    assert inst.GetFMUstate(byref(s)) == OK
    freed = c_void_p(s.value)
    assert inst.FreeFMUstate(byref(s)) == OK and kept == [freed.value]
    assert inst.SetFMUstate(freed) == ERROR
    assert "not a live state of this instance (freed" in inst.last_error(), inst.last_error()
    assert inst.Reset() == OK
    buf = (c_char * 4096)()
    assert inst.SerializeFMUstate(freed, buf, 4096) == ERROR
    assert inst.Reset() == OK
    assert inst.FreeFMUstate(byref(freed)) == ERROR and len(kept) == 1  # not freed twice
    assert inst.Reset() == OK
    other = Raw("vsphs_controller").initialize()
    theirs = c_void_p()
    assert other.GetFMUstate(byref(theirs)) == OK
    inst.initialize()
    assert inst.SetFMUstate(theirs) == ERROR
    assert other.SetFMUstate(theirs) == OK
    assert other.FreeFMUstate(byref(theirs)) == OK
    other.free()
    inst.free()
