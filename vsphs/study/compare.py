"""Compare a result with a reference result, signal by signal, with explicit tolerances.

A signal passes where ``|result - reference| <= atol + rtol*|reference| + srel*max|reference|``
at every time point of the reference (the result is taken at the reference's time points:
exactly when it has them, else by linear interpolation). The report says, per signal, how many
points are out of tolerance, where the first one is, and the largest difference and where.

Why these tolerances (:data:`TOLERANCES`)
-----------------------------------------
Two runs of the same FMUs on the same build are bit-identical, and so is a build at another
optimization level (-O0 against -O2: measured, every signal equal). What a tolerance must
absorb is a different platform's rounding: another libm (exp, tanh, cos, sqrt), another
compiler's contraction of a*b + c into one fused multiply-add. Measured with an FMA build
(-march=haswell -ffp-contract=fast, which changes the rounding of nearly every product) on the
paper's two cases and three controllers, the largest differences were: angle 1.4e-12 rad,
velocity 4.5e-11 rad/s, p1/p2 1.1e-3 Pa, pump energy 4.8e-10 J, pump speed command 2.2e-10 rad/s,
x2_hat 3.6e-14 rad/s, x3_hat 2.9e-11 rad/s^2, xe1_hat 3.1e-10 rad/s^3, xe2_hat 1.3e-12 rad/s^2,
angle_ref 2.2e-16 rad, and no encoder count changed.

* Plant states and what is computed from them. The plant integrator (RODAS4) keeps its local
  error below rtol = 3e-6 relative plus atol = 3e-7 on the scaled states (phi in 1 rad, w in
  1 rad/s, p1 and p2 in 1e6 Pa). A difference below a third of that is not a difference of the
  model, so rtol = 1e-6 and atol = 1e-7 x the state scale (angle 1e-7 rad), widened tenfold
  where the state is driven by the chattering command (velocity 1e-6 rad/s, p1/p2 1 Pa). That
  is about the integrator's own global error (against the plant at rtol 1e-11: angle up to
  2e-8 rad, pressures up to 130 Pa, docs/benchmarks.md), and 1000 (pressures) to 7e4 (angle)
  times the FMA build's differences.
  pump_energy integrates the power: rtol 1e-6, atol 1e-3 J.
* angle_meas is the encoder's quantization of the angle (2*pi/20000 rad per count). The same
  1e-7 rad: a count that changes is where two closed loops part (the controller then sees
  another measurement and every signal after it follows another, equally valid, trajectory),
  and it is reported as a difference, at the time it happens, not hidden by the tolerance.
* Controller outputs are sampled, explicit computations without an error control: their
  differences are rounding amplified by the observers (most where the forward-Euler observer
  chatters, docs/model.md, assumptions). rtol 1e-6 and atol 1e-6 x the signal's range (command: u_max =
  1e4 rad/s; x2_hat 10 rad/s; x3_hat 1e3 rad/s^2; xe1_hat 1e5 rad/s^3; xe2_hat 1e2 rad/s^2):
  3e7 (x3_hat) to 3e8 (xe1_hat) times the FMA build's differences.
* reference.angle_ref is a closed-form function of time: 1e-12 rad (10^4 ulps).
* Any other signal: rtol 1e-6 plus 1e-6 x the largest magnitude of the reference signal.

Altogether the FMA build used at most 0.02 % of any tolerance (angle_ref, whose 1e-12 rad is
10^4 ulps; of the plant's, at most 0.01 %: p2 in case 1, SESO-OFRBC).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from fmpy.util import read_csv

__all__ = ["DEFAULT_TOLERANCE", "TOLERANCES", "Comparison", "SignalComparison", "Tolerance",
           "compare_arrays", "compare_files", "format_comparison", "format_parameter_differences",
           "junit_xml", "parameter_differences", "parse_tolerance", "relative_differences",
           "rename_columns"]


@dataclass(frozen=True)
class Tolerance:
    """|result - reference| <= atol + rtol*|reference| + srel*max|reference|."""

    atol: float
    rtol: float
    srel: float = 0.0

    def bound(self, reference: np.ndarray) -> np.ndarray:
        scale = float(np.max(np.abs(reference))) if self.srel and len(reference) else 0.0
        return self.atol + self.rtol * np.abs(reference) + self.srel * scale

    def describe(self) -> str:
        parts = [f"atol {self.atol:g}"] if self.atol or not (self.rtol or self.srel) else []
        if self.rtol:
            parts.append(f"rtol {self.rtol:g}")
        if self.srel:
            parts.append(f"{self.srel:g}*max|ref|")
        return ", ".join(parts)


#: Per-signal tolerances (see the module docstring for where each number comes from).
TOLERANCES: dict[str, Tolerance] = {
    "plant.angle": Tolerance(1e-7, 1e-6),              # rad
    "plant.angle_meas": Tolerance(1e-7, 1e-6),         # rad; one encoder count is 3.1e-4
    "plant.velocity": Tolerance(1e-6, 1e-6),           # rad/s
    "plant.p1": Tolerance(1.0, 1e-6),                  # Pa
    "plant.p2": Tolerance(1.0, 1e-6),                  # Pa
    "plant.pump_speed": Tolerance(1e-2, 1e-6),         # rad/s, follows the command
    "plant.pump_energy": Tolerance(1e-3, 1e-6),        # J
    "controller.pump_speed_cmd": Tolerance(1e-2, 1e-6),  # rad/s (1e-6 x u_max)
    "controller.x2_hat": Tolerance(1e-5, 1e-6),        # rad/s
    "controller.x3_hat": Tolerance(1e-3, 1e-6),        # rad/s^2
    "controller.xe1_hat": Tolerance(1e-1, 1e-6),       # rad/s^3
    "controller.xe2_hat": Tolerance(1e-4, 1e-6),       # rad/s^2
    "reference.angle_ref": Tolerance(1e-12, 0.0),      # rad
}
DEFAULT_TOLERANCE = Tolerance(0.0, 1e-6, 1e-6)


@dataclass
class SignalComparison:
    name: str
    tolerance: Tolerance
    points: int = 0
    out: int = 0                     # points out of tolerance
    first_out_time: float | None = None
    max_abs: float = 0.0             # largest |result - reference|
    max_abs_time: float | None = None
    max_ratio: float = 0.0           # largest |result - reference| / bound
    max_ratio_time: float | None = None
    result_value: float | None = None     # at max_ratio_time
    reference_value: float | None = None
    missing: bool = False            # in the reference, not in the result

    @property
    def ok(self) -> bool:
        return not self.missing and self.out == 0

    def as_dict(self) -> dict[str, Any]:
        return {"signal": self.name, "ok": self.ok, "missing": self.missing,
                "points": self.points, "out_of_tolerance": self.out,
                "first_out_time": self.first_out_time, "max_abs_diff": self.max_abs,
                "max_abs_diff_time": self.max_abs_time, "max_ratio": self.max_ratio,
                "max_ratio_time": self.max_ratio_time, "result": self.result_value,
                "reference": self.reference_value,
                "tolerance": {"atol": self.tolerance.atol, "rtol": self.tolerance.rtol,
                              "srel": self.tolerance.srel}}


@dataclass
class Comparison:
    signals: list[SignalComparison] = field(default_factory=list)
    time_problem: str | None = None   # the result does not cover the reference's times
    interpolated: bool = False        # the result was interpolated to the reference's times
    result_name: str = "result"
    reference_name: str = "reference"

    @property
    def ok(self) -> bool:
        return self.time_problem is None and all(s.ok for s in self.signals)

    @property
    def failed(self) -> list[SignalComparison]:
        return [s for s in self.signals if not s.ok]

    def as_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "result": self.result_name, "reference": self.reference_name,
                "time_problem": self.time_problem, "interpolated": self.interpolated,
                "signals": [s.as_dict() for s in self.signals]}


def parse_tolerance(text: str) -> tuple[str, Tolerance]:
    """``"plant.p1=2"`` (atol) or ``"plant.p1=2,1e-5"`` (atol, rtol) -> (name, Tolerance)."""
    if "=" not in text:
        raise ValueError(f"{text!r}: expected SIGNAL=ATOL or SIGNAL=ATOL,RTOL")
    name, spec = text.split("=", 1)
    parts = spec.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"{text!r}: ATOL and RTOL must be numbers") from None
    if not 1 <= len(values) <= 2 or any(not (math.isfinite(v) and v >= 0) for v in values):
        raise ValueError(f"{text!r}: expected SIGNAL=ATOL or SIGNAL=ATOL,RTOL with numbers >= 0")
    return name.strip(), Tolerance(values[0], values[1] if len(values) > 1 else 0.0)


def _aligned(result: np.ndarray, t_ref: np.ndarray) -> tuple[np.ndarray | None, bool]:
    """Row indices of ``result`` at the reference's times, or (None, True) to interpolate."""
    t = result["time"]
    if len(t) == 0:
        return None, True
    idx = np.clip(np.searchsorted(t, t_ref), 0, len(t) - 1)
    prev = np.clip(idx - 1, 0, len(t) - 1)
    closer = np.abs(t[prev] - t_ref) < np.abs(t[idx] - t_ref)
    idx = np.where(closer, prev, idx)
    slack = 1e-9 * np.maximum(1.0, np.abs(t_ref))
    if np.all(np.abs(t[idx] - t_ref) <= slack):
        return idx, False
    return None, True


