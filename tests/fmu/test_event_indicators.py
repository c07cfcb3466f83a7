"""The plant's eight event indicators in Model Exchange, each against the valve, cavitation or
end-stop condition it marks (docs/model.md, fmu/plant/me.def), written here from the physics
rather than from the C code:

    check valve V5/V6 opens   p_i < p_tank - p_crack    z_check_i  = p_i - (p_tank - p_crack)
    relief valve V3/V4 opens  p_i > p_relief            z_relief_i = p_relief - p_i
    vapour release            p_i < p_cav               z_cav_i    = p_i - p_cav
    end stops                 phi < phi_min, > phi_max  z_stop_low = phi - phi_min,
                                                        z_stop_high = phi_max - phi

Each value is checked at states spread over and beyond the operating range, and each zero
crossing is located by bisection on the FMU's own indicator signs, in the one state it depends
on, at the threshold of its condition, with no other indicator changing sign there. A serialized
Model Exchange state whose CRC does not match is refused, as in co-simulation.
"""
from __future__ import annotations

from ctypes import byref, c_char, c_double, c_size_t, c_void_p

import numpy as np
import pytest

from fmi_raw import ERROR, MODEL_EXCHANGE, OK, Raw

STATES = ("angle", "velocity", "p1", "p2", "motor_speed", "pump_energy")
INDICATORS = ("z_check_1", "z_check_2", "z_relief_1", "z_relief_2", "z_cav_1", "z_cav_2",
              "z_stop_low", "z_stop_high")
# indicator: (the state it depends on, its threshold from the parameters, sign of z above it)
CROSSINGS = {
    "z_check_1": ("p1", lambda p: p["p_tank"] - p["p_crack"], +1),
    "z_check_2": ("p2", lambda p: p["p_tank"] - p["p_crack"], +1),
    "z_relief_1": ("p1", lambda p: p["p_relief"], -1),
    "z_relief_2": ("p2", lambda p: p["p_relief"], -1),
    "z_cav_1": ("p1", lambda p: p["p_cav"], +1),
    "z_cav_2": ("p2", lambda p: p["p_cav"], +1),
    "z_stop_low": ("angle", lambda p: p["phi_min"], +1),
    "z_stop_high": ("angle", lambda p: p["phi_max"], -1),
}


def formulas(x: dict[str, float], p: dict[str, float]) -> dict[str, float]:
    p_cv = p["p_tank"] - p["p_crack"]
    return {"z_check_1": x["p1"] - p_cv, "z_check_2": x["p2"] - p_cv,
            "z_relief_1": p["p_relief"] - x["p1"], "z_relief_2": p["p_relief"] - x["p2"],
            "z_cav_1": x["p1"] - p["p_cav"], "z_cav_2": x["p2"] - p["p_cav"],
            "z_stop_low": x["angle"] - p["phi_min"], "z_stop_high": p["phi_max"] - x["angle"]}


@pytest.fixture
def plant():
    inst = Raw("vsphs_plant", fmu_type=MODEL_EXCHANGE)
    assert inst.md.numberOfEventIndicators == len(INDICATORS)
    order = [v.name for v in inst.md.modelVariables if v.name.startswith("z_")]
    assert order == list(INDICATORS), order  # me.def's order is the indicator array's
    inst.initialize()
    assert inst.EnterContinuousTimeMode() == OK
    inst.params = {n: float(inst.vars[n].start) for n in
                   ("p_tank", "p_crack", "p_relief", "p_cav", "phi_min", "phi_max")}
    yield inst
    inst.free()


def indicators_at(inst: Raw, x: dict[str, float]) -> dict[str, float]:
    arr = (c_double * len(STATES))(*[x[s] for s in STATES])
    assert inst.SetContinuousStates(arr, len(STATES)) == OK, inst.last_error()
    z = (c_double * len(INDICATORS))()
    assert inst.GetEventIndicators(z, len(INDICATORS)) == OK, inst.last_error()
    return dict(zip(INDICATORS, z))


