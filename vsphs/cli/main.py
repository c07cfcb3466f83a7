"""Command line: ``python -m vsphs {run,compare,plot,cases,sweep,tune,fair,describe,check,
references,export,libcosim} ...``.

Exit codes: 0 success, 1 a simulation failed (or another run-time error), 2 a bad scenario or
bad arguments."""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import sys
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any, Sequence

from ..engine.errors import Terminated, UsageError, terminate_as_interrupt
from ..engine.lock import OutputLock
from ..engine.description import DescriptionError
from ..engine.fmu import LEVELS
from ..engine.execution import SimulationError
from ..study.master import System
from ..study.metrics import has_metrics, metrics_of
from ..study.report import (CASES_HEADER, compare_results, format_markdown, format_messages,
                     format_text, run_json, run_summary, to_json)
from ..engine.results import Result
from ..study.overlay import Overlay, check_overlay, overlay_parameters, read_overlay, scoped_controllers
from ..study.scenario import Scenario, load_scenario
from ..study.paper import (CONTROLLER_CHOICES, CONTROLLERS, PAPER_CASES, StudyError, controller_mode, controller_name,
                    needs_controller, parse_controller_list)

PACKAGE = Path(__file__).resolve().parents[1]
REPO = PACKAGE.parent


def _scenario_dir() -> Path:
    """The shipped scenarios: <repo>/scenarios in a checkout, else the installed copy."""
    from ..ci.references import SCENARIO_DIR as shipped
    return shipped


def _results_dir() -> Path:
    """Default output folder: <repo>/results in a checkout, else ./results."""
    from ..ci.references import in_checkout
    return REPO / "results" if in_checkout() else Path.cwd() / "results"


SCENARIO_DIR = _scenario_dir()


def _scenario_path(arg: str) -> Path:
    """A path, or the name of a shipped scenario ("case1_slow"). A name that is neither is a
    usage error listing the shipped scenarios, the nearest first."""
    p = Path(arg)
    if p.exists():
        return p
    shipped = _scenario_dir() / f"{arg}.toml"
    if not p.suffix and shipped.exists():
        return shipped
    import difflib
    names = sorted(f.stem for f in _scenario_dir().glob("*.toml"))
    near = difflib.get_close_matches(p.stem, names, n=3, cutoff=0.5)
    hint = f"; did you mean {' or '.join(near)}?" if near else ""
    raise UsageError(f"{arg}: no such scenario file nor shipped scenario{hint} (shipped:"
                      f" {', '.join(names)})")


def _parse_sets(items: Sequence[str] | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items or ():
        if "=" not in item:
            raise UsageError(f"--set {item!r}: expected fmu.variable=value")
        key, raw = item.split("=", 1)
        try:
            out[key.strip()] = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            if not re.match(r"^\s*[-+.\d]", raw):
                raise UsageError(f"--set {item!r}: {raw!r} is not a TOML value (number,"
                                  " true/false) nor a number with a unit (\"160 bar\")")
            out[key.strip()] = raw.strip()      # a number with a unit: 160bar, "20 deg"
    return out


def _overlays(args: argparse.Namespace) -> list[Overlay]:
    return [read_overlay(p) for p in getattr(args, "params_file", None) or ()]


def _load(args: argparse.Namespace, path: str | Path, controller: str | None = None) -> Scenario:
    """The scenario with the --params-file overlays (those tuned for another controller are
    left for the runs of that controller) and then --set applied."""
    overlays = _overlays(args)
    params = overlay_parameters(overlays, controller)
    params.update(_parse_sets(getattr(args, "set", None)))
    scenario = load_scenario(_scenario_path(str(path)), controller=controller,
                             fmu_dir=args.fmu_dir, parameters=params)
    for o in overlays:
        check_overlay(scenario, o)
    for w in scenario.limit_warnings:
        print(f"vsphs: warning: {w['message']}", file=sys.stderr)
    return scenario


def _report_warnings(res: Result, scenario: Scenario, label: str = "") -> None:
    """The run's findings (end stops, relief valve) not already reported at load."""
    for w in res.warnings:
        if w not in scenario.limit_warnings:
            print(f"vsphs: warning: {label}{w['message']}", file=sys.stderr)


def _scoped(args: argparse.Namespace, controller: str) -> dict[str, Any]:
    """Run parameters of one controller's runs: the overlays tuned for it, then --set."""
    scoped = [o for o in _overlays(args) if o.tuned_for is not None]
    return {**overlay_parameters(scoped, controller), **_parse_sets(getattr(args, "set", None))}


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 1") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 1")
    return n


def _plot_events(scenario: Scenario) -> list:
    from ..study.plots import Event
    return [Event(e.time, f"{e.variable} = {e.value!r}") for e in scenario.events]


def _progress(args: argparse.Namespace) -> bool | None:
    return getattr(args, "progress", None)


