"""PNG figures of one scenario run with several controllers (matplotlib, Agg, no pyplot state).

Signals are shown in the display units the FMUs declare for them (recorded in the result's
metadata): angles in deg, pump speed in rpm, pressures in bar, flow in L/min; a result without
that metadata falls back to degrees for angles and SI units otherwise. Each run is labelled by
its controller's name, or by its file name (or the label given) when two runs would share a
label, and drawn in its own colour; legends sit to the right of the axes, clear of the data;
titles name the scenario and the load the run actually had (``--set plant.load_mass=25``
shows 25 kg); timed events are marked by dotted red lines, the first end-stop contact and
relief-valve opening of each run (its warnings) by dashed lines. A CSV without the vsphs column
names (a plain fmpy result) is drawn column by column (``signals.png``), with units where its
metadata has them (or ``vsphs plot --units-from FMU`` takes them from the FMU,
:func:`vsphs.engine.results.annotate_from_model`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

from ..engine.results import Result
from .paper import CONTROLLERS

__all__ = ["Event", "FIGURES_STAMP_KEY", "figures_stamp", "plot_results", "true_x3"]

#: the PNG text key under which figures made for docs/ carry :func:`figures_stamp`
FIGURES_STAMP_KEY = "vsphs-figures"


def figures_stamp(scenario_path: str | Path) -> str:
    """What the figures of a scenario depend on besides the FMUs' numerics (which the shipped
    references guard): this module's source and the scenario file, as a SHA-256 prefix."""
    import hashlib
    h = hashlib.sha256(Path(__file__).read_bytes())
    h.update(Path(scenario_path).read_bytes())
    return h.hexdigest()[:20]

_DEG = 180.0 / math.pi
_NOM_J_A, _NOM_D_A = 0.15, 5.8442e-6    # the paper's Table 1, docs/model.md, used when a result lacks its parameters
_COLORS = {"pid": "tab:green", "seso": "tab:orange", "deso": "tab:blue"}
_CYCLE = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
          "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
_KNOWN = ("plant.angle", "reference.angle_ref", "controller.x2_hat", "plant.pump_speed",
          "plant.pump_energy", "controller.xe1_hat", "plant.p1", "plant.q_pump")


@dataclass(frozen=True)
class Event:
    """A timed event to mark: at ``time``, ``text`` (e.g. "plant.tau_ext = 5")."""

    time: float
    text: str


def _base_label(res: Result) -> str:
    c = res.controller
    return CONTROLLERS[c][1] if c in CONTROLLERS else (c or res.scenario)


class _Style:
    """Labels and colours of the runs of one set of figures."""

    def __init__(self, results: Sequence[Result], labels: Sequence[str] | None,
                 names: Sequence[str] | None):
        base = [_base_label(r) for r in results]
        if labels:
            self.labels = list(labels)
        elif len(set(base)) == len(base):
            self.labels = base
        else:
            self.labels = [f"{n} ({b})" if n and n != b else b
                           for n, b in zip(names or [r.scenario for r in results], base)]
            if len(set(self.labels)) != len(self.labels):
                self.labels = [f"{lab} #{i + 1}" for i, lab in enumerate(self.labels)]
        ctrl = [r.controller for r in results]
        unique_ctrl = len(set(ctrl)) == len(ctrl) and all(c in _COLORS for c in ctrl)
        self.colors = [_COLORS[c] if unique_ctrl else _CYCLE[i % len(_CYCLE)]
                       for i, c in enumerate(ctrl)]
        self._index = {id(r): i for i, r in enumerate(results)}

    def label(self, res: Result) -> str:
        return self.labels[self._index[id(res)]]

    def color(self, res: Result) -> str:
        return self.colors[self._index[id(res)]]


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)


def _mark_events(ax, events: Sequence[Event]) -> None:
    for i, ev in enumerate(events):
        ax.axvline(ev.time, color="tab:red", lw=0.9, ls=":",
                   label=f"event: {ev.text}" if i < 3 else None)