def compare_arrays(result: np.ndarray, reference: np.ndarray,
                   tolerances: Mapping[str, Tolerance] | None = None,
                   signals: Sequence[str] | None = None,
                   default: Tolerance = DEFAULT_TOLERANCE) -> Comparison:
    """Compare two structured arrays (``time`` first, as fmpy's read_csv gives them).

    ``signals`` (default: every column of the reference but time) are the ones compared;
    ``tolerances`` override :data:`TOLERANCES` per signal, ``default`` applies to the others."""
    tol = dict(TOLERANCES)
    tol.update(tolerances or {})
    names = list(signals) if signals is not None else [n for n in reference.dtype.names
                                                       if n != "time"]
    cmp = Comparison()
    t_ref = np.asarray(reference["time"], dtype=np.float64)
    t_res = np.asarray(result["time"], dtype=np.float64)
    if len(t_ref) and (len(t_res) == 0 or t_res[0] > t_ref[0] + 1e-9 * max(1.0, abs(t_ref[0]))
                       or t_res[-1] < t_ref[-1] - 1e-9 * max(1.0, abs(t_ref[-1]))):
        span = f"{t_res[0]:g} .. {t_res[-1]:g} s" if len(t_res) else "no rows"
        cmp.time_problem = (f"the result covers {span}, the reference {t_ref[0]:g} .."
                            f" {t_ref[-1]:g} s")
    idx, interpolate = _aligned(result, t_ref)
    cmp.interpolated = interpolate
    for name in names:
        sc = SignalComparison(name=name, tolerance=tol.get(name, default))
        cmp.signals.append(sc)
        if name not in (result.dtype.names or ()):
            sc.missing = True
            continue
        if name not in reference.dtype.names:
            raise KeyError(f"signal {name!r} is not in the reference")
        ref = np.asarray(reference[name], dtype=np.float64)
        if interpolate:
            res = np.interp(t_ref, t_res, np.asarray(result[name], dtype=np.float64))
        else:
            res = np.asarray(result[name], dtype=np.float64)[idx]
        diff = np.abs(res - ref)
        diff = np.where(np.isnan(res) != np.isnan(ref), np.inf,
                        np.where(np.isnan(res) & np.isnan(ref), 0.0, diff))
        bound = sc.tolerance.bound(ref)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(bound > 0, diff / bound, np.where(diff > 0, np.inf, 0.0))
        bad = ~(diff <= bound)
        sc.points = len(ref)
        sc.out = int(np.count_nonzero(bad))
        if sc.out:
            sc.first_out_time = float(t_ref[np.argmax(bad)])
        if len(ref):
            k = int(np.argmax(diff))
            sc.max_abs, sc.max_abs_time = float(diff[k]), float(t_ref[k])
            k = int(np.argmax(ratio))
            sc.max_ratio, sc.max_ratio_time = float(ratio[k]), float(t_ref[k])
            sc.result_value, sc.reference_value = float(res[k]), float(ref[k])
    return cmp


