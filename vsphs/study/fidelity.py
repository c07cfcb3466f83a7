"""The fidelity study of docs/fidelity.md: how the controller's discretization, the parameters
the paper does not give and the plant's external leakage move the simulated case studies, shown
beside the rig figures of docs/metrics.md.

    python -m vsphs.study.fidelity [--out-dir docs/fidelity] [--fmu-dir DIR]     (or `make fidelity`)

writes ``results.md`` (every table of the study), ``results.json`` (the same numbers) and the
figures ``*.png`` into the output folder. Runs are Gauss-Seidel, h = Ts = 1 ms, both paper
cases; about 150 runs, a few minutes on one core.

The defaults are not chosen here: each follows a rule stated in docs/controller.md and
docs/model.md before any comparison with the rig (the observers by convergence to their
continuous limit, tau1 = tau2 by the command-jump bound MAX_JUMP, C_e by the drain rule). The
tables show what each rule's parameter does, and the mean relative difference of the four OFRBC
M_e figures from the rig's is reported for information, not optimized.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from .master import System
from .metrics import metrics_of
from ..engine.results import Result
from .enumerations import ObserverDiscretization
from .paper import PAPER_RIG, controller_mode
from .scenario import load_scenario

__all__ = ["Variant", "criterion", "main", "run_study"]

REPO = Path(__file__).resolve().parents[2]
CASES = (("case1_slow", 1), ("case2_fast", 2))
CTRLS = ("pid", "seso", "deso")
OFRBC = ("seso", "deso")
NAMES = {"pid": "VF-PID", "seso": "SESO-OFRBC", "deso": "DESO-OFRBC"}
# docs/metrics.md: the rig's M_e, sigma_e [deg]
C_T = 4.267e-12         # Table 1 total leakage [m^3/(s*Pa)]
_DEG = 180.0 / math.pi

# docs/controller.md's reference algorithm (forward Euler, tau = 2 ms) on the plant without a drain
OLD = {"controller.discretization": ObserverDiscretization.REFERENCE_EULER, "controller.observer_substeps": 1,
       "controller.tau1": 2e-3, "controller.tau2": 2e-3, "plant.C_e": 0.0}
# The defaults (variables.def), written out so that the study states them
NEW = {"controller.discretization": ObserverDiscretization.ROSENBROCK2, "controller.observer_substeps": 0,
       "controller.tau1": 1.75e-3, "controller.tau2": 1.75e-3, "plant.C_e": 4.69e-14}
# The largest per-sample command change a pump motor can follow (tests/fmu/test_discretization.py,
# MAX_JUMP): about 1e5 rad/s^2 of peak acceleration times Ts = 1 ms
MAX_JUMP = 100.0


@dataclass
class Variant:
    label: str
    settings: dict[str, Any]
    controllers: Sequence[str] = CTRLS
    metrics: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)

    def overrides(self) -> dict[str, Any]:
        return dict(self.settings)


def euler_warns(settings: Mapping[str, Any], nom_B: float = 50.0, nom_A_f: float = 45.0,
                nom_J_A: float = 0.15, Ts: float = 1e-3) -> bool:
    """The controller's warning condition (fmu/controller/model.c): forward Euler with
    Ts/substeps*(nom_B + nom_A_f/v_s)/nom_J_A >= 2."""
    disc = settings.get("controller.discretization", ObserverDiscretization.ROSENBROCK2)
    if disc in (ObserverDiscretization.LINEARLY_IMPLICIT, ObserverDiscretization.ROSENBROCK2):
        return False
    v_s = settings.get("controller.v_s", 0.01)
    slope = (nom_B + nom_A_f / v_s) / nom_J_A
    n = settings.get("controller.observer_substeps", 0)
    if n == 0:  # automatic (fmu/controller/controller.c, controller_substeps)
        n = 1
        if disc != ObserverDiscretization.REFERENCE_EULER:
            while n < 1024 and Ts * slope > n:
                n *= 2
    return Ts / n * slope >= 2.0


def criterion(metrics: Mapping[str, Mapping[str, Mapping[str, float]]]) -> tuple[float, bool]:
    """(mean relative difference of the four OFRBC M_e from the rig's, DESO < SESO in both)."""
    rel, order = [], True
    for case, n in CASES:
        m = metrics[case]
        for c in OFRBC:
            rel.append(abs(m[c]["M_e"] / PAPER_RIG[n][c][0] - 1.0))
        order = order and m["deso"]["M_e"] < m["seso"]["M_e"]
    return float(np.mean(rel)), order


def _reversal_peaks(res: Result, window: tuple[float, float]) -> dict[str, float]:
    """Where |e| peaks: the mean delay of each half period's peak after the reference's velocity
    reversal before it, the largest chamber pressure at the peaks and x2_hat - w there."""
    t = res.time
    e = (res["reference.angle_ref"] - res["plant.angle"]) * _DEG
    v = np.gradient(res["reference.angle_ref"], t)
    rev = np.flatnonzero(np.diff(np.sign(v)) != 0)
    rev_t = t[rev]
    rev_t = rev_t[(rev_t >= window[0] - 1.0) & (rev_t < window[1])]
    delays, pmax, lag = [], [], []
    for a, b in zip(rev_t, list(rev_t[1:]) + [window[1]]):
        sel = np.flatnonzero((t >= max(a, window[0])) & (t < b))
        if len(sel) < 10:
            continue
        i = sel[np.argmax(np.abs(e[sel]))]
        delays.append(t[i] - a)
        pmax.append(max(res["plant.p1"][i], res["plant.p2"][i]))
        if "controller.x2_hat" in res:
            lag.append(res["controller.x2_hat"][i] - res["plant.velocity"][i])
    return {"peak_delay_s": float(np.mean(delays)) if delays else float("nan"),
            "p_max_at_peak_MPa": float(np.max(pmax)) / 1e6 if pmax else float("nan"),
            "x2h_minus_w_at_peak": float(np.mean(np.abs(lag))) if lag else float("nan")}


class Study:
    def __init__(self, fmu_dir: str | Path | None, log=print):
        self.log = log
        self.scenarios = {c: load_scenario(REPO / "scenarios" / f"{c}.toml", fmu_dir=fmu_dir)
                          for c, _ in CASES}
        self.systems = {c: System(sc) for c, sc in self.scenarios.items()}
        self.runs = 0

    def close(self) -> None:
        for s in self.systems.values():
            s.close()

    def run(self, case: str, ctrl: str, settings: Mapping[str, Any]) -> Result:
        self.runs += 1
        return self.systems[case].run(
            parameters={**settings, "controller.mode": controller_mode(ctrl)}, progress=False)

    def evaluate(self, v: Variant) -> Variant:
        for case, _ in CASES:
            v.metrics[case] = {}
            for ctrl in v.controllers:
                res = self.run(case, ctrl, v.overrides())
                m = metrics_of(res)
                u = res["controller.pump_speed_cmd"]
                entry = {"M_e": m.M_e, "sigma_e": m.sigma_e, "mu_e": m.mu_e,
                         "max_jump": float(np.abs(np.diff(u)).max()),
                         "p_mean_end_MPa": float(0.5 * (res["plant.p1"][-1] + res["plant.p2"][-1]) / 1e6)}
                entry.update(_reversal_peaks(res, m.window))
                v.metrics[case][ctrl] = entry
        self.log(f"  {v.label}: " + _brief(v))
        return v


def _brief(v: Variant) -> str:
    parts = []
    for case, _ in CASES:
        parts.append("/".join(f"{v.metrics[case][c]['M_e']:.3f}" for c in v.controllers))
    s = "  ".join(parts)
    if all(c in v.controllers for c in OFRBC):
        mrd, order = criterion(v.metrics)
        s += f"  mrd {100 * mrd:.1f} %{'' if order else ' (order broken)'}"
    return s


def _fmt(x: float, nd: int = 3) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def table_full(variants: Sequence[Variant]) -> list[str]:
    """Per variant, case and controller: M_e / sigma_e / mu_e beside the rig, max jump."""
    lines = ["| setting | warns | case | controller | M_e | M_e rig | sigma_e | sigma_e rig | "
             "mu_e | max cmd jump [rad/s] | peak after reversal [s] | max p at peaks [MPa] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for v in variants:
        for case, n in CASES:
            for c in v.controllers:
                m = v.metrics[case][c]
                lines.append(
                    f"| {v.label} | {'yes' if euler_warns(v.settings) and c != 'pid' else 'no'} "
                    f"| {n} | {NAMES[c]} | {_fmt(m['M_e'])} | {PAPER_RIG[n][c][0]} | "
                    f"{_fmt(m['sigma_e'])} | {PAPER_RIG[n][c][1]} | {_fmt(m['mu_e'])} | "
                    f"{m['max_jump']:.0f} | {_fmt(m['peak_delay_s'], 2)} | "
                    f"{_fmt(m['p_max_at_peak_MPa'], 1)} |")
    return lines


def table_sigma(variants: Sequence[Variant]) -> list[str]:
    """sigma_e of DESO and SESO on both cases beside the rig's."""
    lines = ["| setting | case 1 DESO sigma_e | case 1 SESO sigma_e | case 2 DESO sigma_e | "
             "case 2 SESO sigma_e |", "|---|---|---|---|---|"]
    for v in variants:
        lines.append(f"| {v.label} | " + " | ".join(
            _fmt(v.metrics[case][c]["sigma_e"]) for case, _ in CASES for c in ("deso", "seso")) + " |")
    lines.append(f"| rig (docs/metrics.md) | {PAPER_RIG[1]['deso'][1]} | {PAPER_RIG[1]['seso'][1]} | "
                 f"{PAPER_RIG[2]['deso'][1]} | {PAPER_RIG[2]['seso'][1]} |")
    return lines


def table_criterion(variants: Sequence[Variant]) -> list[str]:
    lines = ["| setting | warns | case 1 DESO M_e | case 1 SESO M_e | case 2 DESO M_e | "
             "case 2 SESO M_e | mean rel. diff. from rig | DESO < SESO in both | "
             "largest command jump, case 1 / case 2 [rad/s per sample] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for v in variants:
        mrd, order = criterion(v.metrics)
        vals = [v.metrics[case][c]["M_e"] for case, _ in CASES for c in ("deso", "seso")]
        jumps = [max(v.metrics[case][c]["max_jump"] for c in OFRBC) for case, _ in CASES]
        lines.append(f"| {v.label} | {'yes' if euler_warns(v.settings) else 'no'} | "
                     + " | ".join(_fmt(x) for x in vals)
                     + f" | {100 * mrd:.1f} % | {'yes' if order else 'no'} | "
                     + " / ".join(f"{j:.0f}" for j in jumps)
                     + (" (beyond the motor)" if max(jumps) >= MAX_JUMP else "") + " |")
    lines.append(f"| rig (docs/metrics.md) | | {PAPER_RIG[1]['deso'][0]} | {PAPER_RIG[1]['seso'][0]} | "
                 f"{PAPER_RIG[2]['deso'][0]} | {PAPER_RIG[2]['seso'][0]} | | yes | |")
    return lines


# ---------------------------------------------------------------------------------------------
# leakage, pressure level, drift and creep


def creep_settings() -> dict[str, Any]:
    """A constant reference after a smooth 20 deg step at 1-2 s, 40 s (case 1's scenario,
    10 kg): what the controllers do while nothing moves."""
    return {"reference.shape": 2, "reference.amplitude": math.radians(20.0),
            "reference.t_start": 1.0, "reference.duration": 1.0}


def leakage_study(study: Study, base: Mapping[str, Any], factors: Sequence[float]
                  ) -> tuple[list[str], dict[str, Any], dict[float, Result], dict[float, Result]]:
    lines = ["| C_e / C_t | C_e [m^3/(s Pa)] | case 1 DESO: (p1+p2)/2 at 5 s / 20 s / 40 s [MPa] | "
             "xe1_hat mean 10-15 s / 35-40 s [rad/s^3] | creep, DESO mean e 3-5 s / 35-40 s [deg] | "
             "creep, SESO [deg] | case 1 M_e D/S | case 2 M_e D/S |",
             "|---|---|---|---|---|---|---|---|"]
    data: dict[str, Any] = {}
    c1_runs, creep_runs = {}, {}
    for f in factors:
        s = {**base, "plant.C_e": f * C_T}
        r = study.run("case1_slow", "deso", s)
        c1_runs[f] = r
        t = r.time

        def at(x: float) -> float:
            i = int(np.searchsorted(t, x - 1e-9))
            return 0.5 * (r["plant.p1"][i] + r["plant.p2"][i]) / 1e6

        def mean_in(res: Result, col: str, a: float, b: float) -> float:
            sel = (res.time >= a) & (res.time <= b)
            return float(np.mean(res[col][sel]))

        xe_a, xe_b = mean_in(r, "controller.xe1_hat", 10, 15), mean_in(r, "controller.xe1_hat", 35, 40)
        creep = {}
        for c in OFRBC:
            rc = study.run("case1_slow", c, {**s, **creep_settings()})
            if c == "deso":
                creep_runs[f] = rc
            e = (rc["reference.angle_ref"] - rc["plant.angle"]) * _DEG
            creep[c] = (float(np.mean(e[(rc.time >= 3) & (rc.time <= 5)])),
                        float(np.mean(e[(rc.time >= 35) & (rc.time <= 40)])))
        me = {}
        for case, _ in CASES:
            me[case] = [metrics_of(study.run(case, c, s)).M_e for c in ("deso", "seso")]
        data[str(f)] = {"p_mean_MPa": [at(5), at(20), at(40)], "xe1_hat": [xe_a, xe_b],
                        "creep": creep, "M_e": me}
        lines.append(f"| {f:g} | {f * C_T:.3g} | {at(5):.2f} / {at(20):.2f} / {at(40):.2f} | "
                     f"{xe_a:.0f} / {xe_b:.0f} | {creep['deso'][0]:.3f} / {creep['deso'][1]:.3f} | "
                     f"{creep['seso'][0]:.3f} / {creep['seso'][1]:.3f} | "
                     f"{me['case1_slow'][0]:.3f} / {me['case1_slow'][1]:.3f} | "
                     f"{me['case2_fast'][0]:.3f} / {me['case2_fast'][1]:.3f} |")
        study.log(f"  C_e = {f:g} C_t: " + lines[-1])
    return lines, data, c1_runs, creep_runs


# ---------------------------------------------------------------------------------------------
# figures


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def figure_reversal(study: Study, case: str, t0: float, t1: float, variants: Sequence[Variant],
                    path: Path) -> Path:
    """Error, x2_hat against the true velocity, x3_hat against the true x3, and the command
    around one velocity reversal, DESO-OFRBC, one line per setting."""
    fig = Figure(figsize=(9, 9))
    axs = [fig.add_subplot(4, 1, i + 1) for i in range(4)]
    for k, v in enumerate(variants):
        r = study.run(case, "deso", v.overrides())
        sel = (r.time >= t0) & (r.time <= t1)
        t = r.time[sel]
        col = f"C{k}"
        axs[0].plot(t, ((r["reference.angle_ref"] - r["plant.angle"]) * _DEG)[sel], col, label=v.label)
        axs[1].plot(t, (r["controller.x2_hat"] * _DEG)[sel], col, lw=0.8, label=f"x2_hat, {v.label}")
        axs[1].plot(t, (r["plant.velocity"] * _DEG)[sel], col + "--", lw=1.2, label=f"w, {v.label}")
        x3 = 5.8442e-6 / 0.15 * (r["plant.p1"] - r["plant.p2"])
        axs[2].plot(t, r["controller.x3_hat"][sel], col, lw=0.8, label=f"x3_hat, {v.label}")
        axs[2].plot(t, x3[sel], col + "--", lw=1.2, label=f"(D_A/J)(p1-p2), {v.label}")
        axs[3].plot(t, r["controller.pump_speed_cmd"][sel], col, lw=0.8, label=v.label)
        if k == 0:
            v_ref = np.gradient(r["reference.angle_ref"], r.time) * _DEG
            axs[1].plot(t, v_ref[sel], "k:", lw=1, label="dx1d")
    axs[0].set_ylabel("e = x1d - phi [deg]")
    axs[1].set_ylabel("velocity [deg/s]")
    axs[2].set_ylabel("x3 [rad/s^2]")
    axs[3].set_ylabel("pump_speed_cmd [rad/s]")
    axs[3].set_xlabel("t [s]")
    for a in axs:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=6, loc="best")
    fig.suptitle(f"{case}, DESO-OFRBC around a velocity reversal")
    return _save(fig, path)


def figure_leakage(c1_runs: Mapping[float, Result], creep_runs: Mapping[float, Result],
                   path: Path) -> Path:
    fig = Figure(figsize=(9, 8))
    a1, a2, a3 = (fig.add_subplot(3, 1, i + 1) for i in range(3))
    for f, r in c1_runs.items():
        a1.plot(r.time, 0.5 * (r["plant.p1"] + r["plant.p2"]) / 1e6, lw=0.8, label=f"C_e = {f:g} C_t")
        a2.plot(r.time, r["controller.xe1_hat"], lw=0.8, label=f"C_e = {f:g} C_t")
    for f, r in creep_runs.items():
        a3.plot(r.time, (r["reference.angle_ref"] - r["plant.angle"]) * _DEG, lw=0.8,
                label=f"C_e = {f:g} C_t")
    a1.set_ylabel("(p1 + p2)/2 [MPa]")
    a1.set_title("case 1, DESO-OFRBC: mean chamber pressure")
    a2.set_ylabel("xe1_hat [rad/s^3]")
    a3.set_ylabel("e [deg]")
    a3.set_title("constant reference after a 20 deg step (1-2 s), DESO-OFRBC: creep")
    a3.set_ylim(-0.6, 0.6)
    a3.set_xlabel("t [s]")
    for a in (a1, a2, a3):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    return _save(fig, path)


def figure_sweep(rows: Sequence[tuple[str, Sequence[tuple[float, Variant]]]], path: Path) -> Path:
    fig = Figure(figsize=(10, 3.2 * ((len(rows) + 1) // 2)))
    for k, (name, pts) in enumerate(rows):
        ax = fig.add_subplot((len(rows) + 1) // 2, 2, k + 1)
        xs = [x for x, _ in pts]
        for case, n in CASES:
            for c, style in (("deso", "-o"), ("seso", "--s")):
                ax.plot(xs, [v.metrics[case][c]["M_e"] for _, v in pts], style, ms=3,
                        label=f"case {n} {NAMES[c]}")
                ax.axhline(PAPER_RIG[n][c][0], color="gray", lw=0.5, ls=":" if c == "seso" else "-")
        ax.set_xscale("log")
        ax.set_xlabel(name)
        ax.set_ylabel("M_e [deg]")
        ax.grid(True, alpha=0.3)
        if k == 0:
            ax.legend(fontsize=6)
    return _save(fig, path)


# ---------------------------------------------------------------------------------------------


def run_study(out_dir: Path, fmu_dir: str | Path | None = None, log=print) -> dict[str, Any]:
    out_dir.mkdir(parents=True, exist_ok=True)
    study = Study(fmu_dir, log)
    md: list[str] = ["# Fidelity study: tables", "",
                     "Made by `make fidelity` (`python -m vsphs.study.fidelity --out-dir docs/fidelity`)."
                     " Errors in degrees over the windows of docs/metrics.md; rig = docs/metrics.md."
                     " 'warns': the controller FMU returns fmi2Warning at initialization"
                     " (forward Euler beyond its stability bound on the nominal friction).", ""]
    out: dict[str, Any] = {"old": OLD, "new": NEW}
    try:
        # 1. discretizations at the defaults: the reference Euler, one linearly implicit step,
        # and the converged methods (docs/controller.md, "Convergence")
        log("discretizations at the defaults")
        vs = [Variant("1 reference Euler", {**NEW, "controller.discretization": ObserverDiscretization.REFERENCE_EULER,
                                           "controller.observer_substeps": 1})]
        LI, R2 = ObserverDiscretization.LINEARLY_IMPLICIT, ObserverDiscretization.ROSENBROCK2
        for disc, n, name in ((LI, 1, "3 lin. implicit x1"), (LI, 256, "3 lin. implicit x256"),
                              (R2, 0, "4 ROS2 x32 (default)"), (R2, 512, "4 ROS2 x512 (limit)")):
            vs.append(Variant(name, {**NEW, "controller.discretization": disc,
                                     "controller.observer_substeps": n}))
        for v in vs:
            study.evaluate(v)
        md += ["## Discretizations at the defaults", ""] + table_criterion(vs) + [""] \
            + table_full(vs) + [""]
        out["discretizations"] = {v.label: v.metrics for v in vs}

        # 2. sensitivity of every parameter the paper does not give, around the defaults
        # (OFRBC only; the rule that set each is in docs/model.md and docs/controller.md)
        sweeps = [
            ("C_e / C_t", [(x, {"plant.C_e": x * C_T}) for x in (0.0, 0.011, 0.1)]),
            ("tau1 = tau2 [s]", [(x, {"controller.tau1": x, "controller.tau2": x})
                                 for x in (1.25e-3, 1.5e-3, 1.75e-3, 2e-3, 3e-3)]),
            ("Ts [s]", [(x, {"controller.Ts": x}) for x in (0.5e-3, 1e-3, 2e-3)]),
            ("controller v_s [rad/s]", [(x, {"controller.v_s": x}) for x in (0.003, 0.01, 0.03)]),
            ("plant v_s [rad/s]", [(x, {"plant.v_s": x}) for x in (0.003, 0.01, 0.03)]),
            ("drum_radius [m]", [(x, {"plant.drum_radius": x}) for x in (0.04, 0.05, 0.06)]),
            ("p_crack [Pa]", [(x, {"plant.p_crack": x}) for x in (1e4, 2e4, 4e4)]),
            ("K_cv [m^3/(s Pa)]", [(x, {"plant.K_cv": x}) for x in (1e-10, 1e-9, 1e-8)]),
            ("p_relief [Pa]", [(x, {"plant.p_relief": x}) for x in (12e6, 16e6, 20e6)]),
        ]
        sweep_rows = []
        for name, pts in sweeps:
            log(f"sensitivity: {name}")
            vs = []
            for x, s in pts:
                settings = {**NEW, **s}
                v = Variant(f"{name.split(' [')[0]} = {x:g}", settings, controllers=OFRBC)
                vs.append((x, study.evaluate(v)))
            sweep_rows.append((name, vs))
            md += [f"## Sensitivity around the defaults: {name}", ""] \
                + table_criterion([v for _, v in vs]) + [""] + table_sigma([v for _, v in vs]) + [""]
            out[f"sweep: {name}"] = {v.label: v.metrics for _, v in vs}
        figure_sweep([r for r in sweep_rows if not r[0].startswith("Ts [s]")],
                     out_dir / "sensitivity.png")

        # 3. leakage: pressure level, drift, creep
        log("leakage")
        lines, data, c1_runs, creep_runs = leakage_study(study, NEW, (0.0, 0.011, 0.1))
        md += ["## External leakage: pressure level, xe1_hat drift, creep, rig comparison "
               "(defaults otherwise)", ""] + lines + [""]
        out["leakage"] = data
        figure_leakage(c1_runs, creep_runs, out_dir / "leakage.png")

        # 4. signals at the reversals
        log("figures")
        sig = [Variant("reference Euler, tau 2 ms, C_e 0 (reference algorithm)", OLD),
               Variant("lin. implicit x1, tau1 3 ms, tau2 1 ms, C_e 0.1 C_t",
                       {"controller.discretization": ObserverDiscretization.LINEARLY_IMPLICIT,
                        "controller.observer_substeps": 1,
                        "controller.tau1": 3e-3, "controller.tau2": 1e-3, "plant.C_e": 0.1 * C_T}),
               Variant("ROS2 x32, tau 1.75 ms, C_e 0.011 C_t (default)", NEW)]
        figure_reversal(study, "case2_fast", 9.9, 10.7, sig, out_dir / "case2_reversal.png")
        figure_reversal(study, "case1_slow", 19.5, 21.5, sig, out_dir / "case1_reversal.png")
    finally:
        study.close()
    md.append(f"{study.runs} runs.")
    (out_dir / "results.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    (out_dir / "results.json").write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    log(f"{study.runs} runs; wrote {out_dir / 'results.md'}")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vsphs.study.fidelity", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out-dir", default=str(REPO / "docs" / "fidelity"),
                    help="folder for results.md, results.json and the figures (default docs/fidelity)")
    ap.add_argument("--fmu-dir", default=None, help="directory of the FMUs (default <repo>/build)")
    a = ap.parse_args(argv)
    run_study(Path(a.out_dir), a.fmu_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