def _min_level(args: argparse.Namespace) -> int | None:
    """The lowest FMU message status reported (None: report none)."""
    if getattr(args, "quiet", False):
        return None
    level = getattr(args, "log_level", None) or "warning"
    return None if level == "none" else LEVELS[level]


def _system(args: argparse.Namespace, scenario: Scenario) -> System:
    """The System with the logging the arguments ask for: --fmi-log traces every FMI call to
    stderr; --log-level debug/info switches the FMUs' debug logging on."""
    def fmi_line(line: str) -> None:
        print(f"fmi: {line}", file=sys.stderr)
    trace = fmi_line if getattr(args, "fmi_log", False) else None
    level = LEVELS[getattr(args, "log_level", None) or "warning"]
    return System(scenario, logging_on=level < 1, trace=trace, message_level=min(level, 4))


def _report_messages(args: argparse.Namespace, messages: Sequence[dict[str, Any]],
                     label: str = "") -> list[dict[str, Any]]:
    """Print the FMU messages at or above --log-level to stderr (one per kind, with its
    count); return those reported."""
    level = _min_level(args)
    if level is None:
        return []
    shown = [m for m in messages if LEVELS.get(m["status"], 0) >= level]
    for line in format_messages(shown):
        print(f"vsphs: {label}{line}", file=sys.stderr)
    return shown


def _inputs_of(scenario: Scenario) -> list[Path]:
    files = [scenario.path] if scenario.path else []
    files += [spec.path for spec in scenario.fmus.values()]
    return [Path(f).resolve() for f in files]


def _check_output_file(path: str | Path, scenario: Scenario | None, what: str = "--out") -> Path:
    """Before any simulation: the folder of ``path`` exists (or is created) and is writable,
    ``path`` is not a folder and not one of the run's inputs (scenario, FMUs)."""
    path = Path(path)
    from ..engine.results import meta_path
    if scenario is not None:
        inputs = _inputs_of(scenario)
        for candidate in (path, meta_path(path)):
            if candidate.resolve() in inputs:
                raise UsageError(f"{what} {path}: that is one of the run's inputs"
                                  f" ({candidate}); choose another output file")
    if path.is_dir():
        raise UsageError(f"{what} {path}: is a folder; expected a CSV file name")
    _check_output_dir(path.parent if str(path.parent) else Path("."), what, path)
    return path


def _hold(args: argparse.Namespace, target: str | Path, *, folder: bool, what: str) -> None:
    """Lock an output folder or file for the rest of the command (vsphs.engine.lock): a second
    vsphs process writing it meanwhile is refused, in one line naming this one."""
    stack = getattr(args, "output_locks", None)
    if stack is not None:
        stack.enter_context(OutputLock(target, folder=folder, what=what, error=UsageError))


def _check_output_dir(folder: str | Path, what: str = "--out-dir",
                      shown: str | Path | None = None) -> Path:
    folder = Path(folder)
    shown = shown if shown is not None else folder
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{what} {shown}: cannot create the folder {folder}:"
                          f" {exc.strerror or exc}")
    if not folder.is_dir():
        raise UsageError(f"{what} {shown}: {folder} is not a folder")
    import tempfile
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".vsphs-write-test-"):
            pass
    except OSError as exc:
        raise UsageError(f"{what} {shown}: the folder {folder} is not writable:"
                          f" {exc.strerror or exc}")
    return folder


def _run_controllers(args: argparse.Namespace, scenario: Scenario, controllers: Sequence[str],
                     csv_dir: Path | None) -> tuple[list[Result], list[SimulationError]]:
    """Run one scenario once per controller on one System (reset between runs)."""
    results: list[Result] = []
    failures: list[SimulationError] = []
    with _system(args, scenario) as system:
        for ctrl in controllers:
            csv = csv_dir / f"{ctrl}.csv" if csv_dir is not None else None
            try:
                res = system.run(parameters={**_scoped(args, ctrl),
                                             "controller.mode": controller_mode(ctrl)},
                                 coupling=args.coupling, progress=_progress(args), csv=csv)
                results.append(res)
                if not res.completed:
                    print(f"vsphs: {scenario.name}/{ctrl}: incomplete: {res.error}",
                          file=sys.stderr)
                    failures.append(SimulationError(ctrl, res.stopped_at or 0.0, res.status,
                                                    "run", res.error, res))
            except SimulationError as err:
                print(f"vsphs: {scenario.name}/{ctrl}: {err}", file=sys.stderr)
                failures.append(err)
                if err.result is not None and len(err.result.data):
                    results.append(err.result)
                res = err.result
            if res is not None:
                _report_messages(args, res.messages, f"{ctrl}: ")
                _report_warnings(res, scenario, f"{ctrl}: ")
    return results, failures


# ---------------------------------------------------------------------------------------------
# commands


