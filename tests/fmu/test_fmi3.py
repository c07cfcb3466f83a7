"""The FMI 3.0 builds of the three FMUs (build/fmi3/, `make fmus`): from the same sources and
variable tables as the FMI 2.0 ones, so a closed loop of them must equal the FMI 2.0 loop to the
last bit; they validate with fmpy, carry both platform tuples, follow FMI 3.0's state machine and
types, and keep the FMU state rules of FMI 2.0 (integrity checks on deserialization)."""
from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

NAMES = ("vsphs_reference", "vsphs_controller", "vsphs_plant")


@pytest.fixture(scope="module")
def fmi3_dir(fmu_dir: Path) -> Path:
    d = fmu_dir / "fmi3"
    missing = [n for n in NAMES if not (d / f"{n}.fmu").is_file()]
    if missing:
        pytest.skip(f"FMI 3.0 FMUs not built: {missing} missing in {d} (run `make fmus`)")
    return d


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validates_fmi3_fmu(fmi3_dir, name):
    assert validate_fmu(str(fmi3_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", NAMES)
def test_same_variables_and_units_as_fmi2(fmu_dir, fmi3_dir, name):
    """One table, two descriptions: every FMI 2.0 variable appears in FMI 3.0 with the same value
    reference, causality, variability, start and unit, Real as Float64, Integer as Int32, and
    an enumerated Integer (FMI 2.0 writes those as Integers with their type's items in
    TypeDefinitions) as an FMI 3.0 Enumeration of a type with the same items."""
    md2 = read_model_description(str(fmu_dir / f"{name}.fmu"))
    md3 = read_model_description(str(fmi3_dir / f"{name}.fmu"))
    assert md3.fmiVersion == "3.0"
    v3 = {v.name: v for v in md3.modelVariables}
    assert v3["time"].causality == "independent"
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    items = lambda md: {t.name: [(i.name, int(i.value)) for i in t.items] for t in md.typeDefinitions
                        if getattr(t, "type", None) == "Enumeration" or t.items}
    assert items(md3) == items(md2)
    for v in md2.modelVariables:
        w = v3[v.name]
        want = "Enumeration" if w.declaredType is not None and w.declaredType.name in items(md3) \
            else types[v.type]
        assert (w.valueReference, w.causality, w.variability, str(w.start), w.unit, w.type) == \
            (v.valueReference, v.causality, v.variability, str(v.start), v.unit, want), v.name
    assert len(md3.modelVariables) == len(md2.modelVariables) + 1  # + time
    assert md3.instantiationToken != md2.guid  # a state of one cannot be restored in the other
    assert {o.variable.name for o in md3.outputs} == {o.variable.name for o in md2.outputs}


@pytest.mark.parametrize("name", NAMES)
def test_carries_the_platform_tuples(fmi3_dir, name):
    """x86_64-linux always; x86_64-windows (mingw-w64) and aarch64-linux (gcc-aarch64-linux-gnu)
    when their cross-compilers are installed, which CI requires; the sources and their build
    description always."""
    with zipfile.ZipFile(fmi3_dir / f"{name}.fmu") as zf:
        names = zf.namelist()
    binaries = sorted(n for n in names if n.startswith("binaries/") and not n.endswith("/"))
    want = [f"binaries/x86_64-linux/{name}.so"]
    if any(n.startswith("binaries/x86_64-windows/") for n in binaries) or os.environ.get("CI"):
        want.append(f"binaries/x86_64-windows/{name}.dll")
    if any(n.startswith("binaries/aarch64-linux/") for n in binaries) or os.environ.get("CI"):
        want.append(f"binaries/aarch64-linux/{name}.so")
    assert binaries == sorted(want)
    assert "sources/buildDescription.xml" in names


class Loop:
    """Gauss-Seidel closed loop (docs/engine.md) over the three FMUs of one FMI version."""

    def __init__(self, folder: Path, fmi3: bool,
                 plant_params: dict[str, float | bool] | None = None):
        self.fmi3 = fmi3
        self.fmus = {}
        for name in NAMES:
            path = str(folder / f"{name}.fmu")
            md = read_model_description(path)
            cls = FMU3Slave if fmi3 else FMU2Slave
            token = md.instantiationToken if fmi3 else md.guid
            f = cls(guid=token, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            vr = {v.name: v.valueReference for v in md.modelVariables}
            f.instantiate()
            if fmi3:
                f.enterInitializationMode(startTime=0.0)
            else:
                f.setupExperiment(startTime=0.0)
                f.enterInitializationMode()
            if name == "vsphs_plant" and plant_params:
                reals = {k: v for k, v in plant_params.items() if not isinstance(v, bool)}
                flags = {k: v for k, v in plant_params.items() if isinstance(v, bool)}
                if reals:
                    self._set(f, [vr[k] for k in reals], list(reals.values()))
                if flags:
                    f.setBoolean([vr[k] for k in flags], list(flags.values()))
            f.exitInitializationMode()
            self.fmus[name] = (f, vr)

    def _get(self, f, vrs):
        return f.getFloat64(vrs) if self.fmi3 else f.getReal(vrs)

    def _set(self, f, vrs, values):
        return f.setFloat64(vrs, values) if self.fmi3 else f.setReal(vrs, values)

    def run(self, t_end: float, h: float = 1e-3) -> np.ndarray:
        (R, rv), (C, cv), (P, pv) = (self.fmus[n] for n in NAMES)
        rows = []
        for k in range(int(round(t_end / h))):
            t = k * h
            ref = self._get(R, [rv["angle_ref"], rv["angle_ref_der"]])
            y = self._get(P, [pv["angle_meas"]])
            self._set(C, [cv["angle_meas"], cv["angle_ref"], cv["angle_ref_der"]], [y[0], *ref])
            C.doStep(t, h)
            u = self._get(C, [cv["pump_speed_cmd"]])
            self._set(P, [pv["pump_speed_cmd"]], u)
            P.doStep(t, h)
            R.doStep(t, h)
            rows.append([t + h, *u, *self._get(P, [pv[s] for s in ("angle", "velocity", "p1", "p2", "pump_energy")])])
        return np.array(rows)

    def free(self):
        for f, _ in self.fmus.values():
            f.terminate()
            f.freeInstance()


def test_fmi3_closed_loop_equals_fmi2_loop_bit_for_bit(fmu_dir, fmi3_dir):
    """Case 1's first 4 s (start transient, first valve openings) with the default parameters:
    the same C code behind both interfaces, so every sample must be identical, not just close."""
    loops = [Loop(fmu_dir, False), Loop(fmi3_dir, True)]
    a, b = (lp.run(4.0) for lp in loops)
    for lp in loops:
        lp.free()
    assert a.shape == (4000, 7)
    assert np.abs(a[:, 2]).max() > 0.1  # the actuator moved
    assert np.array_equal(a, b)


def _slave(fmi3_dir: Path, name: str, **kw) -> tuple[FMU3Slave, dict[str, int], object]:
    path = str(fmi3_dir / f"{name}.fmu")
    md = read_model_description(path)
    f = FMU3Slave(guid=md.instantiationToken, unzipDirectory=extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name, **kw)
    return f, {v.name: v.valueReference for v in md.modelVariables}, md


def test_do_step_output_arguments(fmi3_dir):
    """fmi3DoStep reports no event, no termination, no early return and lastSuccessfulTime =
    t + h; a step from the wrong time is refused and the instance goes to the error state."""
    f, vr, _ = _slave(fmi3_dir, "vsphs_plant")
    f.instantiate()
    f.enterInitializationMode(startTime=0.0)
    f.exitInitializationMode()
    event, terminate, early, last = f.doStep(0.0, 0.01)
    assert (event, terminate, early, last) == (False, False, False, 0.01)
    with pytest.raises(FMICallException):
        f.doStep(0.5, 0.01)
    with pytest.raises(FMICallException):  # Error state: no more steps
        f.doStep(0.01, 0.01)
    f.freeInstance()


def test_illegal_call_sequence_is_refused(fmi3_dir):
    """A call in the wrong state returns fmi3Error with "Illegal call sequence" and the states
    in which it is allowed (here: fmi3DoStep before initialization)."""
    f, vr, _ = _slave(fmi3_dir, "vsphs_controller")
    messages = []
    f.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    with pytest.raises(FMICallException):
        f.doStep(0.0, 1e-3)
    assert any("Illegal call sequence: fmi3DoStep called in state Instantiated; allowed: StepMode"
               in m for m in messages), messages
    f.enterInitializationMode(startTime=0.0)  # the refusal left the instance as it was
    f.exitInitializationMode()
    f.doStep(0.0, 1e-3)
    f.freeInstance()


def test_types_int32_boolean_and_fixed_parameters(fmi3_dir):
    """Int32 and Boolean variables are reached through their own FMI 3.0 calls, a Float64 call
    on an Int32 variable is refused, and a fixed parameter cannot change in step mode."""
    f, vr, _ = _slave(fmi3_dir, "vsphs_plant")
    f.instantiate()
    f.enterInitializationMode(startTime=0.0)
    assert f.getInt32([vr["encoder_ppr"]]) == [5000]
    assert f.getBoolean([vr["init_equilibrium"]]) == [True]
    f.setInt32([vr["encoder_ppr"]], [0])
    f.exitInitializationMode()
    f.doStep(0.0, 1e-3)
    angle, meas = f.getFloat64([vr["angle"], vr["angle_meas"]])
    assert angle == meas  # quantization off
    with pytest.raises(FMICallException):
        f.setFloat64([vr["J_A"]], [0.2])
    f.freeInstance()
    f, vr, _ = _slave(fmi3_dir, "vsphs_plant")
    f.instantiate()
    f.enterInitializationMode(startTime=0.0)
    with pytest.raises(FMICallException):
        f.getFloat64([vr["encoder_ppr"]])
    f.freeInstance()


def test_enumerations_are_int64(fmi3_dir):
    """FMI 3.0 reads and writes an Enumeration with fmi3Get/SetInt64 only; a value that is not
    an item of its type is refused by name, Int32 on it is refused."""
    f, vr, _ = _slave(fmi3_dir, "vsphs_controller")
    f.instantiate()
    f.enterInitializationMode(startTime=0.0)
    assert f.getInt64([vr["mode"]]) == [1]
    f.setInt64([vr["mode"]], [3])
    assert f.getInt64([vr["mode"]]) == [3]
    f.exitInitializationMode()
    f.freeInstance()
    for call in (lambda f: f.setInt64([vr["mode"]], [4]), lambda f: f.getInt32([vr["mode"]])):
        f, vr, _ = _slave(fmi3_dir, "vsphs_controller")
        f.instantiate()
        f.enterInitializationMode(startTime=0.0)
        with pytest.raises(FMICallException):
            call(f)
        f.freeInstance()


def test_fmu_state_round_trip_and_integrity(fmi3_dir):
    """A serialized state restores the plant to the same trajectory bit for bit; bytes of
    another size, a corrupted header, or a state of another FMU are refused."""
    f, vr, _ = _slave(fmi3_dir, "vsphs_plant")
    f.instantiate()
    f.enterInitializationMode(startTime=0.0)
    f.exitInitializationMode()
    f.setFloat64([vr["pump_speed_cmd"]], [2000.0])
    for k in range(100):
        f.doStep(k * 1e-3, 1e-3)
    blob = f.serializeFMUState(f.getFMUState())
    run = []
    for k in range(100, 200):
        f.doStep(k * 1e-3, 1e-3)
        run.append(f.getFloat64([vr["angle"], vr["p1"], vr["p2"]]))
    f.setFMUState(f.deserializeFMUState(blob))
    again = []
    for k in range(100, 200):
        f.doStep(k * 1e-3, 1e-3)
        again.append(f.getFloat64([vr["angle"], vr["p1"], vr["p2"]]))
    assert again == run
    for bad in (blob[:-1], b"X" + blob[1:]):
        with pytest.raises(FMICallException):
            f.deserializeFMUState(bad)
        f.reset()  # the refusal moved the instance to the error state
    f.freeInstance()
    g, _, _ = _slave(fmi3_dir, "vsphs_reference")
    g.instantiate()
    with pytest.raises(FMICallException):
        g.deserializeFMUState(blob)
    g.freeInstance()


def test_model_exchange_is_refused_by_the_controller(fmi3_dir):
    path = str(fmi3_dir / "vsphs_controller.fmu")
    md = read_model_description(path)
    assert md.modelExchange is None
    f = FMU3Model(guid=md.instantiationToken, unzipDirectory=extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
    with pytest.raises(Exception):
        f.instantiate()
