"""The interface facts of the variable tables (fmu/*/variables.def) as importers see them: every
parameter and input declares its range, enumerated parameters declare their items, and the FMUs
enforce both (docs/fmi-interface-rules.md)."""
from __future__ import annotations

from ctypes import c_int

import pytest
from fmpy import read_model_description

from fmi_harness import FMU_NAMES, fmu_path
from fmi_raw import ERROR, OK, WARNING, Raw, vr_array
from vsphs.study.paper import CONTROLLERS, controller_mode, controller_name

ENUMERATIONS = {
    ("vsphs_controller", "mode"): ("ControllerMode", {"DESO-OFRBC": 1, "SESO-OFRBC": 2, "VF-PID": 3}),
    ("vsphs_controller", "discretization"): ("ObserverDiscretization", {
        "reference_euler": 1, "euler_substeps": 2, "linearly_implicit": 3, "rosenbrock2": 4}),
    ("vsphs_reference", "shape"): ("TrajectoryShape", {"paper": 1, "smooth_step": 2, "ramp": 3,
                                                       "sine": 4, "chirp": 5}),
}


def raw_description(name: str):
    """fmpy's description as written (Enumerations still typed Enumeration)."""
    return read_model_description(str(fmu_path(name)))


@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_parameter_and_input_declares_its_range(name):
    md = raw_description(name)
    for v in md.modelVariables:
        if v.causality not in ("parameter", "input") or v.type == "Boolean":
            continue
        if v.type == "Enumeration":
            assert v.declaredType is not None and v.declaredType.items, v.name
            continue
        assert v.min is not None and v.max is not None, f"{name}.{v.name} has no min/max"
        lo, hi = float(v.min), float(v.max)
        assert lo <= float(v.start) <= hi, (v.name, lo, v.start, hi)


@pytest.mark.parametrize("key", sorted(ENUMERATIONS))
def test_enumerated_parameters_declare_their_items(key):
    """FMI 2.0: the enumeration type and its items are in TypeDefinitions; the variable is an
    Integer whose min and max are the smallest and largest item and whose description names the
    type (fmu/common/md_gen.c says why: libcosim cannot set Enumeration variables)."""
    name, var = key
    type_name, items = ENUMERATIONS[key]
    md = raw_description(name)
    [t] = [t for t in md.typeDefinitions if t.name == type_name]
    assert t.type == "Enumeration"
    assert {i.name: int(i.value) for i in t.items} == items
    v = next(v for v in md.modelVariables if v.name == var)
    assert v.type == "Integer" and f"(enumeration type {type_name})" in v.description
    assert (int(v.min), int(v.max)) == (min(items.values()), max(items.values()))


def test_python_reads_the_controller_names_from_the_enumeration():
    md = raw_description("vsphs_controller")
    items = {i.name: int(i.value) for t in md.typeDefinitions if t.name == "ControllerMode"
             for i in t.items}
    assert {long: mode for mode, long in CONTROLLERS.values()} == items
    assert controller_mode("deso") == 1 and controller_name(3, True) == "VF-PID"
    with pytest.raises(ValueError):
        controller_mode(4)


def set_integer(inst: Raw, var: str, value: int) -> int:
    return inst.SetInteger(vr_array(inst.vr(var)), 1, (c_int * 1)(value))


@pytest.mark.parametrize("name, var, value, fragment", [
    ("vsphs_plant", "encoder_ppr", -1, "encoder_ppr = -1: expected a value in [0, 10000000]"),
    ("vsphs_plant", "encoder_ppr", 2**31 - 1, "encoder_ppr = 2147483647: expected a value in"),
    ("vsphs_controller", "observer_substeps", -1, "observer_substeps = -1: expected a value in [0, 1000]"),
    ("vsphs_controller", "mode", 4, "mode = 4: expected one of the items of ControllerMode: "
                                    "1 (DESO-OFRBC), 2 (SESO-OFRBC) or 3 (VF-PID)"),
    ("vsphs_controller", "mode", 0, "mode = 0: expected one of the items"),
    ("vsphs_reference", "shape", 6, "shape = 6: expected one of the items of TrajectoryShape"),
    ("vsphs_reference", "shape", -2**31, "shape = -2147483648"),
])
def test_integers_outside_their_range_are_refused_at_set_time(name, var, value, fragment):
    """fmi2SetInteger refuses the value itself (not a later step), names variable, value and the
    declared range or items, moves to Error and keeps the old value."""
    inst = Raw(name)
    before = (c_int * 1)()
    assert inst.GetInteger(vr_array(inst.vr(var)), 1, before) == ERROR  # not readable yet
    assert set_integer(inst, var, value) == ERROR
    assert fragment in inst.last_error(), inst.last_error()
    assert inst.state_name() == "Error"
    inst.free()


def test_every_declared_item_is_accepted():
    for (name, var), (_t, items) in ENUMERATIONS.items():
        for value in items.values():
            inst = Raw(name)
            assert set_integer(inst, var, value) == OK
            assert inst.SetupExperiment(0, 0.0, 0.0, 0, 0.0) == OK
            assert inst.EnterInitializationMode() == OK
            out = (c_int * 1)()
            st = inst.GetInteger(vr_array(inst.vr(var)), 1, out)  # Warning: the Euler step note
            assert st in (OK, WARNING) and out[0] == value
            inst.free()


@pytest.mark.parametrize("value", (2, -7, 255, -2**31))
def test_booleans_are_stored_as_true_or_false(value):
    """FMI 2.0 has fmi2True = 1 and fmi2False = 0: any other nonzero value means true and is
    stored as 1, so fmi2GetBoolean never returns 2 or -7."""
    inst = Raw("vsphs_plant")
    vr = vr_array(inst.vr("init_equilibrium"))
    assert inst.SetBoolean(vr, 1, (c_int * 1)(value)) == OK
    assert inst.SetupExperiment(0, 0.0, 0.0, 0, 0.0) == OK
    assert inst.EnterInitializationMode() == OK
    out = (c_int * 1)()
    assert inst.GetBoolean(vr, 1, out) == OK and out[0] == 1
    assert inst.SetBoolean(vr, 1, (c_int * 1)(0)) == OK
    assert inst.GetBoolean(vr, 1, out) == OK and out[0] == 0
    inst.free()


def test_input_beyond_its_declared_range_is_refused_naming_it():
    """tau_ext = 1e30 is refused at the step with the input's name and range, not
    with an integrator message that names neither."""
    inst = Raw("vsphs_plant").initialize()
    assert inst.set_real("tau_ext", 1e30) == OK  # Reals are range-checked where they act
    assert inst.DoStep(0.0, 1e-3, 1) == ERROR
    assert "tau_ext = 1e+30: expected a value in [-1000000, 1000000]" in inst.last_error()
    inst.free()
