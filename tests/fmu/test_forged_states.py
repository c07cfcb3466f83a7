"""Forged FMU states: a CRC-32C detects damage, not intent, so a serialized state whose CRC was
recomputed after an edit must still pass, field by field, what a computed state satisfies
(fmu/common/model_api.h: MODEL_STATE_FIELDS and model_check_state).

The model part of each FMU's state is forged field by field from its own table, printed by
tests/c/state_layout.c, so a field added to a table is forged here without editing this file.
The ModelState is the last member of the snapshot (fmu/common/core.c), so it ends where the
CRC begins.
"""
from __future__ import annotations

import math
import os
import struct
import subprocess
from ctypes import byref, c_char, c_size_t, c_void_p

import pytest

from fmi_harness import REPO
from fmi_raw import CO_SIMULATION, ERROR, MODEL_EXCHANGE, OK, WARNING, Raw, resealed
from test_c_cores import FLAGS, PROGRAMS, fmi2_headers

SF_REAL, SF_COUNT, SF_U64, SF_FLAG = range(4)
NAMES = ("vsphs_plant", "vsphs_controller", "vsphs_reference")


def layout(name: str, tmp: os.PathLike) -> tuple[int, list[tuple[str, int, int, float, float]]]:
    """sizeof(ModelState) and its field table, from the model's own C table."""
    model = name.removeprefix("vsphs_")
    sources = next(s for m, s in PROGRAMS.values() if m == model)
    exe = os.path.join(tmp, f"layout_{model}")
    subprocess.run(["gcc", *FLAGS, f"-I{REPO / 'fmu' / 'common'}", f"-I{REPO / 'fmu' / model}",
                    f"-I{fmi2_headers()}", str(REPO / "tests" / "c" / "state_layout.c"),
                    *[str(REPO / "fmu" / s) for s in sources],
                    *[str(REPO / "fmu" / "common" / s)
                      for s in ("vartable.c", "checks.c", "model_api.c")],
                    "-lm", "-o", exe], check=True)
    lines = subprocess.run([exe], capture_output=True, text=True, check=True).stdout.splitlines()
    size = int(lines[0].split()[1])
    fields = []
    for line in lines[1:]:
        fname, off, kind, lo, hi = line.split()
        fields.append((fname, int(off), int(kind), float(lo), float(hi)))
    return size, fields


