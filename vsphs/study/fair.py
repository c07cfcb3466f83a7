"""The study layer of tuning: ``vsphs tune`` (tune, write the overlay, the convergence plot and
the default-against-tuned table on the tuning scenario and held-out ones) and ``vsphs fair``
(all three controllers tuned with the same objective, budget and plant samples on case 1 and on
case 2, then compared; writes results/fair/)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..engine.errors import UsageError
from .overlay import Overlay, overlay_parameters, read_overlay, write_overlay
from .paper import (CONTROLLER_CHOICES, CONTROLLERS, SweepParameter, SweepSpec, controller_mode,
                    controller_name)
from .scenario import Scenario
from .stats import Interval, bootstrap_mean, bootstrap_paired_difference, ranking
from .sweep import draw_samples
from .tune import (Constraints, Objective, Score, TuneResult, evaluate,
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

# The rig-limiting effects of docs/model.md as the fair comparison's --rig switches them on, each
# set by a rule stated in docs/fair-comparison.md before any result was seen: encoder noise of one
# count (the paper's 5000-ppr encoder read x4: 2*pi/20000 rad) RMS, a servo motor whose speed loop
# has a 32 Hz bandwidth (tau_m = 5 ms), and one sample of computation delay.
RIG_EFFECTS: dict[str, Any] = {"plant.noise_std": 2.0 * math.pi / 20000.0,
                               "plant.tau_m": 5e-3, "controller.command_delay": 1}
RIG_NOISE_SEED_HOLDOUT = 1001   # held-out plant j gets noise_seed 1001 + j; tuning plant i, 1 + i


def _constraints(args: argparse.Namespace) -> Constraints:
    if not 0.0 <= args.max_saturation <= 1.0:
        raise UsageError(f"--max-saturation {args.max_saturation}: expected 0 to 1")
    if not args.max_chatter > 0.0:
        raise UsageError(f"--max-chatter {args.max_chatter}: expected a number > 0")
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
    sp.add_argument("--controller", required=True, choices=CONTROLLER_CHOICES)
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
    sp.add_argument("--seeds", type=int, default=1, metavar="N",
                    help="CMA-ES seeds per controller and case: --seed, --seed + 1, ...; the"
                    " statistics resample them (default 1)")
    sp.add_argument("--rig", action="store_true",
                    help="add the rig-limiting effects (encoder noise of one count, motor lag"
                    " 5 ms, one sample of command delay) to every tuning and held-out plant")
    sp.add_argument("--holdout-widen", type=float, default=1.0, metavar="F",
                    help="draw the held-out plants from the [sweep] table with every range's"
                    " half-width (a normal's std) times F around its centre (default 1)")
    sp.add_argument("--bootstrap", type=int, default=10000, metavar="B",
                    help="bootstrap resamples of the confidence intervals (default 10000)")
    sp.add_argument("--from-json", metavar="FAIR_JSON", default=None,
                    help="simulate nothing: recompute the paired differences of a finished run"
                    " from its fair.json (and store them there) and write paired.md,"
                    " fair_paired.png and fair_M_e.png beside it")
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
        raise UsageError(f"--workers {args.workers}: expected an integer >= 0")
    if args.holdout_samples < 0:
        raise UsageError(f"--holdout-samples {args.holdout_samples}: expected >= 0")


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
    except UsageError as exc:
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
        raise UsageError(f"--out {out}: expected a .toml file name")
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
        print(f"vsphs: {'terminated' if res.terminated else 'interrupted'}; {summary}",
              file=sys.stderr)
        print(f"wrote the best so far to {out} and {plot}", file=sys.stderr)
        return 143 if res.terminated else 130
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
        raise UsageError(f"--{what}: expected a comma-separated list")
    return out


def fair_command(args: argparse.Namespace, load: Loader, sets: Mapping[str, Any],
                 results: Path) -> int:
    """``results``: the default output folder's parent (<repo>/results in a checkout)."""
    try:
        if args.from_json:
            return _paired_from_json(Path(args.from_json), args.bootstrap)
        return _fair_command(args, load, sets, results)
    except UsageError as exc:
        print(f"vsphs: {exc}", file=sys.stderr)
        return 2