def compare_files(result_csv: str | Path, reference_csv: str | Path,
                  tolerances: Mapping[str, Tolerance] | None = None,
                  signals: Sequence[str] | None = None) -> Comparison:
    """Read two CSV files (fmpy's format) and compare them with :func:`compare_arrays`."""
    cmp = compare_arrays(read_csv(str(result_csv)), read_csv(str(reference_csv)), tolerances,
                         signals)
    cmp.result_name, cmp.reference_name = str(result_csv), str(reference_csv)
    return cmp


def format_comparison(cmp: Comparison, verbose: bool = False) -> str:
    """A text report: one line per differing signal (every signal with ``verbose``)."""
    lines = [f"{cmp.result_name} against {cmp.reference_name}"
             + (" (result interpolated to the reference's times)" if cmp.interpolated else "")]
    if cmp.time_problem:
        lines.append(f"  TIME: {cmp.time_problem}")
    for s in cmp.signals:
        if s.ok and not verbose:
            continue
        if s.missing:
            lines.append(f"  DIFF {s.name}: missing in the result")
            continue
        head = "ok  " if s.ok else "DIFF"
        line = (f"  {head} {s.name}: max |diff| {s.max_abs:.3g} at t = {s.max_abs_time:g} s;"
                f" worst {s.max_ratio:.3g} x tolerance ({s.tolerance.describe()})"
                f" at t = {s.max_ratio_time:g} s: {s.result_value!r} vs {s.reference_value!r}")
        if not s.ok:
            line += (f"; {s.out} of {s.points} points out of tolerance, the first at"
                     f" t = {s.first_out_time:g} s")
        lines.append(line)
    n_bad = len(cmp.failed)
    if cmp.ok:
        worst = max(cmp.signals, key=lambda s: s.max_ratio, default=None)
        tail = (f"; largest difference {worst.max_ratio:.3g} x its tolerance ({worst.name})"
                if worst is not None else "")
        lines.append(f"OK: {len(cmp.signals)} signals within tolerance{tail}")
    else:
        timed = [s for s in cmp.failed if s.first_out_time is not None]
        first = min(timed, key=lambda s: s.first_out_time, default=None)
        lines.append(f"FAILED: {n_bad} of {len(cmp.signals)} signals differ"
                     + (f", the earliest {first.name} at t = {first.first_out_time:g} s"
                        if first is not None else "")
                     + (", and the time ranges differ" if cmp.time_problem else ""))
    return "\n".join(lines)


