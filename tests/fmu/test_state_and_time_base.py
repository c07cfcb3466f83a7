"""FMU states and the time base of the C core (docs/fmi-interface-rules.md states the rules
these check):

- parameters restored from a serialized FMU state pass the checks of fmi2Set*/initialization;
- every single-bit flip of a serialized state is refused (CRC-32C over the whole payload);
- a tiny first step does not poison the plant integrator's step-size memory;
- after a failed or refused step the outputs are those of the last successful point;
- the controller's samples follow the start time and the steps, so a master accumulating
  t += 1e-3 never gets two samples (or none) in one step;
- currentCommunicationPoint must match to a few ulps of t or 1e-6 of the step.
"""
from __future__ import annotations

import os
import struct
import subprocess
from ctypes import byref, c_char, c_double, c_int, c_size_t, c_void_p

import pytest

from fmi_harness import REPO, unzipped
from fmi_raw import ERROR, LAST_SUCCESSFUL_TIME, OK, WARNING, Raw, crc32c, resealed, vr_array


def serialized(inst: Raw) -> bytes:
    state = c_void_p()
    assert inst.GetFMUstate(byref(state)) == OK
    size = c_size_t()
    assert inst.SerializedFMUstateSize(state, byref(size)) == OK
    buf = (c_char * size.value)()
    assert inst.SerializeFMUstate(state, buf, size) == OK
    assert inst.FreeFMUstate(byref(state)) == OK
    return bytes(buf)


def deserialize(inst: Raw, blob: bytes) -> tuple[int, c_void_p]:
    state = c_void_p()
    buf = (c_char * len(blob)).from_buffer_copy(blob)
    return inst.DeSerializeFMUstate(buf, len(blob), byref(state)), state


def initialized(name: str, reals: dict[str, float] | None = None,
                ints: dict[str, int] | None = None, steps: int = 3) -> Raw:
    inst = Raw(name)
    for var, value in (reals or {}).items():
        assert inst.set_real(var, value) == OK
    for var, value in (ints or {}).items():
        assert inst.SetInteger(vr_array(inst.vr(var)), 1, (c_int * 1)(value)) == OK
    inst.initialize()
    for k in range(steps):
        assert inst.DoStep(k * 1e-3, 1e-3, 1) in (OK, WARNING), inst.last_error()
    return inst


def offset_of(a: bytes, b: bytes, fmt: str, va, vb) -> int:
    """The one offset where blob a holds va and blob b holds vb (struct format fmt)."""
    pa, pb, n = struct.pack(fmt, va), struct.pack(fmt, vb), struct.calcsize(fmt)
    hits = [i for i in range(0, len(a) - n + 1) if a[i:i + n] == pa and b[i:i + n] == pb]
    assert len(hits) == 1, hits
    return hits[0]


# ------------------------------------------------------------ restored parameters are checked


@pytest.mark.parametrize("name, var, fmt, good, other, bad, fragment", [
    ("vsphs_plant", "load_mass", "<d", 10.0, 11.0, -1e4,
     "load_mass = -10000: expected a value in [0, 1000000]"),
    ("vsphs_plant", "J_A", "<d", 0.15, 0.16, -0.15, "J_A = -0.15: expected a value in [0, 1000000]"),
    ("vsphs_controller", "Ts", "<d", 1e-3, 5e-4, 1e-9, "Ts = 1e-09: expected a value in [1e-06, 1]"),
    ("vsphs_controller", "mode", "<i", 1, 2, 4, "mode = 4: expected one of the items of ControllerMode"),
    ("vsphs_reference", "shape", "<i", 1, 4, 9, "shape = 9: expected one of the items"),
])
def test_parameters_restored_from_a_serialized_state_pass_the_same_checks(
        name, var, fmt, good, other, bad, fragment):
    """load_mass = -1e4, J_A = -0.15 or Ts = 1e-9, refused by fmi2Set*/initialization,
    were accepted through fmi2DeSerializeFMUstate and the instance stepped. The payload is
    forged the way an attacker would: the parameter patched and the CRC recomputed."""
    kind = "int" if fmt == "<i" else "real"
    make = (lambda v: initialized(name, ints={var: v})) if kind == "int" else \
        (lambda v: initialized(name, reals={var: v}))
    a, b = make(good), make(other)
    blob_a, blob_b = serialized(a), serialized(b)
    i = offset_of(blob_a, blob_b, fmt, good, other)
    forged = resealed(blob_a[:i] + struct.pack(fmt, bad) + blob_a[i + struct.calcsize(fmt):])
    st, state = deserialize(b, forged)
    if st == OK:  # refused here or, at the latest, when it would be applied
        st = b.SetFMUstate(state)
    assert st == ERROR, f"{var} = {bad} restored"
    assert fragment in b.last_error(), b.last_error()
    # the genuine state is still accepted
    st, state = deserialize(b, blob_a)
    assert st == OK and b.SetFMUstate(state) == OK, b.last_error()
    assert b.DoStep(3e-3, 1e-3, 1) in (OK, WARNING)
    a.free()
    b.free()


