"""The study layer of tuning: ``vsphs tune`` (tune, write the overlay, the convergence plot and
the default-against-tuned table on the tuning scenario and held-out ones) and ``vsphs fair``
(all three controllers tuned with the same objective, budget and plant samples on case 1 and on
case 2, then compared; writes results/fair/)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from .overlay import Overlay, overlay_parameters, read_overlay, write_overlay
from .paper import CONTROLLERS, controller_mode, controller_name
from .scenario import Scenario
from .tune import (Constraints, Objective, Score, TuneResult, TuneUsageError, evaluate,
                   parse_space, plant_samples, plot_convergence, tune)

__all__ = ["FAIR_OBJECTIVE", "OTHER_CASE", "add_fair_arguments", "add_tune_arguments",
           "fair_command", "tune_command"]

Loader = Callable[[str], Scenario]

# the paper's two cases: the nominal scenario of each, and the held-out case of each
NOMINAL = {"sweep_case1": "case1_slow", "sweep_case2": "case2_fast"}
OTHER_CASE = {"case1_slow": "case2_fast", "sweep_case1": "case2_fast",
              "case2_fast": "case1_slow", "sweep_case2": "case1_slow"}
FAIR_OBJECTIVE = "M_e + 0.1*sigma_e + 1e-5*energy"
HOLDOUT_SEED_OFFSET = 1000      # held-out sweep seed = the robust samples' seed + this


def _constraints(args: argparse.Namespace) -> Constraints:
    if not 0.0 <= args.max_saturation <= 1.0:
        raise TuneUsageError(f"--max-saturation {args.max_saturation}: expected 0 to 1")
    if not args.max_chatter > 0.0:
        raise TuneUsageError(f"--max-chatter {args.max_chatter}: expected a number > 0")
    return Constraints(max_saturation=args.max_saturation, max_chatter=args.max_chatter)


def _common_tuning(sp: argparse.ArgumentParser, budget: int, robust: int, objective: str
                   ) -> None:
    sp.add_argument("--objective", default=objective, metavar="EXPR",
                    help="expression of M_e, sigma_e, mu_e [deg] and energy [J], e.g."
                    f" \"M_e + 0.1*sigma_e + 1e-5*energy\" (default {objective!r})")
    sp.add_argument("--robust", type=int, default=robust, metavar="N",
                    help="take the objective over the first N plant samples of the scenario's"
                    f" [sweep] table (its seed); 0 = the nominal plant only (default {robust})")
    sp.add_argument("--robust-stat", choices=("mean", "max"), default="mean",
                    help="aggregate the samples' objectives by mean or worst case (max)")
    sp.add_argument("--budget", type=int, default=budget, metavar="EVALS",
                    help="candidate evaluations of the optimizer (each is max(N, 1) runs;"
                    f" default {budget})")
    sp.add_argument("--seed", type=int, default=1, help="seed of CMA-ES (default 1)")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="W", help="local worker processes (default:"
                   " one per core; 0 = in this process)")
    g.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster whose"
                   " scheduler is at ADDRESS instead")
    sp.add_argument("--max-saturation", type=float, default=0.02, metavar="F",
                    help="reject runs whose command is at u_max for more than this fraction of"
                    " the run (default 0.02)")
    sp.add_argument("--max-chatter", type=float, default=0.05, metavar="C",
                    help="reject runs whose observer chatters: RMS of x2_hat's second"
                    " difference over 4 RMS(x2_hat) in the metric window above C (default 0.05)")
    sp.add_argument("--holdout-samples", type=int, default=8, metavar="M",
                    help="plant samples of the held-out sweep (the [sweep] table with another"
                    " seed; 0 = none; default 8)")
    sp.add_argument("--json", action="store_true", help="print the summary as JSON")


def add_tune_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("scenario", help="scenario TOML file or shipped name; with --robust it needs"
                    " a [sweep] table (sweep_case1, sweep_case2)")
    sp.add_argument("--controller", required=True, choices=("deso", "seso", "pid", "1", "2", "3"))
    sp.add_argument("--params", metavar="LIST", help="comma-separated parameters to tune"
                    " (default deso: k1,k2,k3,omega1,omega2; seso: k1,k2,k3,omega1;"
                    " pid: KP,KI,KD,KV; tau1, tau2 may be added for deso and seso)")
    sp.add_argument("--bounds", action="append", metavar="NAME=LO:HI",
                    help="bounds of a tuned parameter (repeatable); log space when 0 < LO and"
                    " HI/LO >= 10")
    sp.add_argument("--out", required=True, metavar="TUNED.toml",
                    help="the parameter overlay to write (also on Ctrl-C: the best so far);"
                    " beside it TUNED.png (convergence) and TUNED.md (the table)")
    sp.add_argument("--holdout", action="append", metavar="SCENARIO",
                    help="held-out scenario to score default and tuned on (repeatable; default"
                    " the paper's other case)")
    sp.add_argument("--holdout-seed", type=int, metavar="S", help="seed of the held-out sweep"
                    f" (default the robust samples' seed + {HOLDOUT_SEED_OFFSET})")
    _common_tuning(sp, budget=64, robust=0, objective="M_e")


def add_fair_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--out-dir", default=None, metavar="DIR",
                    help="where to write the tables, overlays and figures (default"
                    " <repo>/results/fair)")
    sp.add_argument("--cases", default="sweep_case1,sweep_case2", metavar="LIST",
                    help="tuning scenarios (default sweep_case1,sweep_case2: case 1 and case 2"
                    " with their [sweep] tables)")
    sp.add_argument("--controllers", default="deso,seso,pid", metavar="LIST")
    _common_tuning(sp, budget=32, robust=3, objective=FAIR_OBJECTIVE)


# ---------------------------------------------------------------------------------------------
# tables


@dataclass
class Column:
    """One place default and tuned are scored: a scenario and its plant samples."""

    label: str
    scenario: Scenario
    samples: list[dict[str, float]]
    stat: str = "mean"


def _columns(scenario: Scenario, res: TuneResult, holdouts: Sequence[Scenario], m: int,
             holdout_seed: int | None) -> list[Column]:
    cols = [Column(f"{scenario.name} nominal", scenario, [{}])]
    if res.robust:
        cols.append(Column(f"{scenario.name} tuning samples ({res.robust}, seed"
                           f" {res.robust_seed}, {res.robust_stat})", scenario,
                           plant_samples(scenario, res.robust, res.robust_seed),
                           res.robust_stat))
    cols += [Column(f"{h.name} (held out)", h, [{}]) for h in holdouts]
    if m and scenario.sweep is not None:
        seed = holdout_seed if holdout_seed is not None else (
            (res.robust_seed if res.robust_seed is not None else scenario.sweep.seed)
            + HOLDOUT_SEED_OFFSET)
        cols.append(Column(f"{scenario.name} held-out sweep ({m} samples, seed {seed})",
                           scenario, plant_samples(scenario, m, seed)))
    return cols


def _score_columns(cols: Sequence[Column], sets: Mapping[str, Mapping[str, Any]],
                   objective: Objective, constraints: Constraints, args: argparse.Namespace
                   ) -> dict[str, dict[str, Score]]:
    return {c.label: evaluate(c.scenario, sets, objective=objective, samples=c.samples,
                              stat=c.stat, constraints=constraints, workers=args.workers,
                              scheduler=args.scheduler, coupling=args.coupling)
            for c in cols}


def _f(x: float, digits: int = 4) -> str:
    return "rejected" if not math.isfinite(x) else f"{x:.{digits}g}"


def tune_table(res: TuneResult, scores: Mapping[str, Mapping[str, Score]]) -> str:
    lines = [f"| {CONTROLLERS[res.controller][1]} | default | tuned |", "|---|---|---|"]
    for p in res.space:
        lines.append(f"| {p.name} | {res.start.values[p.name]:.5g} | {res.best.values[p.name]:.5g} |")
    for where, by in scores.items():
        d, t = by["default"], by["tuned"]
        lines.append(f"| objective, {where} | {_f(d.objective)} | {_f(t.objective)} |")
        lines.append(f"| M_e / sigma_e [deg], energy [J] | {_f(d.M_e)} / {_f(d.sigma_e)},"
                     f" {_f(d.energy, 5)} | {_f(t.M_e)} / {_f(t.sigma_e)}, {_f(t.energy, 5)} |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# vsphs tune


def _check_counts(args: argparse.Namespace) -> None:
    if args.workers is not None and args.workers < 0:
        raise TuneUsageError(f"--workers {args.workers}: expected an integer >= 0")
    if args.holdout_samples < 0:
        raise TuneUsageError(f"--holdout-samples {args.holdout_samples}: expected >= 0")


def _overlays(args: argparse.Namespace) -> list[Overlay]:
    return [read_overlay(p) for p in getattr(args, "params_file", None) or ()]


def _base(args: argparse.Namespace, controller: str, sets: Mapping[str, Any]) -> dict[str, Any]:
    """The run parameters every candidate starts from: overlays tuned for the controller
    (those without tuned_for are in the loaded scenario already), then --set."""
    scoped = [o for o in _overlays(args) if o.tuned_for is not None]
    return {**overlay_parameters(scoped, controller), **sets}


def tune_command(args: argparse.Namespace, load: Loader, sets: Mapping[str, Any]) -> int:
    try:
        return _tune_command(args, load, sets)
    except TuneUsageError as exc:
        print(f"vsphs: {exc}", file=sys.stderr)
        return 2


def _tune_command(args: argparse.Namespace, load: Loader, sets: Mapping[str, Any]) -> int:
    _check_counts(args)
    controller = controller_name(controller_mode(args.controller))
    space = parse_space(controller, args.params, args.bounds)
    objective = Objective(args.objective)
    constraints = _constraints(args)
    out = Path(args.out)
    if out.suffix.lower() != ".toml":
        raise TuneUsageError(f"--out {out}: expected a .toml file name")
    scenario = load(args.scenario)
    holdouts = [load(h) for h in (args.holdout if args.holdout is not None else
                                  [OTHER_CASE[scenario.name]] if scenario.name in OTHER_CASE
                                  else [])]
    base = _base(args, controller, sets)
    res = tune(scenario, controller, space=space, objective=objective, robust=args.robust,
               robust_stat=args.robust_stat, budget=args.budget, seed=args.seed,
               workers=args.workers, scheduler=args.scheduler, coupling=args.coupling,
               constraints=constraints, base_parameters=base, progress=args.progress)
    write_overlay(out, res.overlay(), tuned_for=controller, comments=res.comments())
    plot = plot_convergence([res], out.with_suffix(".png"))
    best = res.best
    summary = (f"{CONTROLLERS[controller][1]} on {scenario.name}: objective {res.objective}"
               f" {_f(res.start.objective)} (default) -> {_f(best.objective)} (tuned) after"
               f" {len(res.history)} of {res.budget} evaluations, {res.runs} runs"
               f" ({res.rejected_runs} rejected: {res.rejected_candidates} candidates) in"
               f" {res.wall_time:.1f} s on {res.workers} worker(s) ({res.backend})")
    if res.interrupted:
        print(f"vsphs: interrupted; {summary}", file=sys.stderr)
        print(f"wrote the best so far to {out} and {plot}", file=sys.stderr)
        return 130
    sets_ = {"default": {**base, **{f"controller.{k}": v for k, v in res.start.values.items()},
                         "controller.mode": controller_mode(controller)},
             "tuned": {**base, **res.overlay(), "controller.mode": controller_mode(controller)}}
    cols = _columns(scenario, res, holdouts, args.holdout_samples, args.holdout_seed)
    scores = _score_columns(cols, sets_, objective, constraints, args)
    table = tune_table(res, scores)
    md = out.with_suffix(".md")
    md.write_text("\n".join([f"# {summary}", "", f"Written by `vsphs tune`; overlay {out.name},"
                             f" convergence {plot.name}.", "", table, ""]), encoding="utf-8")
    if args.json:
        payload = res.to_json()
        payload["scores"] = {w: {k: asdict(s) for k, s in by.items()} for w, by in scores.items()}
        payload["files"] = {"overlay": str(out), "convergence": str(plot), "table": str(md)}
        print(json.dumps(payload, indent=2))
    else:
        print(summary)
        print()
        print(table)
        print()
        print(f"wrote {out}, {plot}, {md}")
    if not best.admissible:
        print(f"vsphs: no admissible candidate (every one had a rejected run:"
              f" {best.rejected[0]}); {out} holds the least violating", file=sys.stderr)
        return 1
    return 0


# ---------------------------------------------------------------------------------------------
# vsphs fair


def _names(text: str, what: str) -> list[str]:
    out = [x.strip() for x in text.split(",") if x.strip()]
    if not out:
        raise TuneUsageError(f"--{what}: expected a comma-separated list")
    return out


def fair_command(args: argparse.Namespace, load: Loader, sets: Mapping[str, Any],
                 results: Path) -> int:
    """``results``: the default output folder's parent (<repo>/results in a checkout)."""
    try:
        return _fair_command(args, load, sets, results)
    except TuneUsageError as exc:
        print(f"vsphs: {exc}", file=sys.stderr)
        return 2


