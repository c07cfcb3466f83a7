"""PNG figures of one scenario run with several controllers (matplotlib, Agg, no pyplot state).

Angles and angular velocities are shown in degrees; the other signals in SI units. Each run is
labelled by its controller's name, or by its file name (or the label given) when two runs would
share a label, and drawn in its own colour; legends sit to the right of the axes, clear of the
data; titles are the scenario's description; timed events are marked by vertical lines. A CSV
without the vsphs column names (a plain fmpy result) is drawn column by column
(``signals.png``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

from ..engine.results import Result
from .paper import CONTROLLERS

__all__ = ["Event", "plot_results", "true_x3"]

_DEG = 180.0 / math.pi
_NOM_J_A, _NOM_D_A = 0.15, 5.8442e-6    # the paper's Table 1, docs/model.md, used when a result lacks its parameters
_COLORS = {"pid": "tab:green", "seso": "tab:orange", "deso": "tab:blue"}
_CYCLE = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
          "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
_KNOWN = ("plant.angle", "reference.angle_ref", "controller.x2_hat", "plant.pump_speed",
          "plant.pump_energy", "controller.xe1_hat")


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


def true_x3(res: Result) -> np.ndarray:
    """x3 = (nom_D_A/nom_J_A)*(p1 - p2) [rad/s^2], with the controller's nominal parameters."""
    d_a = float(res.parameter("controller.nom_D_A", _NOM_D_A))
    j_a = float(res.parameter("controller.nom_J_A", _NOM_J_A))
    return (d_a / j_a) * (res["plant.p1"] - res["plant.p2"])


def _has(res: Result, *cols: str) -> bool:
    return all(c in res for c in cols)


def _has_observer(res: Result) -> bool:
    return res.controller in ("deso", "seso") or res.controller is None


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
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
        ax.set_ylabel(c)
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    _legend(axes[0])
    axes[-1].set_xlabel("t [s]")
    return [_save(fig, out / f"{prefix}signals.png")]


def plot_results(results: Sequence[Result], out_dir: str | Path, prefix: str = "", *,
                 labels: Sequence[str] | None = None, names: Sequence[str] | None = None,
                 events: Sequence[Event] = ()) -> list[Path]:
    """Write the figures for ``results`` (same scenario, one per controller) into ``out_dir``.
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
    title = (first.description or first.scenario) if first is not None else ""
    if len(title) > 90:
        title = title[:87] + "..."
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
        ax.set(xlabel="t [s]", ylabel="angle [deg]", title=f"{title}: tracking")
        _legend(ax)
        ax.grid(alpha=0.3)
        written.append(_save(fig, out / f"{prefix}tracking.png"))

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
        written.append(_save(fig, out / f"{prefix}errors.png"))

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
        written.append(_save(fig, out / f"{prefix}velocity.png"))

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
        written.append(_save(fig, out / f"{prefix}x3.png"))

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
        written.append(_save(fig, out / f"{prefix}disturbances.png"))

    # 6. pump speed and energy
    sel = [r for r in results if _has(r, "plant.pump_speed") or _has(r, "plant.pump_energy")]
    if sel:
        fig, (ax1, ax2) = new(2)
        for r in sel:
            if "plant.pump_speed" in r:
                ax1.plot(r.time, r["plant.pump_speed"], lw=0.8, color=_color(r), label=_label(r))
            if "plant.pump_energy" in r:
                ax2.plot(r.time, r["plant.pump_energy"], lw=1.0, color=_color(r), label=_label(r))
        ax1.set(ylabel="pump speed [rad/s]", title=f"{title}: pump")
        ax2.set(xlabel="t [s]", ylabel="pump energy [J]")
        for ax in (ax1, ax2):
            _legend(ax)
            ax.grid(alpha=0.3)
        written.append(_save(fig, out / f"{prefix}pump.png"))

    return written