def _run_controller(args: argparse.Namespace) -> str | None:
    """--controller, else the one controller the --params-file overlays were tuned for."""
    scoped = scoped_controllers(_overlays(args))
    ctrl = controller_name(controller_mode(args.controller)) if args.controller else None
    if ctrl is None and len(scoped) > 1:
        raise UsageError(f"--params-file: overlays tuned for {', '.join(scoped)}; choose one"
                          " with --controller")
    if ctrl is not None and scoped and ctrl not in scoped:
        raise UsageError(f"--params-file: the overlays are tuned for {', '.join(scoped)},"
                          f" not for --controller {ctrl}")
    return ctrl or (scoped[0] if scoped else None)


def cmd_run(args: argparse.Namespace) -> int:
    scenario = _load(args, args.scenario, _run_controller(args))
    if args.out:
        _check_output_file(args.out, scenario)
        _hold(args, args.out, folder=False, what="--out")
    for note in scenario.order_notes if args.verbose else ():
        print(f"note: {note}", file=sys.stderr)
    with _system(args, scenario) as system:
        try:
            res = system.run(coupling=args.coupling, progress=_progress(args), csv=args.out)
        except SimulationError as err:
            if err.result is not None:
                _report_messages(args, err.result.messages)
                _report_warnings(err.result, scenario)
            raise
    _report_messages(args, res.messages)
    _report_warnings(res, scenario)
    m = metrics_of(res) if has_metrics(res) else None
    out = str(args.out) if args.out else None
    if args.json:
        payload = run_json(res, m, out)
        print(json.dumps(payload, indent=2))
    else:
        print(run_summary(res, m, out))
    return 0 if res.completed else 1


def cmd_compare(args: argparse.Namespace) -> int:
    scenario = _load(args, args.scenario)
    needs_controller(scenario, "compare")
    csv_dir = _check_output_dir(args.out_dir) if args.out_dir else None
    if csv_dir is not None:
        _hold(args, csv_dir, folder=True, what="--out-dir")
    if args.plot_dir:
        _check_output_dir(args.plot_dir, "--plot-dir")
        if Path(args.plot_dir).resolve() != (csv_dir.resolve() if csv_dir else None):
            _hold(args, args.plot_dir, folder=True, what="--plot-dir")
    results, failures = _run_controllers(args, scenario, list(CONTROLLERS), csv_dir)
    if not results:
        return 1
    cmp = compare_results(results)
    sets = _parse_sets(getattr(args, "set", None))
    changed = [f"{k} = {sets[k]!r}" for k in sorted(sets) if k.startswith("plant.")]
    caveat = None
    if cmp.paper_case is not None and changed:
        caveat = (f"the rig figures are the paper's plant; this run changes {', '.join(changed)},"
                  " so they are not what this plant should reproduce")
    if args.json:
        payload = to_json(cmp)
        payload["rig_caveat"] = caveat
        print(json.dumps(payload, indent=2))
    else:
        print(format_text(cmp))
        if caveat:
            print(f"note: {caveat}")
    if args.plot_dir:
        from ..study.plots import plot_results
        files = plot_results(results, args.plot_dir, events=_plot_events(scenario))
        if not args.json:
            print(f"wrote {len(files)} figures to {args.plot_dir}")
    return 1 if failures else 0


def _annotate_units(results: list, fmu: str, fmu_dir: str | None) -> None:
    """--units-from: the units of a plain result's columns from an FMU's modelDescription (a
    path to an .fmu, or the name of one in the FMU directory, e.g. vsphs_plant)."""
    from fmpy import read_model_description
    from ..engine.results import annotate_from_model
    path = Path(fmu)
    if not path.is_file():
        from ..study.paper import default_fmu_dir
        name = fmu if fmu.endswith(".fmu") else f"{fmu}.fmu"
        path = Path(fmu_dir or default_fmu_dir()) / name
    if not path.is_file():
        raise UsageError(f"--units-from {fmu}: expected an .fmu file or the name of one in"
                         f" {path.parent}")
    try:
        model = read_model_description(str(path))
    except Exception as exc:  # fmpy raises several types for a file that is not an FMU
        raise UsageError(f"--units-from {fmu}: {path} is not an FMU ({exc})") from None
    for res in results:
        annotate_from_model(res, model, prefix=path.stem)


def cmd_plot(args: argparse.Namespace) -> int:
    from ..study.plots import plot_results
    from ..engine.results import read_result
    results = [read_result(p) for p in args.results]
    for fmu in args.units_from or ():
        _annotate_units(results, fmu, args.fmu_dir)
    if args.label and len(args.label) != len(results):
        raise UsageError(f"--label given {len(args.label)} times for {len(results)} result files")
    events = []
    if args.scenario:
        events = _plot_events(load_scenario(_scenario_path(args.scenario), fmu_dir=args.fmu_dir))
    files = plot_results(results, args.out_dir, prefix=args.prefix, labels=args.label,
                         names=[Path(p).stem for p in args.results], events=events)
    if not files:
        raise UsageError(f"nothing to plot: {', '.join(args.results)} have no numeric columns"
                          " besides time")
    for f in files:
        print(f)
    return 0