def relative_differences(result: np.ndarray, reference: np.ndarray,
                         signals: Sequence[str] | None = None) -> dict[str, float]:
    """Per signal: max|result - reference| / max|reference| (1 where the reference is 0),
    over the common time points: how a libcosim run compares with the master's Jacobi run."""
    names = signals if signals is not None else [n for n in result.dtype.names[1:]
                                                 if n in reference.dtype.names]
    out = {}
    for name in names:
        scale = float(np.max(np.abs(reference[name]))) or 1.0
        out[name] = float(np.max(np.abs(result[name] - reference[name]))) / scale
    return out


# ---------------------------------------------------------------------------------------------
# for `check` on any result: name mapping, differing parameters, JUnit XML


def rename_columns(data: np.ndarray, *, prefix: str = "",
                   mapping: Mapping[str, str] | None = None,
                   wanted: Sequence[str] = ()) -> np.ndarray:
    """``data`` with columns renamed: ``mapping`` ({"angle": "plant.angle"}) first, then
    ``prefix`` prepended to every other column (but time) whose prefixed name is in ``wanted``
    (the reference's columns), so that a plain fmpy result (``angle``) lines up with a vsphs one
    (``plant.angle``). ValueError for a mapped column that does not exist or a name clash."""
    names = list(data.dtype.names or ())
    mapping = dict(mapping or {})
    unknown = [k for k in mapping if k not in names]
    if unknown:
        raise ValueError(f"--map {unknown[0]}=...: the result has no column {unknown[0]!r}"
                         f" (it has {', '.join(names[1:6])}{', ...' if len(names) > 6 else ''})")
    wanted_set = set(wanted)
    new = []
    for n in names:
        if n in mapping:
            new.append(mapping[n])
        elif prefix and n != "time" and (prefix + n in wanted_set or not wanted_set):
            new.append(prefix + n)
        else:
            new.append(n)
    if len(set(new)) != len(new):
        dup = next(n for n in new if new.count(n) > 1)
        raise ValueError(f"renaming gives two columns named {dup!r}")
    out = data.copy()
    out.dtype.names = tuple(new)
    return out


