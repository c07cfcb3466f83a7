#!/usr/bin/env python3
"""Draw docs/figures/circuit.png: the hydraulic circuit the plant FMU models.

    python docs/scripts/schematic.py [--out docs/figures/circuit.png]

Motor and bidirectional pump, the two lines to the vane actuator's chambers through the
pilot-operated check valves V1/V2, relief valves V3/V4 and anti-cavitation check valves V5/V6 to
the tank, the actuator with its encoder, the drum and the hanging load, and the sign
conventions (positive pump speed fills chamber 1; positive phi lifts the load; gravity pulls
towards negative phi). Symbols are simplified, not ISO 1219.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.patches import Circle, FancyArrowPatch, Polygon, Rectangle, Wedge

REPO = Path(__file__).resolve().parents[2]
LINE = dict(color="black", lw=1.6)


def _line(ax, *pts, **kw) -> None:
    xs, ys = zip(*pts)
    ax.plot(xs, ys, **{**LINE, **kw})


def _tank(ax, x: float, y: float) -> None:
    _line(ax, (x - 0.25, y + 0.12), (x - 0.25, y - 0.05), (x + 0.25, y - 0.05), (x + 0.25, y + 0.12))


def _check_valve(ax, x: float, y: float, up: bool, label: str) -> None:
    """A ball-and-seat check valve on a vertical line, letting flow through in the arrow's
    direction (up = from the tank below into the line above)."""
    s = 1 if up else -1
    ax.add_patch(Circle((x, y), 0.09, fill=False, **LINE))
    _line(ax, (x - 0.13, y + s * 0.13), (x, y - s * 0.02), (x + 0.13, y + s * 0.13))
    ax.text(x + 0.2, y, label, va="center", fontsize=9)


def _relief_valve(ax, x: float, y: float, label: str) -> None:
    ax.add_patch(Rectangle((x - 0.14, y - 0.2), 0.28, 0.4, fill=False, **LINE))
    ax.add_patch(FancyArrowPatch((x - 0.08, y + 0.15), (x + 0.08, y - 0.15), arrowstyle="-|>",
                                 mutation_scale=9, color="black", lw=1.2))
    _line(ax, (x + 0.14, y - 0.05), (x + 0.3, y + 0.02), (x + 0.22, y + 0.1), (x + 0.36, y + 0.17),
          lw=1.0)            # spring
    ax.text(x - 0.2, y, label, va="center", ha="right", fontsize=9)


def draw(out: Path) -> Path:
    fig = Figure(figsize=(11.8, 6.6))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 11.8)
    ax.set_ylim(0, 6.6)
    ax.set_aspect("equal")
    ax.axis("off")

    # motor and pump
    ax.add_patch(Circle((1.0, 3.2), 0.4, fill=False, **LINE))
    ax.text(1.0, 3.2, "M", ha="center", va="center", fontsize=13)
    _line(ax, (1.4, 3.2), (1.9, 3.2))
    ax.add_patch(Circle((2.4, 3.2), 0.5, fill=False, **LINE))
    ax.add_patch(Polygon([(2.25, 3.55), (2.55, 3.55), (2.4, 3.72)], color="black"))
    ax.add_patch(Polygon([(2.25, 2.85), (2.55, 2.85), (2.4, 2.68)], color="black"))
    ax.text(1.7, 1.1, "bidirectional pump: D_P,\nleakage C_t(p1 - p2)", ha="center",
            va="top", fontsize=8.5)
    ax.text(1.0, 4.35, "motor, speed w_p\n(command u =\npump_speed_cmd)", ha="center",
            va="bottom", fontsize=8.5)
    ax.add_patch(FancyArrowPatch((1.55, 3.75), (1.55, 2.65), connectionstyle="arc3,rad=-0.6",
                                 arrowstyle="-|>", mutation_scale=10, color="tab:blue"))

    # line A (top) and line B (bottom)
    yA, yB, xa = 4.9, 1.5, 6.3
    _line(ax, (2.4, 3.7), (2.4, yA), (xa, yA))
    _line(ax, (2.4, 2.7), (2.4, yB), (xa, yB))
    ax.text(2.5, yA + 0.12, "line A: p1", fontsize=9)
    ax.text(2.5, yB - 0.3, "line B: p2", fontsize=9)
    ax.add_patch(FancyArrowPatch((2.6, yA + 0.45), (3.5, yA + 0.45), arrowstyle="-|>",
                                 mutation_scale=10, color="tab:blue"))
    ax.text(3.55, yA + 0.45, "w_p > 0: flow into chamber 1", va="center", fontsize=8.5,
            color="tab:blue")

    # pilot-operated check valves V1, V2 on each line
    for y, name in ((yA, "V1"), (yB, "V2")):
        ax.add_patch(Rectangle((5.3, y - 0.18), 0.5, 0.36, facecolor="white", edgecolor="black", lw=1.6))
        ax.add_patch(Circle((5.5, y), 0.07, fill=False, lw=1.2))
        _line(ax, (5.62, y - 0.14), (5.58, y), (5.62, y + 0.14), lw=1.0)
        ax.text(5.55, y + 0.3 if y == yA else y - 0.42, name + "\n(pilot-operated)", ha="center",
                fontsize=8)
    _line(ax, (5.55, yA - 0.18), (5.55, yB + 0.18), ls="--", lw=0.8)   # cross pilots
    ax.text(5.7, 4.25, "pilot lines: open while\nthe pump runs; not\nmodelled otherwise",
            fontsize=7.5, va="center")

    # relief valves V3, V4 (line -> tank) and check valves V5, V6 (tank -> line)
    for x, y, down, rv, cv in ((3.4, yA, True, "V3", "V5"), (3.4, yB, False, "V4", "V6")):
        s = -1 if down else 1
        _line(ax, (x, y), (x, y + s * 1.25))
        _relief_valve(ax, x, y + s * 0.6, rv + "\np_relief")
        _tank(ax, x, y + s * 1.25 - 0.1 if down else y + s * 1.25 + 0.05)
        _line(ax, (x + 1.0, y), (x + 1.0, y + s * 1.25))
        _check_valve(ax, x + 1.0, y + s * 0.6, up=down, label=cv + "\np_crack")
        _tank(ax, x + 1.0, y + s * 1.25 - 0.1 if down else y + s * 1.25 + 0.05)
    ax.text(3.9, 3.2 + 0.15, "tank, p_tank = 0 (gauge)", ha="center", fontsize=8)

    # rotary actuator: a circle, a vane, two chambers
    cx, cy, r = 7.6, 3.2, 1.05
    ax.add_patch(Circle((cx, cy), r, fill=False, lw=2.0))
    ax.add_patch(Wedge((cx, cy), r - 0.05, 95, 200, color="tab:red", alpha=0.18))
    ax.add_patch(Wedge((cx, cy), r - 0.05, -160, 85, color="tab:green", alpha=0.18))
    ax.add_patch(Rectangle((cx - 0.06, cy), 0.12, r - 0.05, color="0.35"))     # fixed barrier
    vane = math.radians(200)
    _line(ax, (cx, cy), (cx + (r - 0.05) * math.cos(vane), cy + (r - 0.05) * math.sin(vane)),
          lw=4, color="0.2")
    ax.add_patch(Circle((cx, cy), 0.16, color="0.2"))
    ax.text(cx - 0.42, cy + 0.3, "chamber 1\nV1 = V01 + D_A phi", fontsize=7.5, ha="center")
    ax.text(cx + 0.4, cy - 0.7, "chamber 2\nV2 = V02 - D_A phi", fontsize=7.5, ha="center")
    _line(ax, (xa, yA), (cx - 0.35, yA), (cx - 0.35, cy + r - 0.05))
    _line(ax, (xa, yB), (cx + 0.35, yB), (cx + 0.35, cy - r + 0.05))
    ax.text(cx + 0.2, yA + 0.75, "vane rotary actuator: D_A, J_A,\nfriction B w + A_f tanh(w/v_s)",
            ha="center", fontsize=8.5)
    a0, a1, rr = math.radians(208), math.radians(250), 0.78
    ax.add_patch(FancyArrowPatch((cx + rr * math.cos(a0), cy + rr * math.sin(a0)),
                                 (cx + rr * math.cos(a1), cy + rr * math.sin(a1)),
                                 connectionstyle="arc3,rad=0.25", arrowstyle="-|>",
                                 mutation_scale=12, color="tab:blue", lw=1.6))
    ax.text(cx - 1.05, cy - 1.05, "phi > 0: vane turns\ncounter-clockwise, V1 grows",
            color="tab:blue", fontsize=8, ha="center", va="top")

    # encoder, drum and load
    ax.add_patch(Rectangle((cx + r + 0.1, cy + 0.45), 0.55, 0.35, fill=False, **LINE))
    ax.text(cx + r + 0.37, cy + 0.62, "enc.", ha="center", va="center", fontsize=7.5)
    ax.text(cx + r + 0.75, cy + 0.62, "phi_meas\n(5000 ppr x4)", va="center", fontsize=7.5)
    dx = cx + r + 0.55
    ax.add_patch(Circle((dx, cy - 0.2), 0.3, fill=False, lw=1.8))
    ax.text(dx - 0.3, cy - 0.72, "drum r_d\n(on the shaft)", fontsize=8, ha="center")
    _line(ax, (cx + 0.16, cy - 0.2), (dx, cy - 0.2), lw=1.0, ls=":")
    _line(ax, (dx + 0.3, cy - 0.2), (dx + 0.3, 1.35), lw=1.0)
    ax.add_patch(Rectangle((dx + 0.05, 0.85), 0.5, 0.5, facecolor="0.75", edgecolor="black"))
    ax.text(dx + 0.3, 1.1, "m", ha="center", va="center", fontsize=11)
    ax.add_patch(FancyArrowPatch((dx + 0.75, 1.35), (dx + 0.75, 0.7), arrowstyle="-|>",
                                 mutation_scale=12, color="tab:purple"))
    ax.text(dx + 0.83, 1.0, "g: torque m g r_d\npulls towards\nphi < 0", fontsize=7.5,
            color="tab:purple", va="center")

    ax.text(0.2, 6.15, "Circuit of the plant FMU (vsphs_plant); pressures gauge, tank = 0."
            " phi = 0 where V1 = V01 and V2 = V02; the runs start at phi0 = 5 deg.",
            fontsize=9)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "docs" / "figures" / "circuit.png"))
    args = ap.parse_args(argv)
    print(f"wrote {draw(Path(args.out))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