def cmd_cases(args: argparse.Namespace) -> int:
    out = _check_output_dir(args.out_dir or _results_dir())
    _hold(args, out, folder=True, what="--out-dir")
    from ..study.plots import plot_results
    tables_md = list(CASES_HEADER)
    payload = []
    failed = False
    scenarios = [_load(args, name) for name in args.scenarios or PAPER_CASES]
    for scenario in scenarios:
        needs_controller(scenario, "cases")
    for scenario in scenarios:
        sdir = out / scenario.name
        results, failures = _run_controllers(args, scenario, list(CONTROLLERS), None)
        failed |= bool(failures)
        if not results:
            continue
        from ..engine.recording import write_every
        for res in results:
            write_every(res, sdir / f"{res.controller or scenario.name}.csv", args.every)
        cmp = compare_results(results)
        plot_results(results, sdir, events=_plot_events(scenario))
        if args.figures_dir:
            _docs_figures(results, scenario, Path(args.figures_dir))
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


#: the figures of the paper's cases that docs/ shows (README), per paper case
DOCS_FIGURES = {1: ("tracking", "errors", "disturbances", "pressures"), 2: ("errors",)}


def _docs_figures(results: Sequence[Result], scenario: Scenario, folder: Path) -> list[Path]:
    """cases --figures-dir: the README's figures of a paper case, as <folder>/case<n>_<name>.png,
    each stamped with what it was made from (a test fails when they are stale)."""
    import shutil
    import tempfile
    from ..study.plots import figures_stamp, plot_results
    case = scenario.metrics.paper_case
    if case not in DOCS_FIGURES or scenario.path is None:
        return []
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    with tempfile.TemporaryDirectory() as tmp:
        plot_results(results, tmp, events=_plot_events(scenario),
                     stamp=figures_stamp(scenario.path))
        for name in DOCS_FIGURES[case]:
            target = folder / f"case{case}_{name}.png"
            shutil.copyfile(Path(tmp) / f"{name}.png", target)
            written.append(target)
    return written


def cmd_describe(args: argparse.Namespace) -> int:
    from ..study.describe import describe_scenario
    sc = _load(args, args.scenario, args.controller)
    overrides = _parse_sets(getattr(args, "set", None))
    file_only = load_scenario(_scenario_path(str(args.scenario)), controller=args.controller,
                              fmu_dir=args.fmu_dir) if overrides else None
    print(describe_scenario(sc, file_only, overrides))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from ..study.sweep import SweepInterrupted, run_sweep, scheduler_address
    controllers = None
    if args.controllers is not None:
        try:
            controllers = parse_controller_list(args.controllers)
        except ValueError as exc:
            raise UsageError(str(exc))
    if args.samples is not None and args.samples < 1:
        raise UsageError(f"--samples {args.samples}: expected an integer >= 1")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed {args.seed}: expected an integer >= 0")
    if args.workers is not None and args.workers < 0:
        raise UsageError(f"--workers {args.workers}: expected an integer >= 0")
    if args.scheduler is not None:
        try:
            scheduler_address(args.scheduler)
        except ValueError as exc:
            raise UsageError(f"--scheduler {exc}")
    scenario = _load(args, args.scenario)
    if scenario.sweep is None:
        raise UsageError(f"{scenario.path}: no [sweep] table (see scenarios/README.md)")
    needs_controller(scenario, "sweep")
    out = Path(args.out_dir) if args.out_dir else _results_dir() / "sweep" / scenario.name
    _check_output_dir(out)
    _hold(args, out, folder=True, what="--out-dir")
    scoped = scoped_controllers(_overlays(args))
    try:
        if not scoped:
            res = run_sweep(scenario, samples=args.samples, seed=args.seed,
                            controllers=controllers, workers=args.workers,
                            scheduler=args.scheduler, coupling=args.coupling,
                            progress=_progress(args), out_csv=out / "samples.csv",
                            resume=args.resume)
        else:   # overlays tuned per controller: one sweep per controller, the same samples
            parts = [run_sweep(_load(args, args.scenario, c), samples=args.samples,
                               seed=args.seed, controllers=[c], workers=args.workers,
                               scheduler=args.scheduler, coupling=args.coupling,
                               progress=_progress(args), out_csv=out / f"samples_{c}.csv",
                               resume=args.resume)
                     for c in (controllers or scenario.sweep.controllers)]
            order = {c: i for i, p in enumerate(parts) for c in p.controllers}
            res = replace(parts[0], controllers=tuple(order),
                          rows=sorted((r for p in parts for r in p.rows),
                                      key=lambda r: (r["sample"], order[r["controller"]])),
                          wall_time=sum(p.wall_time for p in parts))
            res.write_csv(out / "samples.csv")
    except SweepInterrupted as exc:
        print(f"vsphs: sweep interrupted: {exc}", file=sys.stderr)
        return 143 if exc.terminated else 130
    except ValueError as exc:
        raise UsageError(str(exc))
    except RuntimeError as exc:
        print(f"vsphs: sweep: {exc}", file=sys.stderr)
        return 1
    res.files["csv"] = str(out / "samples.csv")
    if not args.no_plot:
        res.files["boxplot"] = str(res.plot(out / "boxplot.png"))
    if args.json:
        print(json.dumps(res.to_json(), indent=2))
    else:
        print(res.format_text())
        print(f"wrote {', '.join(res.files.values())}")
    return 1 if res.failures else 0