def parameter_differences(result: Mapping[str, Mapping[str, Any]],
                          reference: Mapping[str, Mapping[str, Any]]
                          ) -> list[tuple[str, Any, Any]]:
    """(fmu.name, result value, reference value) of every parameter recorded in both results'
    metadata whose values differ, or that only one of them records."""
    out = []
    for fmu in sorted(set(result) | set(reference)):
        a, b = result.get(fmu, {}), reference.get(fmu, {})
        for name in sorted(set(a) | set(b)):
            va, vb = a.get(name), b.get(name)
            if va != vb:
                out.append((f"{fmu}.{name}", va, vb))
    return out


def format_parameter_differences(diffs: Sequence[tuple[str, Any, Any]]) -> list[str]:
    if not diffs:
        return []
    lines = [f"PARAMETERS: {len(diffs)} differ between the result and the reference"
             " (the signal differences below may follow from them):"]
    for name, a, b in diffs:
        lines.append(f"  PARAM {name}: result {a!r}, reference {b!r}")
    return lines


def junit_xml(cmp: Comparison, parameter_diffs: Sequence[tuple[str, Any, Any]] = (),
              suite: str = "vsphs check") -> str:
    """A JUnit XML report: one test case per compared signal (failed when it differs or is
    missing), one for the time range, one for the recorded parameters."""
    from xml.sax.saxutils import quoteattr

    cases = []

    def case(name: str, failure: str | None, detail: str = "") -> None:
        head = f'  <testcase classname={quoteattr(suite)} name={quoteattr(name)}'
        if failure is None:
            cases.append(head + "/>")
        else:
            body = (f"<failure message={quoteattr(failure)}>"
                    f"{_xml_text(detail or failure)}</failure>")
            cases.append(head + ">" + body + "</testcase>")

    if parameter_diffs:
        detail = "\n".join(f"{n}: result {a!r}, reference {b!r}" for n, a, b in parameter_diffs)
        case("parameters", f"{len(parameter_diffs)} parameters differ", detail)
    else:
        case("parameters", None)
    case("time range", cmp.time_problem)
    for s in cmp.signals:
        if s.missing:
            case(s.name, "missing in the result")
        elif not s.ok:
            msg = (f"{s.out} of {s.points} points out of tolerance ({s.tolerance.describe()}),"
                   f" the first at t = {s.first_out_time:g} s; worst {s.max_ratio:.3g} x"
                   f" tolerance at t = {s.max_ratio_time:g} s: {s.result_value!r} vs"
                   f" {s.reference_value!r}")
            case(s.name, msg)
        else:
            case(s.name, None)
    failures = sum(1 for c in cases if "<failure" in c)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<testsuites><testsuite name={quoteattr(suite)} tests="{len(cases)}"'
            f' failures="{failures}" errors="0">\n'
            f"  <properties><property name=\"result\" value={quoteattr(cmp.result_name)}/>"
            f"<property name=\"reference\" value={quoteattr(cmp.reference_name)}/></properties>\n"
            + "\n".join(cases) + "\n</testsuite></testsuites>\n")


def _xml_text(text: str) -> str:
    from xml.sax.saxutils import escape
    return escape(text)