def _fair_command(args: argparse.Namespace, load: Loader, sets: Mapping[str, Any],
                  results: Path) -> int:
    _check_counts(args)
    try:
        controllers = [controller_name(controller_mode(c))
                       for c in _names(args.controllers, "controllers")]
    except ValueError as exc:
        raise TuneUsageError(f"--controllers: {exc}") from None
    objective = Objective(args.objective)
    constraints = _constraints(args)
    if args.robust < 1:
        raise TuneUsageError(f"--robust {args.robust}: the fair comparison tunes over plant"
                             " samples; expected >= 1")
    out = Path(args.out_dir) if args.out_dir else results / "fair"
    cases = [load(c) for c in _names(args.cases, "cases")]
    for sc in cases:
        if sc.sweep is None:
            raise TuneUsageError(f"--cases: {sc.path} has no [sweep] table")
    # scored on the nominal plant of each case (a case without a known nominal scenario: itself)
    nominal = {NOMINAL.get(sc.name, sc.name): load(NOMINAL[sc.name]) if sc.name in NOMINAL
               else sc for sc in cases}
    tuned: dict[str, dict[str, TuneResult]] = {}
    for sc in cases:
        tuned[sc.name] = {}
        for c in controllers:
            res = tune(sc, c, space=parse_space(c), objective=objective, robust=args.robust,
                       robust_stat=args.robust_stat, budget=args.budget, seed=args.seed,
                       workers=args.workers, scheduler=args.scheduler, coupling=args.coupling,
                       constraints=constraints, base_parameters=_base(args, c, sets),
                       progress=args.progress)
            tuned[sc.name][c] = res
            write_overlay(out / sc.name / f"{c}.toml", res.overlay(), tuned_for=c,
                          comments=res.comments())
            print(f"{sc.name} {c}: {_f(res.start.objective)} -> {_f(res.best.objective)}"
                  f" ({res.runs} runs, {res.rejected_runs} rejected, {res.wall_time:.0f} s)",
                  file=sys.stderr)
            if res.interrupted:
                print("vsphs: interrupted; wrote the overlays tuned so far", file=sys.stderr)
                return 130
        plot_convergence(list(tuned[sc.name].values()), out / f"convergence_{sc.name}.png",
                         title=f"{sc.name}: {objective.text}, {args.robust_stat} over"
                         f" {args.robust} plant samples, budget {args.budget}")
    # the sets to score: each controller's defaults and its tuned values per case
    mode = {c: controller_mode(c) for c in controllers}
    sets_: dict[str, dict[str, Any]] = {}
    for c in controllers:
        sets_[f"{c} default"] = {**_base(args, c, sets), "controller.mode": mode[c]}
        for sc in cases:
            sets_[f"{c} tuned on {sc.name}"] = {**_base(args, c, sets),
                                                **tuned[sc.name][c].overlay(),
                                                "controller.mode": mode[c]}
    scores: dict[str, dict[str, Score]] = {}
    for name, sc in nominal.items():
        print(f"scoring on {name}", file=sys.stderr)
        scores[name] = evaluate(sc, sets_, objective=objective, constraints=constraints,
                                workers=args.workers, scheduler=args.scheduler,
                                coupling=args.coupling)
    held: dict[str, str] = {}
    if args.holdout_samples:
        for sc in cases:
            seed = sc.sweep.seed + HOLDOUT_SEED_OFFSET
            label = f"{sc.name} held-out sweep ({args.holdout_samples} samples, seed {seed})"
            held[sc.name] = label
            sub = {k: v for k, v in sets_.items()
                   if k.endswith(" default") or k.endswith(f" tuned on {sc.name}")}
            print(f"scoring on {label}", file=sys.stderr)
            scores[label] = evaluate(sc, sub, objective=objective, constraints=constraints,
                                     samples=plant_samples(sc, args.holdout_samples, seed),
                                     workers=args.workers, scheduler=args.scheduler,
                                     coupling=args.coupling)
    text = _fair_markdown(args, sets, cases, controllers, tuned, scores, held, nominal)
    out.mkdir(parents=True, exist_ok=True)
    (out / "fair.md").write_text(text, encoding="utf-8")
    payload = {"objective": objective.text, "budget": args.budget, "robust": args.robust,
               "robust_stat": args.robust_stat, "seed": args.seed,
               "constraints": asdict(constraints), "set": dict(sets),
               "tunes": {k: {c: r.to_json() for c, r in v.items()} for k, v in tuned.items()},
               "scores": {w: {k: asdict(s) for k, s in by.items()} for w, by in scores.items()}}
    (out / "fair.json").write_text(json.dumps(payload, indent=2), encoding="utf-8")
    _plot_fair(out / "fair_M_e.png", controllers, cases, scores, held, nominal)
    if args.json:
        print(json.dumps(payload["scores"], indent=2))
    else:
        print(text)
        print(f"wrote {out / 'fair.md'}, {out / 'fair.json'}, {out / 'fair_M_e.png'} and the"
              f" overlays and convergence plots in {out}")
    return 0


