"""PNG figures of one scenario run with several controllers (matplotlib, Agg, no pyplot state).

Angles and angular velocities are shown in degrees; the other signals in SI units."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

from .results import Result
from .study import CONTROLLERS

__all__ = ["plot_results", "true_x3"]

_DEG = 180.0 / math.pi
_NOM_J_A, _NOM_D_A = 0.15, 5.8442e-6    # SPEC Table 1, used when a result lacks its parameters
_COLORS = {"pid": "tab:green", "seso": "tab:orange", "deso": "tab:blue"}


def _label(res: Result) -> str:
    c = res.controller
    return CONTROLLERS[c][1] if c in CONTROLLERS else (c or res.scenario)


def _color(res: Result) -> str | None:
    return _COLORS.get(res.controller or "")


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


def plot_results(results: Sequence[Result], out_dir: str | Path, prefix: str = "") -> list[Path]:
    """Write the figures for ``results`` (same scenario, one per controller) into ``out_dir``.
    A figure whose signals were not recorded is skipped. Returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    title = results[0].scenario if results else ""
    written: list[Path] = []

    def new(rows: int = 1, height: float = 3.2) -> tuple[Figure, list]:
        fig = Figure(figsize=(9, height * rows))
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
        ax.set(xlabel="t [s]", ylabel="angle [deg]", title=f"{title}: tracking")
        ax.legend(loc="best", fontsize=8)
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
        ax.set(xlabel="t [s]", ylabel="e = x1d - phi [deg]", title=f"{title}: tracking error")
        ax.legend(loc="best", fontsize=8)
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
            ax.legend(loc="best", fontsize=8)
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
            ax.legend(loc="best", fontsize=8)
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
            if ax.lines:
                ax.legend(loc="best", fontsize=8)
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
            if ax.lines:
                ax.legend(loc="best", fontsize=8)
            ax.grid(alpha=0.3)
        written.append(_save(fig, out / f"{prefix}pump.png"))

    return written