def widened(spec: SweepSpec, factor: float) -> SweepSpec:
    """The [sweep] table with every range's half-width (a normal's std) times ``factor``
    around its centre: the wider distribution the held-out plants are drawn from."""
    if not (factor >= 1.0 and math.isfinite(factor)):
        raise UsageError(f"--holdout-widen {factor}: expected a number >= 1")
    out = []
    for p in spec.parameters:
        if p.kind == "normal":
            out.append(SweepParameter(p.name, p.kind, p.a, p.b * factor, p.nominal))
            continue
        c, w = (p.a + p.b) / 2.0, (p.b - p.a) / 2.0
        lo, hi = c - factor * w, c + factor * w
        if p.kind == "scale" and lo <= 0.0:
            raise UsageError(f"--holdout-widen {factor}: {p.name}'s scale range [{p.a:g},"
                                 f" {p.b:g}] widens to [{lo:g}, {hi:g}]; expected a factor > 0")
        out.append(SweepParameter(p.name, p.kind, lo, hi, p.nominal))
    return SweepSpec(spec.samples, spec.seed, tuple(out), spec.controllers)


def _with_rig(samples: Sequence[Mapping[str, Any]], first_seed: int) -> list[dict[str, Any]]:
    return [{**x, **RIG_EFFECTS, "plant.noise_seed": first_seed + i}
            for i, x in enumerate(samples)]