def _fair_markdown(args: argparse.Namespace, sets: Mapping[str, Any], cases: Sequence[Scenario],
                   controllers: Sequence[str], tuned: Mapping[str, Mapping[str, TuneResult]],
                   scores: Mapping[str, Mapping[str, Score]], held: Mapping[str, str],
                   nominal: Mapping[str, Scenario]) -> str:
    runs = sum(r.runs for v in tuned.values() for r in v.values())
    wall = sum(r.wall_time for v in tuned.values() for r in v.values())
    lines = ["# Fair comparison: every controller tuned the same way", "",
             f"Generated by `vsphs fair` (`make fair`). Objective `{args.objective}`,"
             f" {args.robust_stat} over the first {args.robust} plant samples of each case's"
             f" [sweep] table; CMA-ES, budget {args.budget} evaluations per controller and case,"
             f" seed {args.seed}; constraints: no failed run, |u| = u_max at most"
             f" {args.max_saturation:g} of the run, observer chatter index <="
             f" {args.max_chatter:g}. {runs} tuning runs in {wall:.0f} s."
             + (f" Set for every run: {', '.join(f'{k} = {v}' for k, v in sets.items())}."
                if sets else ""), ""]
    ctrl = cases[0].fmus["controller"]
    setting = [f"{n} = {sets.get(f'controller.{n}', ctrl.start_value(n))}"
               for n in ("discretization", "observer_substeps") if n in ctrl.variables]
    if setting:
        lines += [f"Controller observer setting: {', '.join(setting)} (FMU {ctrl.path.name},"
                  f" GUID {ctrl.model.guid}).", ""]
    where = list(nominal) + [held[sc.name] for sc in cases if sc.name in held]
    lines.append("M_e / sigma_e [deg], pump energy [J] (held-out sweeps: means over the samples,"
                 " and the 95th percentile of M_e)")
    lines.append("")
    lines.append("| controller | gains | " + " | ".join(where) + " |")
    lines.append("|---|---|" + "---|" * len(where))
    for c in controllers:
        labels = [f"{c} default"] + [f"{c} tuned on {sc.name}" for sc in cases]
        for label in labels:
            if label.endswith("default"):
                gains = "default"
            else:
                case = label.rsplit(" ", 1)[1]
                r = tuned[case][c]
                gains = ", ".join(f"{k} {v:.4g}" for k, v in r.best.values.items())
            cells = []
            for w in where:
                s = scores.get(w, {}).get(label)
                if s is None:
                    cells.append("")
                    continue
                cell = f"{_f(s.M_e)} / {_f(s.sigma_e)}, {_f(s.energy, 5)}"
                if s.runs > 1:
                    cell += f" (p95 M_e {_f(s.M_e_p95)})"
                if s.rejected:
                    cell += f" [{s.rejected} rejected]"
                cells.append(cell)
            name = CONTROLLERS[c][1] + (" default" if label.endswith("default") else
                                        f" tuned on {label.rsplit(' ', 1)[1]}")
            lines.append(f"| {name} | {gains} | " + " | ".join(cells) + " |")
    lines += ["", "Tuning:", ""]
    for case, by in tuned.items():
        for c, r in by.items():
            lines.append(f"- {case}, {CONTROLLERS[c][1]}: objective {_f(r.start.objective)}"
                         f" -> {_f(r.best.objective)}, {len(r.history)} evaluations, {r.runs}"
                         f" runs, {r.rejected_runs} rejected runs")
    lines += ["", "Ranking by M_e of the tuned controllers (lowest first), per scenario scored:"
              " tuned on that case, and tuned on the other case (held out)", ""]
    own = {NOMINAL.get(sc.name, sc.name): sc.name for sc in cases}
    own.update({label: case for case, label in held.items()})
    for w in where:
        for kind, picks in (("tuned on it", [own.get(w)]),
                            ("tuned on the other case",
                             [sc.name for sc in cases if sc.name != own.get(w)])):
            ranks = sorted((s.M_e if math.isfinite(s.M_e) else math.inf, c, s.rejected)
                           for c in controllers for case in picks
                           if (s := scores.get(w, {}).get(f"{c} tuned on {case}")) is not None)
            if ranks:
                lines.append(f"- {w}, {kind}: " + ", ".join(
                    f"{CONTROLLERS[c][1]} {_f(m)}" + (f" ({r} rejected runs)" if r else "")
                    for m, c, r in ranks))
    return "\n".join(lines) + "\n"