def _shown(res: Result, col: str, preferred: Sequence[str]) -> tuple[np.ndarray, str]:
    """``col`` in the first of ``preferred`` display units its FMU declares, else as stored
    with its own unit."""
    du = res.display_units.get(col, {})
    for name in preferred:
        if name in du:
            factor, offset = du[name]
            return res[col] * factor + offset, name
    return res[col], res.units.get(col) or "SI"


def _mark_warnings(ax, results: Sequence[Result], style: "_Style") -> None:
    """Dashed lines at each run's first end-stop contact and relief opening."""
    for r in results:
        for w in r.warnings:
            if w.get("kind") in ("end_stop", "relief"):
                ax.axvline(w["time"], color=style.color(r), lw=0.9, ls="--",
                           label=f"{style.label(r)}: {w['kind'].replace('_', ' ')}"
                           f" at {w['time']:.4g} s")


def _title(res: Result) -> str:
    """The scenario and what the run actually had: the load (the description's figures may
    be overridden by --set)."""
    mass = res.parameter("plant.load_mass")
    if mass is not None:
        return f"{res.scenario}, load {float(mass):g} kg"
    title = res.description or res.scenario
    return title if len(title) <= 90 else title[:87] + "..."


def true_x3(res: Result) -> np.ndarray:
    """x3 = (nom_D_A/nom_J_A)*(p1 - p2) [rad/s^2], with the controller's nominal parameters."""
    d_a = float(res.parameter("controller.nom_D_A", _NOM_D_A))
    j_a = float(res.parameter("controller.nom_J_A", _NOM_J_A))
    return (d_a / j_a) * (res["plant.p1"] - res["plant.p2"])


def _has(res: Result, *cols: str) -> bool:
    return all(c in res for c in cols)


def _has_observer(res: Result) -> bool:
    return res.controller in ("deso", "seso") or res.controller is None


def _save(fig: Figure, path: Path, stamp: str | None = None) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={FIGURES_STAMP_KEY: stamp} if stamp else None)
    return path


def _plain_columns(results: Sequence[Result], style: _Style, out: Path, prefix: str,
                   title: str) -> list[Path]:
    """One panel per column (up to 12) for results without the vsphs signal names."""
    cols: list[str] = []
    for r in results:
        cols += [c for c in r.columns if c != "time" and c not in cols
                 and np.issubdtype(r.data.dtype[c], np.number)]
    cols = cols[:12]
    if not cols:
        return []
    fig = Figure(figsize=(10, 2.2 * len(cols) + 0.6))
    axes = [fig.add_subplot(len(cols), 1, i + 1) for i in range(len(cols))]
    for ax, c in zip(axes, cols):
        for r in results:
            if c in r:
                ax.plot(r.time, r[c], lw=0.9, color=style.color(r), label=style.label(r))
        unit = next((r.units[c] for r in results if r.units.get(c)), "")
        ax.set_ylabel(f"{c} [{unit}]" if unit else c)
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    _legend(axes[0])
    axes[-1].set_xlabel("t [s]")
    return [_save(fig, out / f"{prefix}signals.png")]