# --- exchange with other tools: reference comparison, OSP/SSP export, libcosim


def cmd_references(args: argparse.Namespace) -> int:
    from ..study.compare import format_comparison
    from ..ci.references import REFERENCE_DIR, check_references, write_references
    from ..ci.references import in_checkout
    if not args.check and not args.out_dir and not in_checkout():
        raise UsageError(f"references: the shipped references ({REFERENCE_DIR}) belong to the"
                          " installed package; give --out-dir DIR to write new ones")
    directory = Path(args.out_dir) if args.out_dir else REFERENCE_DIR
    def say(what: str) -> None:
        if not args.json:
            print(f"  running {what}", file=sys.stderr)
    if not args.check:
        _check_output_dir(directory)
        _hold(args, directory, folder=True, what="--out-dir")
        for path in write_references(directory, fmu_dir=args.fmu_dir, progress=say):
            print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
        print(f"wrote {directory / 'manifest.json'}")
        return 0
    results = check_references(directory, fmu_dir=args.fmu_dir, progress=say)
    if args.json:
        print(json.dumps([cmp.as_dict() for _, _, cmp in results], indent=2))
    else:
        for _, _, cmp in results:
            print(format_comparison(cmp))
    return 0 if all(cmp.ok for _, _, cmp in results) else 1


def cmd_export(args: argparse.Namespace) -> int:
    from ..export.structures import export_osp, export_ssp
    scenario = _load(args, args.scenario, args.controller)
    fmt = args.format
    out = Path(args.out) if args.out else Path(
        f"{scenario.name}.ssp" if fmt == "ssp" else f"{scenario.name}_{fmt}")
    try:
        if fmt == "osp":
            exported = export_osp(scenario, out, copy_fmus=not args.no_copy)
            print(f"wrote {exported.structure}")
            if exported.events is not None:
                print(f"wrote {exported.events} (libcosim scenario with the timed events)")
        else:
            if fmt == "ssp" and out.suffix.lower() != ".ssp":
                raise UsageError(f"--out {out}: an SSP archive's name ends in .ssp")
            if fmt == "ssd" and out.suffix.lower() == ".ssp":
                raise UsageError(f"--out {out}: --format ssd writes a folder; use --format ssp")
            path = export_ssp(scenario, out)
            print(f"wrote {path if fmt == 'ssp' else path / 'SystemStructure.ssd'}")
    except UsageError:
        raise
    except ValueError as exc:
        raise UsageError(f"{scenario.path}: {exc}")
    from ..export.structures import not_carried
    for note in not_carried(scenario, fmt):
        print(f"not carried: {note}", file=sys.stderr)
    return 0


def cmd_libcosim(args: argparse.Namespace) -> int:
    from ..export.libcosim import LibcosimError, run_libcosim
    scenario = _load(args, args.scenario, args.controller)
    try:
        res = run_libcosim(scenario, via=args.via, work_dir=args.keep)
    except (LibcosimError, ValueError) as exc:
        print(f"vsphs: libcosim: {exc}", file=sys.stderr)
        return 1
    if args.out:
        res.write(args.out)
    report: dict[str, Any] = {"scenario": res.scenario, "controller": res.controller,
                              "via": args.via, "steps": len(res.data) - 1,
                              "wall_time": res.wall_time, "csv": args.out}
    worst = 0.0
    if args.compare_master:
        from ..study.compare import relative_differences
        with _system(args, scenario) as system:
            ref = system.run(coupling="jacobi", progress=_progress(args))
        diffs = relative_differences(res.data, ref.data, list(res.columns[1:]))
        worst = max(diffs.values(), default=0.0)
        report["max_relative_difference_to_master_jacobi"] = worst
        report["relative_difference_per_signal"] = diffs
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"{res.scenario} in libcosim ({args.via}): {len(res.data) - 1} steps in"
              f" {res.wall_time:.2f} s" + (f"; wrote {args.out}" if args.out else ""))
        if args.compare_master:
            print(f"  largest difference to the master's Jacobi run: {worst:.3g}"
                  " (relative to each signal's largest magnitude)")
    return 1 if worst > args.rtol else 0