def _plot_fair(path: Path, controllers: Sequence[str], cases: Sequence[Scenario],
               scores: Mapping[str, Mapping[str, Score]], held: Mapping[str, str],
               nominal: Mapping[str, Scenario]) -> Path:
    """Bars of M_e, default and tuned, per controller, one panel per scenario scored."""
    import numpy as np
    from matplotlib.figure import Figure
    where = list(nominal) + [held[sc.name] for sc in cases if sc.name in held]
    fig = Figure(figsize=(4.0 * len(where), 3.6))
    kinds = ["default"] + [f"tuned on {sc.name}" for sc in cases]
    width = 0.8 / len(kinds)
    for i, w in enumerate(where):
        ax = fig.add_subplot(1, len(where), i + 1)
        x = np.arange(len(controllers))
        for j, kind in enumerate(kinds):
            vals = [scores[w].get(f"{c} {kind}").M_e if scores[w].get(f"{c} {kind}") else np.nan
                    for c in controllers]
            ax.bar(x + (j - (len(kinds) - 1) / 2) * width, vals, width, label=kind)
        ax.set_xticks(x, [CONTROLLERS[c][1] for c in controllers], fontsize=8)
        ax.set_yscale("log")
        ax.set(ylabel="M_e [deg]", title=w)
        ax.title.set_fontsize(8)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path