def a_state(**over: float) -> dict[str, float]:
    x = {"angle": 0.3, "velocity": 0.1, "p1": 5e6, "p2": 4e6, "motor_speed": 0.0,
         "pump_energy": 0.0}
    x.update(over)
    return x


def test_all_eight_event_indicators_follow_their_formulas(plant):
    """At 200 states with pressures from below the cavitation pressure to above the relief
    setting and angles beyond both stops, every indicator equals its formula. Each is one
    subtraction of the same two doubles (or of p_tank - p_crack), so they agree to the rounding
    of one subtraction: 2 ulps of the larger operand."""
    rng = np.random.default_rng(21)
    for _ in range(200):
        x = a_state(angle=rng.uniform(-2.0, 3.3), p1=rng.uniform(-3e5, 2e7),
                    p2=rng.uniform(-3e5, 2e7))
        got, want = indicators_at(plant, x), formulas(x, plant.params)
        for name in INDICATORS:
            scale = max(abs(want[name]), abs(x["p1"]), abs(x["p2"]), 1.0)
            assert abs(got[name] - want[name]) <= 2 * np.spacing(scale), (name, x, got, want)


@pytest.mark.parametrize("name", INDICATORS)
def test_each_event_indicator_crosses_zero_at_its_condition(plant, name):
    """Bisection on the FMU's sign of the indicator, in its one state, from 1 % of the state's
    scale either side of the threshold, converges (60 halvings: to a few ulps) to the threshold
    of its condition; across it this indicator, and no other, changes sign."""
    state, threshold_of, sign_above = CROSSINGS[name]
    threshold = threshold_of(plant.params)
    width = 1e-2 * (1e6 if state != "angle" else 1.0)
    lo, hi = threshold - width, threshold + width
    z_lo, z_hi = indicators_at(plant, a_state(**{state: lo})), indicators_at(plant, a_state(**{state: hi}))
    assert np.sign(z_hi[name]) == sign_above and np.sign(z_lo[name]) == -sign_above, (z_lo, z_hi)
    others = [n for n in INDICATORS if n != name and np.sign(z_lo[n]) != np.sign(z_hi[n])]
    assert not others, f"{others} also change sign at {state} = {threshold}"
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.sign(indicators_at(plant, a_state(**{state: mid}))[name]) == sign_above:
            hi = mid
        else:
            lo = mid
    assert abs(0.5 * (lo + hi) - threshold) <= 4 * np.spacing(max(abs(threshold), width)), \
        (name, lo, hi, threshold)


@pytest.mark.parametrize("name", ["vsphs_plant", "vsphs_reference"])
def test_a_model_exchange_state_with_a_wrong_crc_is_refused(name):
    """The CRC-32C of a serialized state is checked for a Model Exchange instance too: a byte of
    the payload changed (the CRC not recomputed) is refused with the integrity message; the
    untouched state is accepted."""
    inst = Raw(name, fmu_type=MODEL_EXCHANGE).initialize()
    state = c_void_p()
    assert inst.GetFMUstate(byref(state)) == OK
    size = c_size_t()
    assert inst.SerializedFMUstateSize(state, byref(size)) == OK
    buf = (c_char * size.value)()
    assert inst.SerializeFMUstate(state, buf, size) == OK
    assert inst.FreeFMUstate(byref(state)) == OK
    blob = bytearray(bytes(buf))
    for i in (len(blob) // 2, len(blob) - 5):  # a byte of the snapshot, the last before the CRC
        damaged = bytearray(blob)
        damaged[i] ^= 0x40
        dbuf = (c_char * len(damaged)).from_buffer_copy(bytes(damaged))
        s = c_void_p()
        assert inst.DeSerializeFMUstate(dbuf, len(damaged), byref(s)) == ERROR
        assert "integrity check failed" in inst.last_error(), inst.last_error()
        assert inst.Reset() == OK
        inst.initialize()
    good = (c_char * len(blob)).from_buffer_copy(bytes(blob))
    s = c_void_p()
    assert inst.DeSerializeFMUstate(good, len(blob), byref(s)) == OK
    assert inst.SetFMUstate(s) == OK and inst.FreeFMUstate(byref(s)) == OK
    inst.free()