def cmd_bode(args: argparse.Namespace) -> int:
    """The closed loop's frequency response from a chirp scenario: Bode plot, bandwidth and
    margins (vsphs.study.response)."""
    import math
    from ..study.response import plot_bode, run_frequency_response
    scenario = _load(args, args.scenario, _run_controller(args))
    out = _check_output_dir(args.out_dir)
    with _system(args, scenario) as system:
        res = system.run(coupling=args.coupling, progress=_progress(args))
    _report_messages(args, res.messages)
    _report_warnings(res, scenario)
    f_range = None
    ref = scenario.fmus.get("reference")
    if ref is not None and ref.start_value("shape") == 5:       # the linear chirp
        f_range = (float(ref.start_value("omega")) / (2 * math.pi),
                   float(ref.start_value("omega_end")) / (2 * math.pi))
    try:
        fr = run_frequency_response(res, f_range)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    title = f"{scenario.name}, {res.controller or ''}"
    png = plot_bode(fr, out / f"{scenario.name}_{res.controller or 'run'}_bode.png", title)
    summary = {"scenario": scenario.name, "controller": res.controller, "png": str(png),
               **fr.summary()}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        def show(x: float | None, unit: str, at: float | None = None) -> str:
            if x is None:
                return "not reached in the trusted band"
            return f"{x:.3g} {unit}" + (f" at {at:.3g} Hz" if at is not None else "")
        lo, hi = fr.f_band
        print(f"{scenario.name} [{res.controller}], {lo:.3g} to {hi:.3g} Hz: bandwidth (-3 dB)"
              f" {show(fr.bandwidth, 'Hz')}, phase margin"
              f" {show(fr.phase_margin, 'deg', fr.crossover)}, gain margin"
              f" {show(fr.gain_margin, 'dB', fr.phase_crossover)}; wrote {png}")
    return 0 if res.completed else 1


def cmd_tune(args: argparse.Namespace) -> int:
    from ..study.fair import tune_command
    if getattr(args, "out", None):
        _check_output_dir(Path(args.out).parent, "--out", args.out)
        _hold(args, args.out, folder=False, what="--out")
    return tune_command(args, lambda path: _load(args, path), _parse_sets(args.set))


def cmd_fair(args: argparse.Namespace) -> int:
    from ..study.fair import fair_command
    out = _check_output_dir(args.out_dir or _results_dir() / "fair")
    _hold(args, out, folder=True, what="--out-dir")
    return fair_command(args, lambda path: _load(args, path), _parse_sets(args.set),
                        _results_dir())