@pytest.fixture(scope="module")
def layouts(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("layout")
    return {name: layout(name, tmp) for name in NAMES}


def serialized(inst: Raw) -> bytes:
    state = c_void_p()
    assert inst.GetFMUstate(byref(state)) == OK
    size = c_size_t()
    assert inst.SerializedFMUstateSize(state, byref(size)) == OK
    buf = (c_char * size.value)()
    assert inst.SerializeFMUstate(state, buf, size) == OK
    assert inst.FreeFMUstate(byref(state)) == OK
    return bytes(buf)


def restore(inst: Raw, blob: bytes) -> int:
    """fmi2DeSerializeFMUstate, then fmi2SetFMUstate if that accepted it; the state is freed."""
    state = c_void_p()
    buf = (c_char * len(blob)).from_buffer_copy(blob)
    st = inst.DeSerializeFMUstate(buf, len(blob), byref(state))
    if st == OK:
        st = inst.SetFMUstate(state)
    if state.value:
        assert inst.FreeFMUstate(byref(state)) == OK
    return st


def stepped(name: str, steps: int = 3, fmu_type: int = CO_SIMULATION) -> Raw:
    inst = Raw(name, fmu_type=fmu_type)
    if name == "vsphs_plant":
        assert inst.set_real("pump_speed_cmd", 100.0) == OK  # a state that moves
    inst.initialize()
    if fmu_type == CO_SIMULATION:
        for k in range(steps):
            assert inst.DoStep(k * 1e-3, 1e-3, 1) in (OK, WARNING), inst.last_error()
    return inst


def bad_values(kind: int, lo: float, hi: float) -> list[tuple[str, bytes]]:
    """Values no computed state holds in a field of that kind and range, packed."""
    d = lambda x: struct.pack("<d", x)  # noqa: E731
    if kind == SF_FLAG:
        return [("2", struct.pack("<i", 2)), ("-1", struct.pack("<i", -1))]
    if kind == SF_U64:
        out = [("2^64-1", struct.pack("<Q", 2**64 - 1))]
        if hi < 2.0**63:
            out.append((f"{hi:.17g}+1", struct.pack("<Q", int(hi) + 1)))
        return out
    out = [("nan", d(math.nan)), ("inf", d(math.inf)), ("-inf", d(-math.inf))]
    if lo > -math.inf:
        out.append(("below min", d(lo - max(1.0, abs(lo)))))
    if hi < math.inf:
        out.append(("above max", d(hi * 2.0 + 1.0)))
    if kind == SF_COUNT:
        out.append(("0.5", d(0.5)))
    return out


def forge(blob: bytes, size: int, offset: int, value: bytes) -> bytes:
    i = len(blob) - 4 - size + offset
    return resealed(blob[:i] + value + blob[i + len(value):])


@pytest.mark.parametrize("name", NAMES)
def test_every_field_of_a_forged_model_state_is_checked(name, layouts):
    """Each field of the model's state table, set to a value no computed state holds (NaN,
    infinities, beyond its range, a fraction for a count, 2^64-1 for the controller's sample
    count, 2 for a flag) with the CRC recomputed, is refused with a message naming the field;
    the untouched state is accepted and steps on."""
    size, fields = layouts[name]
    assert fields, "the model declares no state fields"
    inst = stepped(name)
    blob = serialized(inst)
    unrefused = []
    for fname, off, kind, lo, hi in fields:
        for label, value in bad_values(kind, lo, hi):
            n = len(inst.log.messages)
            st = restore(inst, forge(blob, size, off, value))
            errors = inst.errors_since(n)
            if st != ERROR or not any(fname in m for m in errors):
                unrefused.append((fname, label, st, errors[-1:]))
    assert not unrefused, unrefused
    assert restore(inst, blob) == OK, inst.last_error()
    assert inst.DoStep(3e-3, 1e-3, 1) in (OK, WARNING), inst.last_error()
    inst.free()


@pytest.mark.parametrize("name", NAMES)
def test_the_state_table_covers_every_word_of_the_model_state(name, layouts):
    """Each 8-byte word of ModelState belongs to a field of the table (an int flag with its
    padding fills one): a field added to the state without its line in MODEL_STATE_FIELDS
    would be restored unchecked, and fails here."""
    size, fields = layouts[name]
    width = {SF_REAL: 8, SF_COUNT: 8, SF_U64: 8, SF_FLAG: 4}
    covered = set()
    for fname, off, kind, _lo, _hi in fields:
        covered.update(range(off // 8, (off + width[kind] - 1) // 8 + 1))
    missing = [8 * w for w in range(size // 8) if w not in covered]
    assert not missing, f"{name}: bytes at offsets {missing} of ModelState are in no table line"


def field(fields, fname):
    return next(f for f in fields if f[0] == fname)


def get(blob: bytes, size: int, f, fmt: str):
    i = len(blob) - 4 - size + f[1]
    return struct.unpack(fmt, blob[i:i + struct.calcsize(fmt)])[0]


@pytest.mark.parametrize("fname, fmt, change, fragment", [
    # the example: one fmi2DoStep(1 ms) then never returned
    ("elapsed_hi", "<d", lambda x: 1e300, "expected the time elapsed since the start"),
    ("elapsed_hi", "<d", lambda x: x + 1e-3, "expected the time elapsed since the start"),
    ("elapsed_lo", "<d", lambda x: 1e-6, "expected at most one ulp of elapsed_hi"),
    ("c.n_samples", "<Q", lambda n: n + 1, "expected the samples of Ts"),
    ("c.n_samples", "<Q", lambda n: n - 1, "expected the samples of Ts"),
    ("t0", "<d", lambda x: x + 1.0, "expected the start time"),
    ("c.out.pump_speed_cmd", "<d", lambda x: x + 1.0, "expected the output variable it holds"),
])
def test_a_controller_state_inconsistent_with_its_time_is_refused(
        fname, fmt, change, fragment, layouts):
    """Fields each in range but not consistent with one another or with the time: the elapsed
    time against the instance's time, the sample count against the elapsed time and Ts, the
    start time, the held outputs against the output variables."""
    size, fields = layouts["vsphs_controller"]
    inst = stepped("vsphs_controller", steps=5)
    blob = serialized(inst)
    f = field(fields, fname)
    forged = forge(blob, size, f[1], struct.pack(fmt, change(get(blob, size, f, fmt))))
    assert restore(inst, forged) == ERROR, f"{fname} forged and accepted"
    assert fname in inst.last_error() and fragment in inst.last_error(), inst.last_error()
    assert restore(inst, blob) == OK
    assert inst.DoStep(5e-3, 1e-3, 1) in (OK, WARNING), inst.last_error()
    inst.free()


@pytest.mark.parametrize("fmu_type", [CO_SIMULATION, MODEL_EXCHANGE])
def test_a_plant_state_outside_its_domain_is_refused(fmu_type, layouts):
    """An angle at which a chamber volume is not positive (outside the plant's domain, where
    plant_rhs refuses to evaluate), and a last-call step count above the total."""
    size, fields = layouts["vsphs_plant"]
    inst = stepped("vsphs_plant", fmu_type=fmu_type)
    if fmu_type == MODEL_EXCHANGE:
        assert inst.EnterContinuousTimeMode() == OK
    blob = serialized(inst)
    phi = field(fields, "x[X_PHI]")
    assert restore(inst, forge(blob, size, phi[1], struct.pack("<d", 1e3))) == ERROR
    assert "chamber volumes are positive" in inst.last_error(), inst.last_error()
    last, total = field(fields, "integ.last_steps"), field(fields, "integ.n_steps")
    forged = forge(blob, size, last[1], struct.pack("<d", get(blob, size, total, "<d") + 1.0))
    assert restore(inst, forged) == ERROR
    assert "integ.last_steps" in inst.last_error(), inst.last_error()
    assert restore(inst, blob) == OK, inst.last_error()
    inst.free()
