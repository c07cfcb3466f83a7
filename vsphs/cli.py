"""Command line: ``python -m vsphs {run,compare,plot,cases,describe} ...``.

Exit codes: 0 success, 1 a simulation failed (or another run-time error), 2 a bad scenario or
bad arguments."""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path
from typing import Any, Sequence

from .master import SimulationError, System
from .metrics import metrics_of
from .report import compare_results, format_markdown, format_text, to_json
from .results import Result, read_result
from .scenario import CONTROLLERS, Scenario, ScenarioError, controller_mode, controller_name, \
    load_scenario

REPO = Path(__file__).resolve().parent.parent
SCENARIO_DIR = REPO / "scenarios"
PAPER_CASES = ("case1_slow", "case2_fast")


class _UsageError(Exception):
    pass


def _scenario_path(arg: str) -> Path:
    """A path, or the name of a shipped scenario ("case1_slow")."""
    p = Path(arg)
    if p.exists() or p.suffix:
        return p
    shipped = SCENARIO_DIR / f"{arg}.toml"
    return shipped if shipped.exists() else p


def _parse_sets(items: Sequence[str] | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items or ():
        if "=" not in item:
            raise _UsageError(f"--set {item!r}: expected fmu.variable=value")
        key, raw = item.split("=", 1)
        try:
            out[key.strip()] = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            raise _UsageError(f"--set {item!r}: {raw!r} is not a TOML value (number, true/false)")
    return out


def _load(args: argparse.Namespace, path: str | Path, controller: str | None = None) -> Scenario:
    return load_scenario(_scenario_path(str(path)), controller=controller, fmu_dir=args.fmu_dir,
                         parameters=_parse_sets(getattr(args, "set", None)))


def _progress(args: argparse.Namespace) -> bool | None:
    return args.progress


def _run_controllers(args: argparse.Namespace, scenario: Scenario, controllers: Sequence[str],
                     csv_dir: Path | None) -> tuple[list[Result], list[SimulationError]]:
    """Run one scenario once per controller on one System (reset between runs)."""
    results: list[Result] = []
    failures: list[SimulationError] = []
    with System(scenario) as system:
        for ctrl in controllers:
            csv = csv_dir / f"{ctrl}.csv" if csv_dir is not None else None
            try:
                results.append(system.run(parameters={"controller.mode": controller_mode(ctrl)},
                                          coupling=args.coupling, progress=_progress(args),
                                          csv=csv))
            except SimulationError as err:
                print(f"vsphs: {scenario.name}/{ctrl}: {err}", file=sys.stderr)
                failures.append(err)
                if err.result is not None and len(err.result.data):
                    results.append(err.result)
    return results, failures


# ---------------------------------------------------------------------------------------------
# commands


def cmd_run(args: argparse.Namespace) -> int:
    scenario = _load(args, args.scenario, args.controller)
    for note in scenario.order_notes if args.verbose else ():
        print(f"note: {note}", file=sys.stderr)
    with System(scenario) as system:
        res = system.run(coupling=args.coupling, progress=_progress(args), csv=args.out)
    m = metrics_of(res)
    if args.json:
        print(json.dumps({"scenario": res.scenario, "controller": res.controller,
                          "coupling": res.coupling, "step": res.step, "steps": len(res.data) - 1,
                          "wall_time": res.wall_time, "csv": str(args.out) if args.out else None,
                          **m.as_dict()}, indent=2))
    else:
        ctrl = controller_name(controller_mode(res.controller), True) if res.controller else "-"
        print(f"{res.scenario} [{ctrl}, {res.coupling}, h = {res.step:g} s]:"
              f" {len(res.data) - 1} steps in {res.wall_time:.2f} s")
        print(f"  window {m.window[0]:g}-{m.window[1]:g} s: M_e = {m.M_e:.4f} deg,"
              f" mu_e = {m.mu_e:.4f} deg, sigma_e = {m.sigma_e:.4f} deg"
              + (f", pump energy = {m.energy:.1f} J" if m.energy is not None else ""))
        if args.out:
            print(f"  wrote {args.out}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    scenario = _load(args, args.scenario)
    csv_dir = Path(args.out_dir) if args.out_dir else None
    results, failures = _run_controllers(args, scenario, list(CONTROLLERS), csv_dir)
    if not results:
        return 1
    cmp = compare_results(results)
    if args.json:
        print(json.dumps(to_json(cmp), indent=2))
    else:
        print(format_text(cmp))
    if args.plot_dir:
        from .plots import plot_results
        files = plot_results(results, args.plot_dir)
        if not args.json:
            print(f"wrote {len(files)} figures to {args.plot_dir}")
    return 1 if failures else 0


def cmd_plot(args: argparse.Namespace) -> int:
    from .plots import plot_results
    results = []
    for p in args.results:
        try:
            results.append(read_result(p))
        except OSError as exc:
            raise _UsageError(f"cannot read {p}: {exc.strerror or exc}")
        except (ValueError, IndexError) as exc:
            raise _UsageError(f"{p} is not a result CSV: {exc}")
    files = plot_results(results, args.out_dir, prefix=args.prefix)
    for f in files:
        print(f)
    return 0


def cmd_cases(args: argparse.Namespace) -> int:
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from .plots import plot_results
    tables_md = ["# Simulated tracking errors beside the paper's rig figures", "",
                 "Generated by `python -m vsphs cases`. Table 1 parameters as printed"
                 " (D_P = 0.1544e-7 m^3/rad, SPEC section 8) unless a scenario says otherwise.",
                 ""]
    payload = []
    failed = False
    for name in args.scenarios or PAPER_CASES:
        scenario = _load(args, name)
        sdir = out / scenario.name
        results, failures = _run_controllers(args, scenario, list(CONTROLLERS), sdir)
        failed |= bool(failures)
        if not results:
            continue
        cmp = compare_results(results)
        plot_results(results, sdir)
        payload.append(to_json(cmp))
        tables_md.append(format_markdown(cmp))
        if not args.json:
            print(format_text(cmp))
            print(f"CSVs and figures in {sdir}")
            print()
    (out / "summary.md").write_text("\n".join(tables_md), encoding="utf-8")
    if args.json:
        print(json.dumps(payload, indent=2))
    else:
        print(f"wrote {out / 'summary.md'}")
    return 1 if failed else 0


def cmd_describe(args: argparse.Namespace) -> int:
    sc = _load(args, args.scenario, args.controller)
    print(f"{sc.name}: {sc.description}")
    print(f"  file {sc.path}")
    print(f"  t = {sc.start_time:g} .. {sc.stop_time:g} s, h = {sc.step:g} s ({sc.n_steps} steps),"
          f" {sc.coupling}")
    print(f"  order {' -> '.join(sc.order)} ({'explicit' if sc.order_explicit else 'implied'})")
    for note in sc.order_notes:
        print(f"    {note}")
    for f in sc.fmus.values():
        print(f"  {f.name}: {f.path} {f.parameters}")
    for c in sc.connections:
        print(f"  {c.src} -> {c.dst}")
    for e in sc.events:
        print(f"  at t = {e.time:g} s: {e.variable} = {e.value!r}")
    print(f"  records {len(sc.record)} variables; metrics {sc.metrics}")
    return 0


# ---------------------------------------------------------------------------------------------
# parser


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m vsphs",
                                description="Co-simulation of the pump-controlled hydraulic"
                                " actuator (plant, controller and reference FMUs).")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def common(sp: argparse.ArgumentParser, runs: bool = True) -> None:
        sp.add_argument("--fmu-dir", metavar="DIR",
                        help="directory of the FMUs (default $VSPHS_FMU_DIR or <repo>/build)")
        if runs:
            sp.add_argument("--coupling", choices=("gauss-seidel", "jacobi"),
                            help="override the scenario's coupling")
            sp.add_argument("--set", action="append", metavar="FMU.VAR=VALUE",
                            help="override a parameter, e.g. plant.load_mass=15 (repeatable)")
            g = sp.add_mutually_exclusive_group()
            g.add_argument("--progress", action="store_true", default=None,
                           help="always show a progress bar")
            g.add_argument("--no-progress", dest="progress", action="store_false",
                           help="never show a progress bar (default: on long runs in a terminal)")

    sp = sub.add_parser("run", help="run one scenario with one controller",
                        description="Run one scenario and print its tracking metrics.")
    sp.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    sp.add_argument("--controller", choices=("deso", "seso", "pid", "1", "2", "3"),
                    help="controller: deso = 1, seso = 2, pid = 3 (default: the scenario's)")
    sp.add_argument("--out", metavar="CSV", help="write the result as CSV (+ .meta.json)")
    sp.add_argument("--json", action="store_true", help="print the metrics as JSON")
    sp.add_argument("-v", "--verbose", action="store_true", help="print notes about the order")
    common(sp)
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("compare", help="run one scenario with all three controllers",
                        description="Run a scenario with VF-PID, SESO-OFRBC and DESO-OFRBC and"
                        " print the table beside the paper's rig figures.")
    sp.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    sp.add_argument("--json", action="store_true", help="print the table as JSON")
    sp.add_argument("--plot-dir", metavar="DIR", help="also write the figures into DIR")
    sp.add_argument("--out-dir", metavar="DIR", help="also write one CSV per controller into DIR")
    common(sp)
    sp.set_defaults(func=cmd_compare)

    sp = sub.add_parser("plot", help="figures from result CSVs",
                        description="Write PNG figures from result CSVs (one per controller).")
    sp.add_argument("results", nargs="+", metavar="RESULT_CSV")
    sp.add_argument("--out-dir", default="results/plots", metavar="DIR",
                    help="where to write the PNGs (default results/plots)")
    sp.add_argument("--prefix", default="", help="prefix of the PNG file names")
    sp.set_defaults(func=cmd_plot)

    sp = sub.add_parser("cases", help="both paper case studies, all controllers, all outputs",
                        description="Run the paper's case studies with all three controllers;"
                        " print the tables, write CSVs and figures under OUT_DIR/<scenario>/ and"
                        " the tables to OUT_DIR/summary.md.")
    sp.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                    help=f"scenarios to run instead of {', '.join(PAPER_CASES)}")
    sp.add_argument("--out-dir", default=str(REPO / "results"), metavar="DIR",
                    help="output directory (default <repo>/results)")
    sp.add_argument("--json", action="store_true", help="print the tables as JSON")
    common(sp)
    sp.set_defaults(func=cmd_cases)

    sp = sub.add_parser("describe", help="print a scenario as loaded",
                        description="Load and check a scenario; print its stepping order,"
                        " connections and events.")
    sp.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    sp.add_argument("--controller", choices=("deso", "seso", "pid", "1", "2", "3"))
    common(sp, runs=False)
    sp.set_defaults(func=cmd_describe)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ScenarioError as exc:
        print(f"vsphs: scenario error: {exc}", file=sys.stderr)
        return 2
    except _UsageError as exc:
        print(f"vsphs: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"vsphs: simulation failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("vsphs: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"vsphs: {exc}", file=sys.stderr)
        return 1
