"""The reference-trajectory FMU (vsphs_reference) against the formulas of trajectory.h / docs/interface.md.

The reference values come from `Jet`, truncated Taylor arithmetic that differentiates the plain
formula x1d(t) (written once per shape, from trajectory.h) exactly up to the second derivative,
so the FMU's analytic derivatives are checked against derivatives nobody derived by hand.  Each
Jet also carries the magnitudes of the terms behind each coefficient, for round-off bounds.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fmi_harness import FMICallException, Instance

pytestmark = pytest.mark.usefixtures("fmu_dir")

EPS = float(np.finfo(float).eps)
OUTPUTS = ("angle_ref", "angle_ref_der", "angle_ref_der2")
# |FMU - Jet| <= ULPS*eps*magnitude: both evaluate the same quantities with a handful of
# correctly rounded operations (and glibc's sin/cos/exp, < 1 ulp) each contributing at most
# eps times the magnitude of its terms; 8 covers the few operations of each side.
ULPS = 8.0


class Jet:
    """(x, dx/dt, d2x/dt2) under +, -, *, / and sin, cos, exp, with `m` the magnitudes: m[i] is
    the sum of the absolute values of the terms behind coefficient i, with an argument's
    magnitude carried through a function (an error eps*m(a) in a moves f(a) by |f'|*eps*m(a)),
    so that the round-off of coefficient i is a few eps*m[i]."""

    __slots__ = ("v", "m")

    def __init__(self, v, m):
        self.v, self.m = tuple(v), tuple(m)

    @staticmethod
    def time(t: float) -> "Jet":
        return Jet((t, 1.0, 0.0), (abs(t), 1.0, 0.0))

    @staticmethod
    def lift(x) -> "Jet":
        return x if isinstance(x, Jet) else Jet((float(x), 0.0, 0.0), (abs(float(x)), 0.0, 0.0))

    def __add__(self, o):
        o = Jet.lift(o)
        return Jet((a + b for a, b in zip(self.v, o.v)), (a + b for a, b in zip(self.m, o.m)))

    __radd__ = __add__

    def __neg__(self):
        return Jet((-a for a in self.v), self.m)

    def __sub__(self, o):
        return self + (-Jet.lift(o))

    def __rsub__(self, o):
        return Jet.lift(o) - self

    def __mul__(self, o):
        o = Jet.lift(o)
        (a0, a1, a2), (b0, b1, b2) = self.v, o.v
        (p0, p1, p2), (q0, q1, q2) = self.m, o.m
        return Jet((a0 * b0, a1 * b0 + a0 * b1, a2 * b0 + 2 * a1 * b1 + a0 * b2),
                   (p0 * q0, p1 * q0 + p0 * q1, p2 * q0 + 2 * p1 * q1 + p0 * q2))

    __rmul__ = __mul__

    def __truediv__(self, c: float):
        return Jet((a / c for a in self.v), (a / abs(c) for a in self.m))

    def _apply(self, f0, f1, f2, bound):
        a0, a1, a2 = self.v
        p0, p1, p2 = self.m
        grow = bound * (1.0 + p0)
        return Jet((f0, f1 * a1, f2 * a1 * a1 + f1 * a2),
                   (grow, grow * p1, grow * (p1 * p1 + p2)))

    def sin(self):
        a = self.v[0]
        return self._apply(math.sin(a), math.cos(a), -math.sin(a), 1.0)

    def cos(self):
        a = self.v[0]
        return self._apply(math.cos(a), -math.sin(a), -math.cos(a), 1.0)

    def exp(self):
        e = math.exp(self.v[0])
        return self._apply(e, e, e, e)


# The formulas of trajectory.h, for a Jet t; p holds the FMU's parameters.
def x1d(p: dict, t: Jet) -> Jet:
    off, A, w, D = p["offset"], p["amplitude"], p["omega"], p["duration"]
    tau = t - p["t_start"]
    s = p["shape"]
    const = Jet.lift(off)
    if s == 1:
        if t.v[0] < 0:
            return const
        return off + A * (1 - (w * t).cos()) * (1 - (-(t / p["t_rise"])).exp())
    if tau.v[0] < 0:
        return const
    if s == 2:
        if tau.v[0] >= D:
            return Jet.lift(off + A)
        u = tau / D
        return off + A * u * u * u * (10 - 15 * u + 6 * u * u)
    if s == 3:
        return Jet.lift(off + A) if tau.v[0] >= D else off + A * (tau / D)
    if s == 4:
        return off + A * (w * tau).sin()
    if s == 5:
        we = p["omega_end"]
        if tau.v[0] < D:
            phase = w * tau + ((we - w) / (2 * D)) * tau * tau
        else:
            phase = 0.5 * (w + we) * D + we * (tau - D)
        return off + A * phase.sin()
    raise ValueError(s)


def defaults() -> dict:
    inst = Instance("vsphs_reference")
    p = {v.name: (int(v.start) if v.type == "Integer" else float(v.start))
         for v in inst.md.modelVariables if v.causality == "parameter"}
    inst.free()
    return p


DEFAULTS = defaults()
CORNERS = (0.5, 1.75)  # t_start and t_start + duration below (binary fractions)
SHAPES = {
    "paper_case1": {"shape": 1},
    "paper_case2": {"shape": 1, "amplitude": math.radians(20), "omega": 0.4 * math.pi},
    "paper_fast_rise": {"shape": 1, "t_rise": 0.3, "offset": -0.2},
    "smooth_step": {"shape": 2, "offset": 0.1, "amplitude": -0.7, "t_start": 0.5,
                    "duration": 1.25},
    "ramp": {"shape": 3, "offset": 0.1, "amplitude": 0.7, "t_start": 0.5, "duration": 1.25},
    "sine": {"shape": 4, "offset": 0.05, "amplitude": 0.3, "omega": 7.0, "t_start": 0.5},
    "chirp": {"shape": 5, "offset": 0.05, "amplitude": 0.2, "omega": 1.0, "omega_end": 20.0,
              "t_start": 0.5, "duration": 1.25},
}
# uneven communication steps (none a multiple of another), and a binary grid that lands
# exactly on 0, t_start and t_start + duration
UNEVEN = (0.0137, 0.1, 1e-6, 0.0371, 0.25, 0.0625, 0.3333, 1e-3, 0.17)


def fmu_samples(p_set: dict, start: float, steps) -> list[tuple[float, list[float]]]:
    """(t, outputs) after exitInitializationMode at `start`, then after each doStep(t, h);
    t + h is computed here exactly as the FMU computes it (m->time + h)."""
    inst = Instance("vsphs_reference").init(start_time=start, **p_set)
    t = start
    rows = [(t, inst.get_reals(OUTPUTS))]
    for h in steps:
        inst.slave.doStep(t, h)
        t = t + h
        rows.append((t, inst.get_reals(OUTPUTS)))
    inst.free()
    return rows


def schedules():
    uneven = [UNEVEN[i % len(UNEVEN)] for i in range(260)]  # to t ~ 26 s
    return ((-0.3, uneven), (0.0, [0.125] * 24), (CORNERS[0], [1e-9, 0.01]),
            (CORNERS[1], [1e-9, 0.01]))


@pytest.mark.parametrize("case", sorted(SHAPES))
def test_outputs_equal_the_formula_and_its_derivatives(case):
    """For every shape, at about 300 times (before the start, across the corners t = 0,
    t_start and t_start + duration exactly, where the value right of the corner is returned,
    and up to t ~ 26 s after uneven communication steps, where sin/cos arguments reach
    hundreds of rad), angle_ref, angle_ref_der and angle_ref_der2 equal the formula of
    trajectory.h and its first two time derivatives (Jet).  Tolerance ULPS*eps*magnitude
    (ULPS = 8): a few ulps of the terms involved, including the argument of sin/cos/exp
    (an absolute error of eps*|omega*t| in the phase is unavoidable in either code)."""
    p = {**DEFAULTS, **SHAPES[case]}
    n = 0
    for start, steps in schedules():
        for t, out in fmu_samples(SHAPES[case], start, steps):
            ref = x1d(p, Jet.time(t))
            for i in range(3):
                tol = ULPS * EPS * ref.m[i]
                err = abs(out[i] - ref.v[i])
                assert err <= tol, (case, t, OUTPUTS[i], out[i], ref.v[i], err, tol)
            n += 1
    assert n > 290


def outputs_at(p_set: dict, times) -> np.ndarray:
    """The outputs at each of `times` (a fresh instance started there: the initial outputs)."""
    return np.array([fmu_samples(p_set, t, [])[0][1] for t in times])


def test_paper_shape_is_c2_at_zero():
    """Shape 1 is offset for t < 0 and offset + A*(1 - cos(omega*t))*(1 - exp(-t/t_rise))
    after: C2 at t = 0 (trajectory.h).  Its analytic value and derivatives at t = 0 equal the
    left limits (offset, 0, 0) exactly (1 - cos 0 = 1 - exp 0 = 0 are exact), and just right of
    0 they leave them continuously, as the Taylor series says: x - offset = A*w^2*t^3/(2*t_rise),
    dx = 3*A*w^2*t^2/(2*t_rise), d2x = 3*A*w^2*t/t_rise, each times (1 + O(t/t_rise)); at
    t = 1e-4 s the relative deviation is below 3*t/t_rise.  The third derivative jumps (from 0
    to 3*A*w^2/t_rise): C2, not C3."""
    p_set = SHAPES["paper_case1"]
    p = {**DEFAULTS, **p_set}
    off, A, w, tr = p["offset"], p["amplitude"], p["omega"], p["t_rise"]
    left, at_zero = outputs_at(p_set, [-1e-3, 0.0])
    assert list(left) == [off, 0.0, 0.0] and list(at_zero) == [off, 0.0, 0.0]
    t = 1e-4
    x, dx, d2x = outputs_at(p_set, [t])[0]
    k = A * w * w / tr
    assert (x - off) == pytest.approx(k * t ** 3 / 2, rel=3 * t / tr)
    assert dx == pytest.approx(1.5 * k * t ** 2, rel=3 * t / tr)
    assert d2x == pytest.approx(3 * k * t, rel=3 * t / tr)


def test_smooth_step_is_c2_at_both_ends():
    """Shape 2, the quintic smoothstep 10s^3 - 15s^4 + 6s^5, is C2 at both ends
    (trajectory.h): at t_start and at t_start + duration the analytic outputs equal the
    constant values outside, (offset, 0, 0) and (offset + A, 0, 0), exactly; just inside
    (t = 1e-4*duration from an end) d2x = +-60*A*delta/duration^3 * (1 + O(delta/duration)),
    i.e. the second derivative leaves 0 continuously, with relative deviation below
    3*delta/duration."""
    p_set = SHAPES["smooth_step"]
    p = {**DEFAULTS, **p_set}
    off, A, t0, D = p["offset"], p["amplitude"], p["t_start"], p["duration"]
    before, start, end, after = outputs_at(p_set, [t0 - 0.1, t0, t0 + D, t0 + D + 0.1])
    assert list(before) == [off, 0.0, 0.0] and list(start) == [off, 0.0, 0.0]
    assert list(end) == [off + A, 0.0, 0.0] and list(after) == [off + A, 0.0, 0.0]
    delta = 1e-4 * D
    inside = outputs_at(p_set, [t0 + delta, t0 + D - delta])
    for (x, dx, d2x), sign in zip(inside, (1.0, -1.0)):
        assert d2x == pytest.approx(sign * 60 * A * delta / D ** 3, rel=3 * delta / D)
        assert dx == pytest.approx(30 * A * delta ** 2 / D ** 3, rel=3 * delta / D)


def test_corners_of_ramp_sine_and_chirp_return_the_value_right_of_the_corner():
    """trajectory.h: "at a corner the value right of it is returned".  Ramp: dx1d = A/duration
    at t_start, 0 at t_start + duration (and d2x1d = 0: the impulses are left out).  Sine: C0
    at t_start, dx1d jumps from 0 to A*omega.  Chirp: phase and frequency continuous at
    t_start + duration: x and dx of the sweep branch evaluated there agree with the FMU's
    (hold branch) value to round-off (ULPS*eps*magnitude, as in
    test_outputs_equal_the_formula_and_its_derivatives), while d2x1d loses exactly the term
    A*rate*cos(phase), rate = (omega_end - omega)/duration."""
    ramp = {**DEFAULTS, **SHAPES["ramp"]}
    t0, D = ramp["t_start"], ramp["duration"]
    r = outputs_at(SHAPES["ramp"], [t0 - 1e-3, t0, t0 + D])
    assert list(r[0][1:]) == [0.0, 0.0]
    assert r[1][1] == ramp["amplitude"] / D and r[2][1] == 0.0 and r[1][2] == r[2][2] == 0.0
    sine = {**DEFAULTS, **SHAPES["sine"]}
    s = outputs_at(SHAPES["sine"], [sine["t_start"] - 1e-3, sine["t_start"]])
    assert s[0][1] == 0.0 and s[1][1] == sine["amplitude"] * sine["omega"]
    chirp = {**DEFAULTS, **SHAPES["chirp"]}
    t0, D, A = chirp["t_start"], chirp["duration"], chirp["amplitude"]
    w, we = chirp["omega"], chirp["omega_end"]
    # the sweep branch evaluated at tau = D (the FMU returns the other one there)
    tau = Jet.time(t0 + D) - t0
    left = chirp["offset"] + A * (w * tau + ((we - w) / (2 * D)) * tau * tau).sin()
    right = outputs_at(SHAPES["chirp"], [t0 + D])[0]
    for i in (0, 1):
        assert abs(right[i] - left.v[i]) <= ULPS * EPS * left.m[i], (i, right[i], left.v[i])
    phase = 0.5 * (w + we) * D
    jump = -A * (we - w) / D * math.cos(phase)
    assert abs(right[2] - left.v[2] - jump) <= ULPS * EPS * left.m[2]


@pytest.mark.parametrize("params, fragment", [
    # a shape that is not an item of TrajectoryShape is refused by fmi2SetInteger already
    # (tests/fmu/test_interface_table.py)
    ({"shape": 1, "t_rise": 0.0}, "t_rise = 0: expected a value in [1e-06, 1000000000]"),
    ({"shape": 1, "t_rise": -1.0}, "t_rise = -1: expected a value in [1e-06, 1000000000]"),
    ({"shape": 2, "duration": 0.0}, "duration = 0: expected a value in [1e-06, 1000000000]"),
    ({"shape": 3, "duration": -1.0}, "duration = -1: expected a value in [1e-06, 1000000000]"),
    ({"shape": 5, "duration": 0.0}, "duration = 0: expected a value in [1e-06"),
    ({"shape": 4, "omega": -1.0}, "omega = -1: expected a value in [0, 1000000]"),
])
def test_bad_parameter_is_refused_at_exit_initialization(params, fragment):
    """t_rise or duration below their declared min (1e-6 s), or a negative frequency make
    exitInitializationMode
    return fmi2Error with a message naming the parameter, its value and the valid range; the
    instance then still resets, initializes with good values, steps and frees."""
    inst = Instance("vsphs_reference")
    inst.slave.setupExperiment(startTime=0.0)
    inst.set(**params)
    inst.slave.enterInitializationMode()
    with pytest.raises(FMICallException):
        inst.slave.exitInitializationMode()
    assert fragment in inst.last_error(), inst.last_error()
    inst.slave.reset()
    inst.init(shape=1)
    inst.slave.doStep(0.0, 1e-3)
    assert math.isfinite(inst.get("angle_ref"))
    inst.free()
