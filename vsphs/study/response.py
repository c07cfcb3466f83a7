"""What a controls engineer reads off a run besides M_e, mu_e and sigma_e (docs/metrics.md):

- step metrics of a response y(t) to a step of the reference from y0 to r: rise time (10 % to
  90 % of r - y0), settling time (2 % band), overshoot, steady-state error;
- error integrals IAE, ISE, ITAE over a window;
- the closed loop's frequency response from a chirp or multisine run: T(f) = P_ry / P_rr and,
  where the error is recorded, S(f) = P_re / P_rr (scipy.signal.csd and welch), with the
  coherence of each estimate; the bandwidth (first frequency where |T| falls below -3 dB) and
  the margins of the loop gain L = T / S (phase margin at |L| = 1, gain margin at the phase
  crossing of -180 deg), read where the coherence is at least :data:`MIN_COHERENCE`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FrequencyResponse", "MIN_COHERENCE", "StepMetrics", "error_integrals",
           "frequency_response", "hydraulic_figures", "plot_bode", "run_frequency_response",
           "step_metrics"]

MIN_COHERENCE = 0.9


@dataclass
class StepMetrics:
    rise_time: float | None        # s, 10 % -> 90 % of the step
    settling_time: float | None    # s after the step, last exit from the 2 % band
    overshoot: float               # % of the step, 0 without one
    steady_state_error: float      # r - y averaged over the last 10 % of the window

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """First time y reaches level (rising), linearly interpolated between samples."""
    idx = np.flatnonzero(y >= level)
    if not len(idx):
        return None
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    y0, y1 = y[i - 1], y[i]
    return float(t[i - 1] + (level - y0) * (t[i] - t[i - 1]) / (y1 - y0))


def step_metrics(t: np.ndarray, y: np.ndarray, *, y0: float, r: float, t_step: float = 0.0,
                 band: float = 0.02) -> StepMetrics:
    """Step metrics of y after a step of the reference from y0 to r at t_step (samples t >=
    t_step are used). The response is normalized, z = (y - y0)/(r - y0), so a step down is
    scored as a step up."""
    if r == y0:
        raise ValueError("a step needs r != y0")
    keep = t >= t_step
    t, z = np.asarray(t)[keep] - t_step, (np.asarray(y)[keep] - y0) / (r - y0)
    t10, t90 = _crossing(t, z, 0.1), _crossing(t, z, 0.9)
    rise = t90 - t10 if t10 is not None and t90 is not None else None
    outside = np.flatnonzero(np.abs(z - 1.0) > band)
    if not len(outside):
        settle = 0.0
    elif outside[-1] == len(z) - 1:
        settle = None          # still outside at the end
    else:
        settle = float(t[outside[-1] + 1])
    overshoot = max(0.0, float(z.max()) - 1.0) * 100.0
    tail = z[int(0.9 * len(z)):]
    sse = float((1.0 - tail.mean()) * (r - y0))
    return StepMetrics(rise, settle, overshoot, sse)


def error_integrals(t: np.ndarray, e: np.ndarray, window: tuple[float, float] | None = None
                    ) -> dict[str, float]:
    """IAE = int |e| dt, ISE = int e^2 dt, ITAE = int (t - t_a)|e| dt over the window [t_a,
    t_b] (trapezoidal rule on the samples; e in the caller's unit)."""
    t, e = np.asarray(t, dtype=float), np.asarray(e, dtype=float)
    if window is not None:
        keep = (t >= window[0]) & (t <= window[1])
        t, e = t[keep], e[keep]
    tau = t - t[0]
    return {"IAE": float(np.trapezoid(np.abs(e), t)), "ISE": float(np.trapezoid(e * e, t)),
            "ITAE": float(np.trapezoid(tau * np.abs(e), t))}


@dataclass
class FrequencyResponse:
    f: np.ndarray                  # Hz
    T: np.ndarray                  # complex, y / r
    coherence_T: np.ndarray
    S: np.ndarray | None = None    # complex, e / r
    coherence_S: np.ndarray | None = None
    bandwidth: float | None = None             # Hz, |T| < -3 dB first
    phase_margin: float | None = None          # deg
    crossover: float | None = None             # Hz, |L| = 1
    gain_margin: float | None = None           # dB
    phase_crossover: float | None = None       # Hz, angle(L) = -180 deg
    f_band: tuple[float, float] = (0.0, 0.0)   # where the estimate is trusted

    def summary(self) -> dict[str, Any]:
        return {"bandwidth_Hz": self.bandwidth, "phase_margin_deg": self.phase_margin,
                "crossover_Hz": self.crossover, "gain_margin_dB": self.gain_margin,
                "phase_crossover_Hz": self.phase_crossover,
                "trusted_band_Hz": list(self.f_band), "min_coherence": MIN_COHERENCE}


def _first_crossing(f: np.ndarray, x: np.ndarray, level: float) -> float | None:
    """First f where x goes from >= level to < level, interpolated in x between bins."""
    below = np.flatnonzero((x[1:] < level) & (x[:-1] >= level))
    if not len(below):
        return None
    i = int(below[0])
    return float(f[i] + (level - x[i]) * (f[i + 1] - f[i]) / (x[i + 1] - x[i]))


def frequency_response(t: np.ndarray, r: np.ndarray, y: np.ndarray, *,
                       f_range: tuple[float, float] | None = None,
                       segment: float | None = None) -> FrequencyResponse:
    """T = P_ry/P_rr from uniformly sampled r (reference) and y (output), S = P_re/P_rr with
    e = r - y; Welch's method with Hann segments of ``segment`` seconds (default a quarter of
    the record, 50 % overlap), means removed. ``f_range`` limits the trusted band to the
    frequencies the excitation covers (a chirp's f0..f1)."""
    from scipy.signal import coherence, csd, welch
    t, r, y = (np.asarray(a, dtype=float) for a in (t, r, y))
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    nper = int(round((segment or (t[-1] - t[0]) / 4.0) * fs))
    nper = max(16, min(nper, len(t)))
    kw = {"fs": fs, "nperseg": nper, "detrend": "constant", "window": "hann"}
    e = r - y
    f, prr = welch(r, **kw)
    _, pry = csd(r, y, **kw)
    _, pre = csd(r, e, **kw)
    _, cy = coherence(r, y, **kw)
    _, ce = coherence(r, e, **kw)
    with np.errstate(divide="ignore", invalid="ignore"):
        T, S = pry / prr, pre / prr
    lo, hi = f_range if f_range is not None else (f[1], f[-1])
    trusted = (f >= lo) & (f <= hi) & (cy >= MIN_COHERENCE) & (f > 0)
    fr = FrequencyResponse(f=f, T=T, coherence_T=cy, S=S, coherence_S=ce,
                           f_band=(float(lo), float(hi)))
    if not trusted.any():
        return fr
    ft, mag = f[trusted], 20 * np.log10(np.abs(T[trusted]))
    fr.bandwidth = _first_crossing(ft, mag - mag[0], -3.0)
    both = trusted & (ce >= MIN_COHERENCE)
    if both.any():
        fb = f[both]
        L = T[both] / S[both]
        lmag = 20 * np.log10(np.abs(L))
        phase = np.degrees(np.unwrap(np.angle(L)))
        wc = _first_crossing(fb, lmag, 0.0)
        if wc is not None:
            fr.crossover = wc
            fr.phase_margin = float(180.0 + np.interp(wc, fb, phase))
        wp = _first_crossing(fb, phase, -180.0)
        if wp is not None:
            fr.phase_crossover = wp
            fr.gain_margin = float(-np.interp(wp, fb, lmag))
    return fr


def plot_bode(fr: FrequencyResponse, path: str | Path, title: str = "") -> Path:
    """Bode diagram of T (and S), with the coherence; bins below MIN_COHERENCE drawn faint."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(8, 8), layout="constrained")
    ax_m, ax_p, ax_c = fig.subplots(3, 1, sharex=True)
    sel = (fr.f >= fr.f_band[0]) & (fr.f <= fr.f_band[1]) & (fr.f > 0)
    f = fr.f[sel]
    for name, H, coh, color in (("T = y/r", fr.T, fr.coherence_T, "C0"),
                                ("S = e/r", fr.S, fr.coherence_S, "C1")):
        if H is None:
            continue
        H, coh = H[sel], coh[sel]
        good = coh >= MIN_COHERENCE
        mag, ph = 20 * np.log10(np.abs(H)), np.degrees(np.unwrap(np.angle(H)))
        ax_m.semilogx(f, np.where(good, mag, np.nan), color=color, label=name)
        ax_m.semilogx(f, mag, color=color, alpha=0.25)
        ax_p.semilogx(f, np.where(good, ph, np.nan), color=color)
        ax_p.semilogx(f, ph, color=color, alpha=0.25)
        ax_c.semilogx(f, coh, color=color, label=f"coherence of {name.split()[0]}")
    ax_m.axhline(-3.0, color="0.5", lw=0.8, ls=":")
    if fr.bandwidth:
        ax_m.axvline(fr.bandwidth, color="C0", lw=0.8, ls="--",
                     label=f"bandwidth {fr.bandwidth:.3g} Hz")
    ax_c.axhline(MIN_COHERENCE, color="0.5", lw=0.8, ls=":")
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_c.set_ylabel("coherence")
    ax_c.set_xlabel("frequency [Hz]")
    ax_c.set_ylim(0, 1.05)
    ax_m.legend(loc="lower left")
    ax_c.legend(loc="lower left")
    pm = f", phase margin {fr.phase_margin:.1f} deg at {fr.crossover:.3g} Hz" \
        if fr.phase_margin is not None else ""
    ax_m.set_title((title + "\n" if title else "") + "closed loop from the chirp" + pm)
    for ax in (ax_m, ax_p, ax_c):
        ax.grid(True, which="both", alpha=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def hydraulic_figures(result: Any) -> dict[str, Any]:
    """IAE/ISE/ITAE of the tracking error in degrees over the metric window, and per plant the
    peak chamber pressures [bar] and the share of rows at or above the relief setting."""
    from .metrics import _error_pair, tracking_error
    out: dict[str, Any] = {}
    pair = _error_pair(result)
    if pair is not None and len(result.data) > 1:
        window = result.metric_window or (result.start_time, result.stop_time)
        e = tracking_error(result.data, *pair)
        out["error_integrals"] = {**error_integrals(result.time, e, window),
                                  "unit": "deg*s (IAE), deg^2*s (ISE), deg*s^2 (ITAE)"}
    for fmu, values in result.parameters.items():
        cols = [f"{fmu}.p1", f"{fmu}.p2"]
        if all(c in result for c in cols) and len(result.data):
            relief = values.get("p_relief")
            entry = {f"peak_{c.split('.')[1]}_bar": float(result[c].max()) / 1e5 for c in cols}
            if relief is not None:
                entry["relief_share"] = float(np.mean((result[cols[0]] >= relief)
                                                      | (result[cols[1]] >= relief)))
            out[fmu] = entry
    return out


def run_frequency_response(result: Any, f_range: tuple[float, float] | None = None
                           ) -> FrequencyResponse:
    """The closed loop's response from a run: r and y are the [metrics] error pair (the
    reference and the measured angle), over the metric window."""
    from .metrics import _error_pair
    pair = _error_pair(result)
    if pair is None:
        raise ValueError(f"{result.scenario}: the frequency response needs the [metrics] error"
                         " pair (reference, output) recorded")
    window = result.metric_window or (result.start_time, result.stop_time)
    t = result.time
    keep = (t >= window[0]) & (t <= window[1])
    return frequency_response(t[keep], result[pair[0]][keep], result[pair[1]][keep],
                              f_range=f_range)