# ------------------------------------------------------------------ serialized state integrity


def test_every_single_bit_flip_of_a_serialized_plant_state_is_refused():
    """of 1136 single-bit flips only the header's were refused. The state now ends
    with a CRC-32C over every byte before it, which detects every single-bit error (and every
    burst up to 32 bits); each of the 8*size flips is refused with a message, and the
    untouched state is still accepted."""
    inst = initialized("vsphs_plant", steps=20)
    blob = serialized(inst)
    assert int.from_bytes(blob[-4:], "little") == crc32c(blob[:-4])
    refused, messages = 0, set()
    for bit in range(8 * len(blob)):
        flipped = bytearray(blob)
        flipped[bit // 8] ^= 1 << (bit % 8)
        st, _ = deserialize(inst, bytes(flipped))
        if st == ERROR:
            refused += 1
            messages.add(inst.last_error().split(";")[0].split(":")[1].strip())
    print(f"{refused} of {8 * len(blob)} single-bit flips of a {len(blob)}-byte state refused;"
          f" reasons: {sorted(messages)}")
    assert refused == 8 * len(blob)
    assert any("integrity check failed" in m for m in messages), messages
    st, state = deserialize(inst, blob)
    assert st == OK and inst.SetFMUstate(state) == OK
    assert inst.DoStep(20e-3, 1e-3, 1) == OK
    inst.free()


# ------------------------------------------------------------------- the plant integrator


def test_a_tiny_first_step_does_not_poison_the_plant_integrator():
    """fmi2DoStep(0, h <= 1e-19) then fmi2DoStep(h, 1e-3) failed with "step size too
    small after 0 s of a 0.001 s step": the step-size memory of the tiny span was below the
    floor of the next one. Each step now ends where asked, and the next normal step costs a
    normal number of internal steps (fewer than 100, where the loop takes about 1 to 10)."""
    for tiny in (1e-19, 1e-25, 1e-300):
        inst = Raw("vsphs_plant").initialize()
        assert inst.set_real("pump_speed_cmd", 100.0) == OK
        assert inst.DoStep(0.0, tiny, 1) == OK, inst.last_error()
        assert inst.DoStep(tiny, 1e-3, 1) == OK, inst.last_error()
        steps = (c_int * 1)()
        assert inst.GetInteger(vr_array(inst.vr("integrator_steps")), 1, steps) == OK
        assert steps[0] < 100, steps[0]
        for k in range(1, 5):
            assert inst.DoStep(tiny + k * 1e-3, 1e-3, 1) == OK, inst.last_error()
        inst.free()


OUTPUTS = ("angle", "angle_meas", "velocity", "p1", "p2", "pump_speed", "q_pump", "pump_power",
           "pump_energy")


def failing_plant() -> tuple[Raw, list[float]]:
    """A plant at t = 2 ms with a load torque (tau_ext = -1e6 N*m, inside its declared range)
    about 1e4 times what the actuator holds: the vane goes through its stop and the integrator
    fails."""
    inst = Raw("vsphs_plant").initialize()
    for k in range(2):
        assert inst.DoStep(k * 1e-3, 1e-3, 1) == OK
    st, before = inst.get_reals(OUTPUTS)
    assert st == OK
    return inst, before


def test_a_failed_plant_step_names_the_likely_cause_and_keeps_the_last_outputs():
    """after a failed step fmi2GetReal returned the partly advanced state (p2 =
    -584 MPa), and the message ("0 steps, 0 rejected") named no cause. With tau_ext = -1e6 N*m
    the vane reaches its stop within 1 ms and the second step fails."""
    inst, before = failing_plant()
    assert inst.set_real("tau_ext", -1e6) == OK
    t = 2e-3
    for _ in range(5):
        n = (c_int * 1)()
        assert inst.GetInteger(vr_array(inst.vr("integrator_steps")), 1, n) == OK
        st, before = inst.get_reals(OUTPUTS)
        if inst.DoStep(t, 1e-3, 1) == ERROR:
            break
        t += 1e-3
    else:
        pytest.fail("the plant did not fail")
    msg = inst.last_error()
    assert "likely cause: the load torque" in msg and "(tau_ext = -1e+06 N*m" in msg, msg
    st, after = inst.get_reals(OUTPUTS)
    assert st == OK and after == before, (before, after)
    n_after = (c_int * 1)()
    assert inst.GetInteger(vr_array(inst.vr("integrator_steps")), 1, n_after) == OK
    assert n_after[0] == n[0]
    last = (c_double * 1)()
    assert inst.GetRealStatus(LAST_SUCCESSFUL_TIME, last) == ERROR  # not in the Error state
    inst.free()


def test_a_refused_step_keeps_the_last_outputs():
    inst, before = failing_plant()
    assert inst.set_real("tau_ext", 1e30) == OK
    assert inst.DoStep(2e-3, 1e-3, 1) == ERROR
    assert "tau_ext = 1e+30: expected a value in [-1000000, 1000000]" in inst.last_error()
    st, after = inst.get_reals(OUTPUTS)
    assert st == OK and after == before
    inst.free()


# ------------------------------------------------------------------------------ time base


@pytest.fixture(scope="module")
def accumulated_master(tmp_path_factory):
    import fmpy
    exe = tmp_path_factory.mktemp("accumulated") / "accumulated_master"
    # in the sanitizer run (make test-sanitize) the FMU binary needs the driver linked with
    # the same runtime, as tests/fmu/test_c_cores.py does
    sanitize = os.environ.get("VSPHS_SANITIZE")
    flags = [f"-fsanitize={sanitize}", "-fno-omit-frame-pointer"] if sanitize else []
    subprocess.run(["gcc", "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", *flags,
                    f"-I{os.path.join(os.path.dirname(fmpy.__file__), 'c-code')}",
                    str(REPO / "tests" / "c" / "accumulated_master.c"), "-ldl", "-lm", "-o",
                    str(exe)], check=True)
    directory, md = unzipped("vsphs_controller")
    lib = os.path.join(directory, "binaries", "linux64", "vsphs_controller.so")
    env = {**os.environ, "ASAN_OPTIONS": "abort_on_error=1:halt_on_error=1",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}
    return lambda t0, steps: subprocess.run([str(exe), lib, md.guid, repr(t0), str(steps)],
                                            capture_output=True, text=True, timeout=1200,
                                            env=env)


@pytest.mark.parametrize("t0, steps", [
    (0.0, 7_500_000),         # to 7500 s, past 7160 s where the old 1 us slack was exceeded
    (1e5, 200_000),
    (5e5, 200_000),
    (1e6 - 100.0, 200_000),   # accumulated times at 1e6 s: ulp 1.2e-10, drift 4.7e-11 per step
])
def test_a_master_accumulating_t_gets_one_sample_per_step(accumulated_master, t0, steps):
    """a master accumulating t += 1e-3 drifted past the controller's 1 us sampling
    slack after about 7160 s, and one step then executed two samples. Samples are now counted
    from the start time by the exact sum of the steps (fmu/controller/model.h), so every step
    of h = Ts executes exactly one sample at any time up to (and beyond) 1e6 s; the driver
    checks each step's command (tests/c/accumulated_master.c)."""
    p = accumulated_master(t0, steps)
    print(p.stdout, p.stderr[-2000:])
    assert p.returncode == 0, p.stdout + p.stderr[-4000:]
    assert " 0 wrong" in p.stdout


@pytest.mark.parametrize("name", ["vsphs_plant", "vsphs_controller", "vsphs_reference"])
def test_communication_point_mismatch_is_refused_at_large_times(name):
    """the tolerance was 1e-9*|t|, so at t0 = 1e7 s fmi2DoStep(t0 + 5 ms) was
    accepted. It is now 4 ulps of t or 1e-6 of the step, whichever is larger: at 1e7 s 4 ulps
    are 7.5 ns."""
    t0 = 1e7
    inst = Raw(name).initialize(start=t0)
    assert inst.DoStep(t0 + 5e-3, 1e-3, 1) == ERROR
    assert "expected currentCommunicationPoint = 10000000 but was 10000000.005" in inst.last_error()
    inst.free()
    inst = Raw(name).initialize(start=t0)
    ulp = 1.862645149230957e-09  # of 1e7
    assert inst.DoStep(t0 + 2 * ulp, 1e-3, 1) in (OK, WARNING), inst.last_error()
    t = t0 + 2 * ulp + 1e-3
    assert inst.DoStep(t - 1e-9 * 1e-3, 1e-3, 1) in (OK, WARNING), inst.last_error()
    inst.free()