# ---------------------------------------------------------------------------------------------
# parser


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="vsphs",
                                description="Co-simulation of the pump-controlled hydraulic"
                                " actuator (plant, controller and reference FMUs).")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def common(sp: argparse.ArgumentParser, runs: bool = True) -> None:
        sp.add_argument("--fmu-dir", metavar="DIR",
                        help="directory of the FMUs (default $VSPHS_FMU_DIR, <repo>/build, or"
                        " the FMUs installed with the package)")
        if runs:
            sp.add_argument("--fmi-log", action="store_true",
                            help="trace every FMI call (arguments and status) to stderr"
                            " (slower: the traced path)")
            sp.add_argument("--log-level", choices=("debug", "info", "warning", "error",
                                                    "none"),
                            help="FMU messages reported on stderr: this level and above, once"
                            " per kind with a count (default warning; debug/info switch the"
                            " FMUs' debug logging on)")
            sp.add_argument("-q", "--quiet", action="store_true",
                            help="report no FMU messages")
            sp.add_argument("--coupling", choices=("gauss-seidel", "jacobi"),
                            help="override the scenario's coupling")
            sp.add_argument("--set", action="append", metavar="FMU.VAR=VALUE",
                            help="override a parameter, e.g. plant.load_mass=15 (repeatable)")
            sp.add_argument("--params-file", action="append", metavar="TUNED.toml",
                            help="parameter overlay, e.g. written by `tune` (repeatable; one"
                            " tuned for a controller applies to that controller's runs only;"
                            " --set wins)")
            g = sp.add_mutually_exclusive_group()
            g.add_argument("--progress", action="store_true", default=None,
                           help="always show a progress bar")
            g.add_argument("--no-progress", dest="progress", action="store_false",
                           help="never show a progress bar (default: on long runs in a terminal)")

    sp = sub.add_parser("run", help="run one scenario with one controller",
                        description="Run one scenario and print its tracking metrics.")
    sp.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    sp.add_argument("--controller", choices=CONTROLLER_CHOICES,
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
    sp.add_argument("--label", action="append", metavar="TEXT", help="legend label of each"
                    " result, in order (repeat once per file; default: the controller, or the"
                    " file name where two would look alike)")
    sp.add_argument("--scenario", metavar="SCENARIO", help="mark the timed events of this"
                    " scenario (file or shipped name) in the figures")
    sp.add_argument("--units-from", action="append", metavar="FMU", help="units of the columns"
                    " of a plain result (an fmpy CSV without .meta.json) from this FMU's"
                    " modelDescription: an .fmu path or a name in the FMU directory (repeatable)")
    sp.add_argument("--fmu-dir", metavar="DIR", help="with --scenario or --units-from: directory"
                    " of the FMUs")
    sp.set_defaults(func=cmd_plot)

    sp = sub.add_parser("cases", help="both paper case studies, all controllers, all outputs",
                        description="Run the paper's case studies with all three controllers;"
                        " print the tables, write CSVs and figures under OUT_DIR/<scenario>/ and"
                        " the tables to OUT_DIR/summary.md.")
    sp.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                    help=f"scenarios to run instead of {', '.join(PAPER_CASES)}")
    sp.add_argument("--out-dir", metavar="DIR",
                    help="output directory (default <repo>/results in a checkout, else"
                    " ./results)")
    sp.add_argument("--json", action="store_true", help="print the tables as JSON")
    sp.add_argument("--figures-dir", metavar="DIR", help="also write the figures the README"
                    " shows (case1_tracking.png, ...) into DIR, e.g. docs/figures (make cases"
                    " does)")
    sp.add_argument("--every", type=_positive_int, default=10, metavar="N",
                    help="store every N-th communication point in the CSVs (default 10; the"
                    " metrics and figures always use every point)")
    common(sp)
    sp.set_defaults(func=cmd_cases)

    sp = sub.add_parser("sweep", help="Monte Carlo robustness sweep of a scenario's [sweep] table",
                        description="Draw the plant parameter samples of the scenario's [sweep]"
                        " table (seeded), run each with every controller, in parallel on local"
                        " processes or a Dask cluster; print M_e and sigma_e percentiles per"
                        " controller and the throughput, write samples.csv and boxplot.png."
                        " Exit code 1 if any run failed (the others are still reported).")
    sp.add_argument("scenario", help="scenario TOML file with a [sweep] table, or the name of a"
                    " shipped one (sweep_case1, sweep_case2)")
    sp.add_argument("--samples", type=int, metavar="N", help="number of samples (default: the"
                    " file's)")
    sp.add_argument("--seed", type=int, help="random seed (default: the file's)")
    sp.add_argument("--controllers", metavar="LIST", help="comma-separated, e.g. deso,pid"
                    " (default: the file's)")
    sp.add_argument("--workers", type=int, metavar="W", help="local worker processes (default:"
                    " one per core; 0 = in this process)")
    sp.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster whose"
                    " scheduler is at ADDRESS (e.g. tcp://10.0.0.5:8786) instead")
    sp.add_argument("--out-dir", metavar="DIR", help="where to write samples.csv and"
                    " boxplot.png (default <repo>/results/sweep/<scenario>)")
    sp.add_argument("--no-plot", action="store_true", help="do not write the box plot")
    sp.add_argument("--resume", action="store_true", help="continue an interrupted sweep:"
                    " keep the runs already in OUT_DIR/samples.csv (same scenario, samples,"
                    " seed) and run only the missing ones")
    sp.add_argument("--json", action="store_true", help="print the summary as JSON")
    common(sp)
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("bode", help="closed-loop frequency response from a chirp scenario",
                        description="Run a scenario whose reference sweeps frequencies (a chirp,"
                        " e.g. sine_sweep) and estimate the closed loop T = y/r and the"
                        " sensitivity S = e/r with Welch's method (scipy.signal csd/welch,"
                        " coherence shown); write the Bode plot, print the bandwidth and the"
                        " margins of L = T/S. See docs/metrics.md.")
    sp.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    sp.add_argument("--controller", choices=("deso", "seso", "pid", "1", "2", "3"))
    sp.add_argument("--out-dir", default="results/bode", metavar="DIR",
                    help="where to write the PNG (default results/bode)")
    sp.add_argument("--json", action="store_true", help="print the figures as JSON")
    common(sp)
    sp.set_defaults(func=cmd_bode)

    from ..study.fair import add_fair_arguments, add_tune_arguments
    sp = sub.add_parser("tune", help="tune a controller's gains (CMA-ES, robust over plant"
                        " samples)", description="Tune the controller's parameters on the"
                        " scenario with CMA-ES, over the nominal plant or N samples of its"
                        " [sweep] table; runs that fail, saturate the command too long or whose"
                        " observer chatters are rejected (penalized). Writes the overlay"
                        " (--params-file for run, compare, cases, sweep), a convergence plot and"
                        " the default-against-tuned table on held-out scenarios. Ctrl-C writes"
                        " the best so far (exit code 130). See docs/tuning.md.")
    add_tune_arguments(sp)
    common(sp)
    sp.set_defaults(func=cmd_tune)

    sp = sub.add_parser("fair", help="tune all three controllers equally and compare them",
                        description="Tune VF-PID, SESO-OFRBC and DESO-OFRBC with the same"
                        " objective, budget and plant samples on case 1 and on case 2; score"
                        " default and tuned on both cases and a held-out sweep; write the"
                        " table, overlays and figures to results/fair/. See"
                        " docs/fair-comparison.md.")
    add_fair_arguments(sp)
    common(sp)
    sp.set_defaults(func=cmd_fair)

    sp = sub.add_parser("describe", help="print a scenario as loaded",
                        description="Load and check a scenario; print its times, stepping order,"
                        " connections, events, metrics, [sweep] table and every FMU's parameter"
                        " values, each marked --set, scenario or FMU default.")
    sp.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    sp.add_argument("--controller", choices=CONTROLLER_CHOICES)
    sp.add_argument("--set", action="append", metavar="FMU.VAR=VALUE",
                    help="override a parameter, e.g. plant.load_mass=15 (repeatable)")
    common(sp, runs=False)
    sp.set_defaults(func=cmd_describe)

    from ..ci.check import add_parsers as add_ci_parsers
    add_ci_parsers(sub, common, _parse_sets, _scenario_path)

    sp = sub.add_parser("references", help="regenerate (or --check) the stored reference results",
                        description="Run the paper's cases with every controller and write the"
                        " reference CSVs (every 10th point, the signals that matter) and"
                        " manifest.json to tests/references/. Do it on purpose, after reviewing"
                        " a change of the FMUs' numerics. --check compares fresh runs with the"
                        " stored references instead (exit code 1 on a difference).")
    sp.add_argument("--check", action="store_true", help="compare instead of writing")
    sp.add_argument("--out-dir", metavar="DIR", help="directory (default tests/references in a"
                    " checkout, the references installed with the package for --check)")
    sp.add_argument("--json", action="store_true", help="with --check: print JSON")
    common(sp, runs=False)
    sp.set_defaults(func=cmd_references)

    sp = sub.add_parser("export", help="write a scenario's system as OSP or SSP structure",
                        description="Write the scenario's FMUs, parameter values and connections"
                        " as an OSP system structure (folder with OspSystemStructure.xml, the"
                        " FMUs and events.json for timed events), an SSP 1.0 archive (.ssp with"
                        " SystemStructure.ssd and resources/*.fmu) or an SSD folder.")
    sp.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    sp.add_argument("--format", choices=("osp", "ssp", "ssd"), default="osp")
    sp.add_argument("--out", metavar="PATH", help="folder (osp, ssd) or .ssp file (default:"
                    " <scenario>_osp, <scenario>.ssp, <scenario>_ssd)")
    sp.add_argument("--controller", choices=CONTROLLER_CHOICES)
    sp.add_argument("--set", action="append", metavar="FMU.VAR=VALUE",
                    help="override a parameter, e.g. plant.load_mass=15 (repeatable)")
    sp.add_argument("--no-copy", action="store_true", help="osp: refer to the FMUs where they"
                    " are (file URIs) instead of copying them beside the XML")
    common(sp, runs=False)
    sp.set_defaults(func=cmd_export)

    sp = sub.add_parser("libcosim", help="run a scenario in OSP libcosim",
                        description="Export the scenario (OSP or SSP) and run it in OSP libcosim"
                        " (libcosimpy): fixed step, Jacobi coupling. --compare-master also runs"
                        " the master with coupling = jacobi and exits 1 if a signal differs by"
                        " more than --rtol of its largest magnitude.")
    sp.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    sp.add_argument("--controller", choices=CONTROLLER_CHOICES)
    sp.add_argument("--set", action="append", metavar="FMU.VAR=VALUE",
                    help="override a parameter, e.g. plant.load_mass=15 (repeatable)")
    sp.add_argument("--via", choices=("osp", "ssp"), default="osp",
                    help="structure libcosim loads (default osp)")
    sp.add_argument("--out", metavar="CSV", help="write the libcosim result as CSV")
    sp.add_argument("--keep", metavar="DIR", help="keep the exported files in DIR")
    sp.add_argument("--compare-master", action="store_true",
                    help="compare with the master's Jacobi run of the same scenario")
    sp.add_argument("--rtol", type=float, default=1e-9, help="with --compare-master: largest"
                    " accepted difference (default 1e-9)")
    sp.add_argument("--json", action="store_true", help="print the report as JSON")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--progress", action="store_true", default=None)
    g.add_argument("--no-progress", dest="progress", action="store_false")
    common(sp, runs=False)
    sp.set_defaults(func=cmd_libcosim)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with terminate_as_interrupt(), contextlib.ExitStack() as locks:
            args.output_locks = locks
            return args.func(args)
    except DescriptionError as exc:
        print(f"vsphs: scenario error: {exc}", file=sys.stderr)
        return 2
    except StudyError as exc:
        print(f"vsphs: {exc}", file=sys.stderr)
        return 2
    except UsageError as exc:
        print(f"vsphs: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"vsphs: simulation failed: {exc}", file=sys.stderr)
        return 1
    except Terminated:
        print("vsphs: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("vsphs: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return _stdout_closed()
    except OSError as exc:
        print(f"vsphs: {exc}", file=sys.stderr)
        return 1


def _stdout_closed() -> int:
    """The reader of stdout went away (``vsphs ... --json | head``): no traceback, and no second
    error when Python flushes stdout at exit."""
    import os
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return 1


def entry() -> None:
    """The `vsphs` console script."""
    try:
        code = main()
        sys.stdout.flush()
    except BrokenPipeError:
        code = _stdout_closed()
    sys.exit(code)