def plot_results(results: Sequence[Result], out_dir: str | Path, prefix: str = "", *,
                 labels: Sequence[str] | None = None, names: Sequence[str] | None = None,
                 events: Sequence[Event] = (), stamp: str | None = None) -> list[Path]:
    """Write the figures for ``results`` (same scenario, one per controller) into ``out_dir``.
    ``stamp`` (:func:`figures_stamp`) is written into each PNG.
    A figure whose signals were not recorded is skipped. ``labels`` name the runs in the
    legends (default: the controllers' names, or ``names``, e.g. the file names, where those
    repeat); ``events`` are marked. Returns the files written (none: nothing to plot)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if labels is not None and len(labels) != len(results):
        raise ValueError(f"{len(labels)} labels for {len(results)} results")
    style = _Style(results, labels, names)
    _label, _color = style.label, style.color
    first = results[0] if results else None
    title = _title(first) if first is not None else ""
    written: list[Path] = []
    if results and not any(c in r for r in results for c in _KNOWN):
        return _plain_columns(results, style, out, prefix, title)

    def new(rows: int = 1, height: float = 3.2) -> tuple[Figure, list]:
        fig = Figure(figsize=(10.5, height * rows))
        axes = [fig.add_subplot(rows, 1, i + 1) for i in range(rows)]
        return fig, axes

    # 1. reference and angle
    sel = [r for r in results if _has(r, "plant.angle")]
    if sel:
        fig, (ax,) = new(height=4.0)
        ref = next((r for r in sel if "reference.angle_ref" in r), None)
        if ref is not None:
            ax.plot(ref.time, ref["reference.angle_ref"] * _DEG, "k--", lw=1.2, label="reference x1d")
        for r in sel:
            ax.plot(r.time, r["plant.angle"] * _DEG, lw=0.9, color=_color(r), label=_label(r))
        _mark_events(ax, events)
        _mark_warnings(ax, sel, style)
        ax.set(xlabel="t [s]", ylabel="angle [deg]",
               title=f"{title}: {'tracking' if ref is not None else 'angle'}")
        _legend(ax)
        ax.grid(alpha=0.3)
        written.append(_save(fig, out / f"{prefix}tracking.png", stamp))

    # 2. tracking errors
    sel = [r for r in results if _has(r, "plant.angle", "reference.angle_ref")]
    if sel:
        fig, (ax,) = new(height=4.0)
        for r in sel:
            e = (r["reference.angle_ref"] - r["plant.angle"]) * _DEG
            ax.plot(r.time, e, lw=0.8, color=_color(r), label=_label(r))
        if sel[0].metric_window:
            a, b = sel[0].metric_window
            ax.axvspan(a, b, color="0.9", zorder=0, label="metric window")
        _mark_events(ax, events)
        ax.set(xlabel="t [s]", ylabel="e = x1d - phi [deg]", title=f"{title}: tracking error")
        _legend(ax)
        ax.grid(alpha=0.3)
        written.append(_save(fig, out / f"{prefix}errors.png", stamp))

    obs = [r for r in results if _has_observer(r)]

    # 3. estimated vs plant velocity
    sel = [r for r in obs if _has(r, "controller.x2_hat", "plant.velocity")]
    if sel:
        fig, axes = new(len(sel))
        for ax, r in zip(axes, sel):
            ax.plot(r.time, r["plant.velocity"] * _DEG, "k", lw=1.0, label="plant velocity")
            ax.plot(r.time, r["controller.x2_hat"] * _DEG, lw=0.8, color=_color(r), ls="--",
                    label="x2_hat")
            ax.set(ylabel="[deg/s]", title=f"{_label(r)}: velocity estimate")
            _legend(ax)
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel("t [s]")
        written.append(_save(fig, out / f"{prefix}velocity.png", stamp))

    # 4. estimated vs true load-pressure term
    sel = [r for r in obs if _has(r, "controller.x3_hat", "plant.p1", "plant.p2")]
    if sel:
        fig, axes = new(len(sel))
        for ax, r in zip(axes, sel):
            ax.plot(r.time, true_x3(r), "k", lw=1.0, label="x3 = (D_A/J_A)(p1 - p2)")
            ax.plot(r.time, r["controller.x3_hat"], lw=0.8, color=_color(r), ls="--",
                    label="x3_hat")
            ax.set(ylabel="[rad/s^2]", title=f"{_label(r)}: load-pressure term estimate")
            _legend(ax)
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel("t [s]")
        written.append(_save(fig, out / f"{prefix}x3.png", stamp))

    # 5. lumped disturbance estimates
    sel = [r for r in obs if _has(r, "controller.xe1_hat") or _has(r, "controller.xe2_hat")]
    if sel:
        fig, (ax1, ax2) = new(2)
        for r in sel:
            if "controller.xe1_hat" in r:
                ax1.plot(r.time, r["controller.xe1_hat"], lw=0.8, color=_color(r), label=_label(r))
            if "controller.xe2_hat" in r and r.controller != "seso":
                ax2.plot(r.time, r["controller.xe2_hat"], lw=0.8, color=_color(r), label=_label(r))
        ax1.set(ylabel="xe1_hat [rad/s^3]", title=f"{title}: matched disturbance estimate (ESO)")
        ax2.set(xlabel="t [s]", ylabel="xe2_hat [rad/s^2]",
                title="mismatched disturbance estimate (DESO only)")
        for ax in (ax1, ax2):
            _legend(ax)
            ax.grid(alpha=0.3)
        written.append(_save(fig, out / f"{prefix}disturbances.png", stamp))

    # 6. pump speed and energy
    sel = [r for r in results if _has(r, "plant.pump_speed") or _has(r, "plant.pump_energy")]
    if sel:
        fig, (ax1, ax2) = new(2)
        speed_unit = "rad/s"
        for r in sel:
            if "plant.pump_speed" in r:
                v, speed_unit = _shown(r, "plant.pump_speed", ("rpm",))
                ax1.plot(r.time, v, lw=0.8, color=_color(r), label=_label(r))
            if "plant.pump_energy" in r:
                ax2.plot(r.time, r["plant.pump_energy"], lw=1.0, color=_color(r), label=_label(r))
        ax1.set(ylabel=f"pump speed [{speed_unit}]", title=f"{title}: pump")
        ax2.set(xlabel="t [s]", ylabel="pump energy [J]")
        for ax in (ax1, ax2):
            _legend(ax)
            ax.grid(alpha=0.3)
        written.append(_save(fig, out / f"{prefix}pump.png", stamp))

    # 7. chamber pressures and load pressure, with the relief setting
    sel = [r for r in results if _has(r, "plant.p1", "plant.p2")]
    if sel:
        fig, (ax1, ax2) = new(2, height=3.4)
        unit = "Pa"
        for r in sel:
            p1, unit = _shown(r, "plant.p1", ("bar",))
            p2, _ = _shown(r, "plant.p2", ("bar",))
            ax1.plot(r.time, p1, lw=0.8, color=_color(r), label=f"{_label(r)}: p1")
            ax1.plot(r.time, p2, lw=0.8, color=_color(r), ls="--", label=f"{_label(r)}: p2")
            ax2.plot(r.time, p1 - p2, lw=0.8, color=_color(r), label=_label(r))
        relief = sel[0].parameter("plant.p_relief")
        if relief is not None:
            factor = sel[0].display_units.get("plant.p1", {}).get(unit, [1.0, 0.0])[0]
            ax1.axhline(float(relief) * factor, color="0.4", lw=0.8, ls=":",
                        label=f"relief setting {float(relief) * factor:.4g} {unit}")
        _mark_events(ax1, events)
        _mark_warnings(ax1, sel, style)
        ax1.set(ylabel=f"chamber pressure [{unit}]", title=f"{title}: pressures")
        ax2.set(xlabel="t [s]", ylabel=f"load pressure p1 - p2 [{unit}]")
        for ax in (ax1, ax2):
            _legend(ax)
            ax.grid(alpha=0.3)
        written.append(_save(fig, out / f"{prefix}pressures.png", stamp))

    # 8. pump flow
    sel = [r for r in results if _has(r, "plant.q_pump")]
    if sel:
        fig, (ax,) = new()
        unit = "m3/s"
        for r in sel:
            q, unit = _shown(r, "plant.q_pump", ("L/min",))
            ax.plot(r.time, q, lw=0.8, color=_color(r), label=_label(r))
        _mark_events(ax, events)
        ax.set(xlabel="t [s]", ylabel=f"pump flow, net of leakage [{unit}]",
               title=f"{title}: flow")
        _legend(ax)
        ax.grid(alpha=0.3)
        written.append(_save(fig, out / f"{prefix}flow.png", stamp))

    return written