def holdout_samples(sc: Scenario, m: int, seed: int, factor: float, rig: bool,
                    tuning: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """``m`` plants of the widened [sweep] table drawn with ``seed``; none of them may be one of
    the ``tuning`` plants (checked on the sampled parameters)."""
    spec = widened(sc.sweep, factor)
    names = [p.name for p in spec.parameters]
    rows = [dict(zip(names, (float(v) for v in r))) for r in draw_samples(spec, m, seed)]
    seen = {tuple(t.get(n) for n in names) for t in tuning}
    for j, r in enumerate(rows):
        if tuple(r[n] for n in names) in seen:
            raise UsageError(f"held-out plant {j} (seed {seed}) is a tuning plant; expected"
                                 " another --holdout seed")
    return _with_rig(rows, RIG_NOISE_SEED_HOLDOUT) if rig else rows


@dataclass(frozen=True)
class SetLabel:
    """What a scored parameter set is: a controller's defaults, or its gains tuned on a case
    with one CMA-ES seed."""

    controller: str
    case: str | None = None
    seed: int | None = None

    @property
    def key(self) -> str:
        return (f"{self.controller} default" if self.case is None
                else f"{self.controller} tuned on {self.case} seed {self.seed}")

    @property
    def title(self) -> str:
        name = CONTROLLERS[self.controller][1]
        return (f"{name} default" if self.case is None
                else f"{name} tuned on {self.case} (seed {self.seed})")


def best_so_far(res: TuneResult) -> list[float]:
    run, out = (res.start.objective if res.start.admissible else math.inf), []
    for e in res.history:
        if e.admissible and e.objective < run:
            run = e.objective
        out.append(run)
    return out


def convergence(res: TuneResult) -> float:
    """Relative improvement of the best objective over the second half of the budget."""
    b = best_so_far(res)
    if not b or not math.isfinite(b[-1]):
        return math.nan
    half = b[len(b) // 2 - 1] if len(b) >= 2 else b[0]
    return (half - b[-1]) / b[-1] if math.isfinite(half) else math.inf


def _fair_command(args: argparse.Namespace, load: Loader, sets: Mapping[str, Any],
                  results: Path) -> int:
    _check_counts(args)
    try:
        controllers = [controller_name(controller_mode(c))
                       for c in _names(args.controllers, "controllers")]
    except ValueError as exc:
        raise UsageError(f"--controllers: {exc}") from None
    objective = Objective(args.objective)
    constraints = _constraints(args)
    if args.robust < 1:
        raise UsageError(f"--robust {args.robust}: the fair comparison tunes over plant"
                             " samples; expected >= 1")
    if args.seeds < 1:
        raise UsageError(f"--seeds {args.seeds}: expected an integer >= 1")
    if args.bootstrap < 100:
        raise UsageError(f"--bootstrap {args.bootstrap}: expected an integer >= 100")
    seeds = [args.seed + i for i in range(args.seeds)]
    out = Path(args.out_dir) if args.out_dir else results / "fair"
    cases = [load(c) for c in _names(args.cases, "cases")]
    for sc in cases:
        if sc.sweep is None:
            raise UsageError(f"--cases: {sc.path} has no [sweep] table")
    tuning = {sc.name: plant_samples(sc, args.robust) for sc in cases}
    held_samples = {sc.name: holdout_samples(sc, args.holdout_samples,
                                             sc.sweep.seed + HOLDOUT_SEED_OFFSET,
                                             args.holdout_widen, args.rig, tuning[sc.name])
                    for sc in cases} if args.holdout_samples else {}
    if args.rig:
        tuning = {k: _with_rig(v, 1) for k, v in tuning.items()}
    # scored on the nominal plant of each case (a case without a known nominal scenario: itself)
    nominal = {NOMINAL.get(sc.name, sc.name): load(NOMINAL[sc.name]) if sc.name in NOMINAL
               else sc for sc in cases}
    tuned: dict[str, dict[str, dict[int, TuneResult]]] = {}
    for sc in cases:
        tuned[sc.name] = {c: {} for c in controllers}
        for c in controllers:
            for seed in seeds:
                res = tune(sc, c, space=parse_space(c), objective=objective, robust=args.robust,
                           robust_stat=args.robust_stat, budget=args.budget, seed=seed,
                           workers=args.workers, scheduler=args.scheduler,
                           coupling=args.coupling, constraints=constraints,
                           base_parameters=_base(args, c, sets), progress=args.progress,
                           samples=tuning[sc.name])
                tuned[sc.name][c][seed] = res
                write_overlay(out / sc.name / f"{c}_seed{seed}.toml", res.overlay(),
                              tuned_for=c, comments=res.comments())
                print(f"{sc.name} {c} seed {seed}: {_f(res.start.objective)} ->"
                      f" {_f(res.best.objective)} ({res.runs} runs, {res.rejected_runs}"
                      f" rejected, {res.wall_time:.0f} s)", file=sys.stderr)
                if res.interrupted:
                    print("vsphs: interrupted; wrote the overlays tuned so far", file=sys.stderr)
                    return 143 if res.terminated else 130
            # the overlay a user would take: the seed with the lowest tuning objective
            pick = min(tuned[sc.name][c].values(), key=lambda r: (
                r.best.objective if math.isfinite(r.best.objective) else math.inf, r.seed))
            write_overlay(out / sc.name / f"{c}.toml", pick.overlay(), tuned_for=c,
                          comments=pick.comments())
        _plot_convergence_seeds(out / f"convergence_{sc.name}.png", tuned[sc.name],
                                title=f"{sc.name}: {objective.text}, {args.robust_stat} over"
                                f" {args.robust} plants{' with rig effects' if args.rig else ''},"
                                f" budget {args.budget}")
    mode = {c: controller_mode(c) for c in controllers}
    labels: dict[str, SetLabel] = {}
    sets_: dict[str, dict[str, Any]] = {}
    for c in controllers:
        lab = SetLabel(c)
        labels[lab.key] = lab
        sets_[lab.key] = {**_base(args, c, sets), "controller.mode": mode[c]}
        for sc in cases:
            for seed in seeds:
                lab = SetLabel(c, sc.name, seed)
                labels[lab.key] = lab
                sets_[lab.key] = {**_base(args, c, sets), **tuned[sc.name][c][seed].overlay(),
                                  "controller.mode": mode[c]}
    scores: dict[str, dict[str, Score]] = {}
    for name, sc in nominal.items():
        print(f"scoring on {name}", file=sys.stderr)
        scores[name] = evaluate(sc, sets_, objective=objective, constraints=constraints,
                                workers=args.workers, scheduler=args.scheduler,
                                coupling=args.coupling)
    held: dict[str, str] = {}
    for sc in cases:
        if sc.name not in held_samples:
            continue
        label = (f"{sc.name} held-out ({args.holdout_samples} plants, seed"
                 f" {sc.sweep.seed + HOLDOUT_SEED_OFFSET}, ranges x{args.holdout_widen:g}"
                 f"{', rig effects' if args.rig else ''})")
        held[sc.name] = label
        sub = {k: v for k, v in sets_.items()
               if labels[k].case is None or labels[k].case == sc.name}
        print(f"scoring on {label}", file=sys.stderr)
        scores[label] = evaluate(sc, sub, objective=objective, constraints=constraints,
                                 samples=held_samples[sc.name], workers=args.workers,
                                 scheduler=args.scheduler, coupling=args.coupling)
    intervals = _intervals(cases, controllers, seeds, labels, scores, held, nominal,
                           args.bootstrap)
    text = _fair_markdown(args, sets, cases, controllers, seeds, tuned, labels, scores, held,
                          nominal, intervals)
    out.mkdir(parents=True, exist_ok=True)
    (out / "fair.md").write_text(text, encoding="utf-8")
    payload = {"objective": objective.text, "budget": args.budget, "robust": args.robust,
               "robust_stat": args.robust_stat, "seeds": seeds,
               "rig": RIG_EFFECTS if args.rig else {}, "holdout_widen": args.holdout_widen,
               "bootstrap": args.bootstrap, "constraints": asdict(constraints), "set": dict(sets),
               "tuning_samples": tuning, "holdout_samples": held_samples,
               "tunes": {k: {c: {str(sd): r.to_json() for sd, r in by.items()}
                             for c, by in v.items()} for k, v in tuned.items()},
               "scores": {w: {k: asdict(sc) for k, sc in by.items()} for w, by in scores.items()},
               "intervals": {w: {k: asdict(iv) if isinstance(iv, Interval) else iv
                                 for k, iv in by.items()} for w, by in intervals.items()}}
    payload["paired"] = paired_differences(payload, resamples=args.bootstrap)
    (out / "fair.json").write_text(json.dumps(payload, indent=2), encoding="utf-8")
    (out / "paired.md").write_text(paired_markdown(payload["paired"], payload), encoding="utf-8")
    _plot_intervals(out / "fair_M_e.png", controllers, intervals)
    _plot_paired(out / "fair_paired.png", payload["paired"])
    if args.json:
        print(json.dumps(payload["intervals"], indent=2))
    else:
        print(text)
        print(paired_markdown(payload["paired"], payload))
        print(f"wrote {out / 'fair.md'}, {out / 'paired.md'}, {out / 'fair.json'},"
              f" {out / 'fair_M_e.png'}, {out / 'fair_paired.png'} and the overlays and"
              f" convergence plots in {out}")
    return 0


PAIRED_METRICS = (("M_e", "M_e_runs"), ("sigma_e", "sigma_e_runs"))


def paired_differences(payload: Mapping[str, Any], resamples: int = 10000
                       ) -> dict[str, dict[str, Any]]:
    """Per held-out place of a fair run (its fair.json ``payload``): for every pair of
    controllers and each metric, the paired bootstrap interval of the difference of the tuned
    means on the same plants (:func:`~vsphs.study.stats.bootstrap_paired_difference`), or why
    there is none. Works on the JSON alone, so a committed run can be re-read."""
    seeds = list(payload["seeds"])
    out: dict[str, dict[str, Any]] = {}
    for place, case in _held_places(payload):
        by = payload["scores"][place]
        names = [c for c in CONTROLLERS if all(
            f"{c} tuned on {case} seed {sd}" in by for sd in seeds)]
        res: dict[str, Any] = {}
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                for metric, attr in PAIRED_METRICS:
                    key = f"{a} - {b}" + ("" if metric == "M_e" else " sigma_e")
                    rows = [[by[f"{c} tuned on {case} seed {sd}"][attr] for sd in seeds]
                            for c in (a, b)]
                    try:
                        res[key] = asdict(bootstrap_paired_difference(
                            np.array(rows[0]), np.array(rows[1]), resamples=resamples,
                            seed=1000 + len(res)))
                    except ValueError as exc:
                        res[key] = f"no interval: {exc}"
        out[place] = res
    return out


def _held_places(payload: Mapping[str, Any]) -> list[tuple[str, str]]:
    """(place scored, tuning case) of every held-out sweep in a fair.json."""
    out = []
    for place in payload["scores"]:
        case = place.split(" held-out", 1)[0]
        if " held-out" in place and case in payload.get("holdout_samples", {}):
            out.append((place, case))
    return out


def paired_markdown(paired: Mapping[str, Mapping[str, Any]], payload: Mapping[str, Any]) -> str:
    """The paired differences as a markdown section, with the ranking they support."""
    lines = ["## Paired differences of the tuned controllers on the same held-out plants", "",
             "Difference of the means, A - B [deg], and its 95 % interval: the plants resampled"
             " together for both controllers, each one's seeds on their own"
             f" ({payload.get('bootstrap', 10000)} resamples). A negative interval: A has the"
             " lower error on these plants; an interval containing 0: no ranking.", ""]
    for place, res in paired.items():
        lines += [f"### {place}", "", "| A - B | M_e | sigma_e | M_e ranking |",
                  "|---|---|---|---|"]
        verdicts = []
        for key, iv in res.items():
            if key.endswith(" sigma_e"):
                continue
            sig = res.get(f"{key} sigma_e")
            a, b = key.split(" - ")
            na, nb = CONTROLLERS[a][1], CONTROLLERS[b][1]
            if isinstance(iv, Mapping):
                word = (f"{na} < {nb}" if iv["high"] < 0 else f"{nb} < {na}" if iv["low"] > 0
                        else f"{na} ~ {nb}")
                verdicts.append(word)
                m_text = Interval(**iv).text()
            else:
                word, m_text = "-", str(iv)
            s_text = Interval(**sig).text() if isinstance(sig, Mapping) else str(sig)
            lines.append(f"| {na} - {nb} | {m_text} | {s_text} | {word} |")
        lines += ["", "Ranking by M_e (`<`: the paired interval excludes 0; `~`: it does not): "
                  + "; ".join(verdicts) + ".", ""]
    return "\n".join(lines)


def _paired_from_json(path: Path, resamples: int) -> int:
    try:
        payload = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise UsageError(f"--from-json {path}: {exc}") from None
    if not isinstance(payload, dict) or not {"seeds", "scores"} <= payload.keys():
        raise UsageError(f"--from-json {path}: expected the fair.json of a `vsphs fair` run"
                         " (with 'seeds' and 'scores')")
    paired = paired_differences(payload, resamples=resamples)
    text = paired_markdown(paired, {**payload, "bootstrap": resamples})
    (path.parent / "paired.md").write_text(text, encoding="utf-8")
    if payload.get("paired") != paired:  # a run made before the paired differences, or resampled
        path.write_text(json.dumps({**payload, "paired": paired}, indent=2), encoding="utf-8")
    _plot_paired(path.parent / "fair_paired.png", paired)
    intervals = {w: {k: Interval(**iv) if isinstance(iv, Mapping) else iv for k, iv in by.items()}
                 for w, by in payload.get("intervals", {}).items()}
    controllers = [c for c in CONTROLLERS
                   if any(k.startswith(f"{c} ") for by in intervals.values() for k in by)]
    _plot_intervals(path.parent / "fair_M_e.png", controllers, intervals)
    print(text)
    print(f"wrote {path.parent / 'paired.md'}, {path.parent / 'fair_paired.png'} and"
          f" {path.parent / 'fair_M_e.png'}")
    return 0


def _intervals(cases: Sequence[Scenario], controllers: Sequence[str], seeds: Sequence[int],
               labels: Mapping[str, SetLabel], scores: Mapping[str, Mapping[str, Score]],
               held: Mapping[str, str], nominal: Mapping[str, Scenario], resamples: int
               ) -> dict[str, dict[str, Interval | str]]:
    """Per place scored and controller ("deso tuned" / "deso default", and "... sigma_e"):
    the bootstrap interval of the mean over seeds x plants, or why there is none. On a nominal
    Held-out places only: a nominal scenario has one plant, and an interval over three seeds
    alone would be no 95 % interval (the markdown gives the seeds' range there)."""
    own = {label: case for case, label in held.items()}
    out: dict[str, dict[str, Interval | str]] = {}
    for w, case in own.items():
        by = scores.get(w, {})
        res: dict[str, Interval | str] = {}
        for c in controllers:
            for metric, attr in (("M_e", "M_e_runs"), ("sigma_e", "sigma_e_runs")):
                for kind, keys in (("tuned", [SetLabel(c, case, s).key for s in seeds]),
                                   ("default", [SetLabel(c).key])):
                    rows = [getattr(by[k], attr) for k in keys if k in by]
                    if len(rows) != len(keys):
                        continue
                    name = f"{c} {kind}" + ("" if metric == "M_e" else " sigma_e")
                    try:
                        res[name] = bootstrap_mean(np.array(rows), resamples=resamples,
                                                   seed=len(out) * 100 + len(res))
                    except ValueError as exc:
                        res[name] = f"no interval: {exc}"
        out[w] = res
    return out


def _fair_markdown(args: argparse.Namespace, sets: Mapping[str, Any], cases: Sequence[Scenario],
                   controllers: Sequence[str], seeds: Sequence[int],
                   tuned: Mapping[str, Mapping[str, Mapping[int, TuneResult]]],
                   labels: Mapping[str, SetLabel], scores: Mapping[str, Mapping[str, Score]],
                   held: Mapping[str, str], nominal: Mapping[str, Scenario],
                   intervals: Mapping[str, Mapping[str, Interval | str]]) -> str:
    every = [r for v in tuned.values() for by in v.values() for r in by.values()]
    runs = sum(r.runs for r in every)
    wall = sum(r.wall_time for r in every)
    rig = (", ".join(f"{k} = {v:g}" for k, v in RIG_EFFECTS.items()) if args.rig else "none")
    lines = ["# Fair comparison: every controller tuned the same way", "",
             f"Generated by `vsphs fair` (`make fair`). Objective `{args.objective}`,"
             f" {args.robust_stat} over the first {args.robust} plant samples of each case's"
             f" [sweep] table; CMA-ES, budget {args.budget} evaluations per controller, case and"
             f" seed, seeds {', '.join(map(str, seeds))}; constraints: no failed run,"
             f" |u| = u_max at most {args.max_saturation:g} of the run, observer chatter index"
             f" <= {args.max_chatter:g}. Rig-limiting effects on the tuning and held-out plants:"
             f" {rig}. Held-out plants: {args.holdout_samples} per case from the [sweep] table"
             f" with every range widened x{args.holdout_widen:g}, another seed. {runs} tuning"
             f" runs in {wall:.0f} s. 95 % intervals: percentile bootstrap over seeds x plants,"
             f" {args.bootstrap} resamples."
             + (f" Set for every run: {', '.join(f'{k} = {v}' for k, v in sets.items())}."
                if sets else ""), ""]
    ctrl = cases[0].fmus["controller"]
    setting = [f"{n} = {sets.get(f'controller.{n}', ctrl.start_value(n))}"
               for n in ("discretization", "observer_substeps") if n in ctrl.variables]
    if setting:
        lines += [f"Controller observer setting: {', '.join(setting)} (FMU {ctrl.path.name},"
                  f" GUID {ctrl.model.guid}).", ""]
    # the statistics first: they carry the verdict
    lines += ["## Means with 95 % confidence intervals (M_e, sigma_e [deg])", ""]
    for w, by in intervals.items():
        lines += [f"### {w}", "", "| controller | M_e tuned | sigma_e tuned | M_e default |"
                  " rejected runs (tuned) |", "|---|---|---|---|---|"]
        for c in controllers:
            def cell(name: str) -> str:
                iv = by.get(name)
                return iv.text() if isinstance(iv, Interval) else (iv or "")
            rej = sum(scores[w][SetLabel(c, labels_case(w, cases, held), s).key].rejected
                      for s in seeds if SetLabel(c, labels_case(w, cases, held), s).key
                      in scores[w])
            lines.append(f"| {CONTROLLERS[c][1]} | {cell(f'{c} tuned')} |"
                         f" {cell(f'{c} tuned sigma_e')} | {cell(f'{c} default')} | {rej} |")
        tuned_iv = {CONTROLLERS[c][1]: by[f"{c} tuned"] for c in controllers
                    if isinstance(by.get(f"{c} tuned"), Interval)}
        if len(tuned_iv) > 1:
            lines += ["", "Ranking of the tuned controllers by M_e (`<`: the intervals separate;"
                      " `~`: they overlap, no ranking claimed): "
                      + "; ".join(ranking(tuned_iv)) + "."]
        lines.append("")
    for w in nominal:
        case = labels_case(w, cases, held)
        if case is None:
            continue
        lines += [f"### {w} (nominal plant, no rig effects): mean and range over the seeds",
                  "", "| controller | M_e tuned | sigma_e tuned | M_e default |", "|---|---|---|---|"]
        for c in controllers:
            got = [scores[w][SetLabel(c, case, s).key] for s in seeds]
            me, sg = [g.M_e for g in got], [g.sigma_e for g in got]
            d = scores[w][SetLabel(c).key]
            lines.append(f"| {CONTROLLERS[c][1]} | {_f(float(np.mean(me)))} ({_f(min(me))} .."
                         f" {_f(max(me))}) | {_f(float(np.mean(sg)))} ({_f(min(sg))} .."
                         f" {_f(max(sg))}) | {_f(d.M_e)} |")
        lines.append("")
    lines += ["## Tuning and convergence", "",
              "| case | controller | seed | default | tuned | improvement over the last half"
              " of the budget | evaluations | rejected runs |", "|---|---|---|---|---|---|---|---|"]
    for case, by in tuned.items():
        for c, per in by.items():
            for seed, r in per.items():
                lines.append(f"| {case} | {CONTROLLERS[c][1]} | {seed} | {_f(r.start.objective)}"
                             f" | {_f(r.best.objective)} | {100 * convergence(r):.2f} % |"
                             f" {len(r.history)} | {r.rejected_runs} |")
            finals = [r.best.objective for r in per.values() if math.isfinite(r.best.objective)]
            if len(finals) > 1:
                lines.append(f"| {case} | {CONTROLLERS[c][1]} | spread of the seeds |"
                             f" {_f(min(finals))} .. {_f(max(finals))} |"
                             f" {100 * (max(finals) - min(finals)) / min(finals):.1f} % | | | |")
    where = list(nominal) + [held[sc.name] for sc in cases if sc.name in held]
    lines += ["", "## Every set scored", "",
              "M_e / sigma_e [deg], pump energy [J] (held-out: means over the plants, and the"
              " 95th percentile of M_e; [n rejected]: plants on which the set violated a"
              " constraint, still in the mean)", "",
              "| controller | gains | " + " | ".join(where) + " |",
              "|---|---|" + "---|" * len(where)]
    for key, lab in labels.items():
        if lab.case is None:
            gains = "default"
        else:
            gains = ", ".join(f"{k} {v:.4g}" for k, v in
                              tuned[lab.case][lab.controller][lab.seed].best.values.items())
        cells = []
        for w in where:
            sc_ = scores.get(w, {}).get(key)
            if sc_ is None:
                cells.append("")
                continue
            cell = f"{_f(sc_.M_e)} / {_f(sc_.sigma_e)}, {_f(sc_.energy, 5)}"
            if sc_.runs > 1:
                cell += f" (p95 M_e {_f(sc_.M_e_p95)})"
            if sc_.rejected:
                cell += f" [{sc_.rejected} rejected]"
            cells.append(cell)
        lines.append(f"| {lab.title} | {gains} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def labels_case(w: str, cases: Sequence[Scenario], held: Mapping[str, str]) -> str | None:
    """The case whose tuned gains a place scored is judged by (its own)."""
    for sc in cases:
        if w == NOMINAL.get(sc.name, sc.name) or w == held.get(sc.name):
            return sc.name
    return None


def _plot_convergence_seeds(path: Path, by: Mapping[str, Mapping[int, TuneResult]],
                            title: str) -> Path:
    """Per controller: every evaluation's objective (dots) and the best so far of each seed."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(4.2 * len(by), 3.4))
    for i, (c, per) in enumerate(by.items()):
        ax = fig.add_subplot(1, len(by), i + 1)
        for seed, r in per.items():
            idx = np.array([e.index for e in r.history])
            obj = np.array([e.objective for e in r.history])
            ok = np.isfinite(obj)
            ax.plot(idx[ok], obj[ok], ".", ms=2, alpha=0.35)
            ax.plot(idx, best_so_far(r), "-", label=f"seed {seed}")
        start = next(iter(per.values())).start
        if start.admissible:
            ax.axhline(start.objective, color="k", ls=":", lw=1, label="default")
        ax.set_yscale("log")
        ax.set(xlabel="evaluation", ylabel="objective", title=CONTROLLERS[c][1])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _plot_intervals(path: Path, controllers: Sequence[str],
                    intervals: Mapping[str, Mapping[str, Interval | str]]) -> Path:
    """M_e means with their 95 % intervals, tuned and default, one panel per place scored."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(4.0 * max(len(intervals), 1), 3.6))
    for i, (w, by) in enumerate(intervals.items()):
        ax = fig.add_subplot(1, max(len(intervals), 1), i + 1)
        for j, kind in enumerate(("tuned", "default")):
            for k, c in enumerate(controllers):
                iv = by.get(f"{c} {kind}")
                if not isinstance(iv, Interval):
                    continue
                x = k + (j - 0.5) * 0.3
                ax.errorbar([x], [iv.mean], yerr=[[iv.mean - iv.low], [iv.high - iv.mean]],
                            fmt="o" if kind == "tuned" else "s", capsize=3,
                            color="tab:blue" if kind == "tuned" else "0.5",
                            label=kind if k == 0 else None)
        ax.set_xticks(range(len(controllers)), [CONTROLLERS[c][1] for c in controllers],
                      fontsize=8)
        ax.set_yscale("log")
        ax.set(ylabel="M_e [deg], mean and 95 % interval", title=textwrap.fill(w, 48))
        ax.title.set_fontsize(7)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _plot_paired(path: Path, paired: Mapping[str, Mapping[str, Any]]) -> Path:
    """The paired differences of M_e (A - B) with their 95 % intervals and the zero line, one
    panel per held-out place: an interval clear of the line ranks the pair."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(5.0 * max(len(paired), 1), 3.2))
    for i, (w, res) in enumerate(paired.items()):
        ax = fig.add_subplot(1, max(len(paired), 1), i + 1)
        pairs = [(k, iv) for k, iv in res.items()
                 if not k.endswith(" sigma_e") and isinstance(iv, Mapping)]
        for y, (key, iv) in enumerate(pairs):
            a, b = key.split(" - ")
            ax.errorbar([iv["mean"]], [y], xerr=[[iv["mean"] - iv["low"]], [iv["high"] - iv["mean"]]],
                        fmt="o", capsize=3, color="tab:blue")
        ax.axvline(0.0, color="0.4", lw=0.8)
        ax.set_yticks(range(len(pairs)), [" - ".join(CONTROLLERS[c][1] for c in k.split(" - "))
                                          for k, _ in pairs], fontsize=8)
        ax.set(xlabel="mean M_e, A - B [deg], and 95 % interval",
               title=textwrap.fill(w, 60))
        ax.title.set_fontsize(7)
        ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path
