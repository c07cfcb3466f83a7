"""The CI commands of the CLI: ``baseline`` (reference results of any scenario) and ``check``
(a result against a reference file or a baseline folder, with name mapping, the differing
parameters first, and JUnit XML). See docs/ci.md."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Callable

from ..engine.errors import UsageError
from ..engine.lock import OutputLock

__all__ = ["add_parsers"]


def _list(text: str | None, what: str) -> list[str] | None:
    if text is None:
        return None
    items = [x.strip() for x in text.split(",")]
    if not all(items):
        raise UsageError(f"{what} {text!r}: expected a comma-separated list without empty items")
    if len(set(items)) != len(items):
        dup = next(x for x in items if items.count(x) > 1)
        raise UsageError(f"{what} {text!r}: {dup!r} is listed twice")
    return items


def cmd_baseline(args: argparse.Namespace, parse_sets: Callable[[Any], dict],
                 scenario_path: Callable[[str], Path]) -> int:
    from .baseline import write_baseline
    from ..study.paper import parse_controller_list
    controllers = None
    if args.controllers is not None:
        try:
            controllers = parse_controller_list(args.controllers)
        except ValueError as exc:
            raise UsageError(str(exc)) from None

    def say(what: str) -> None:
        print(f"  running {what}", file=sys.stderr)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create the folder: {exc.strerror or exc}") from None
    with OutputLock(out, folder=True, what="--out", error=UsageError):
        runs = write_baseline(scenario_path(args.scenario), out, controllers=controllers,
                              parameters=parse_sets(args.set), fmu_dir=args.fmu_dir,
                              coupling=args.coupling, every=args.every, progress=say)
    for r in runs:
        print(f"wrote {r.path} ({len(r.result.data)} rows)")
    print(f"wrote {Path(args.out) / 'manifest.json'}")
    return 0


def _parse_map(items: list[str] | None) -> dict[str, str]:
    out = {}
    for item in items or ():
        if "=" not in item or not all(p.strip() for p in item.split("=", 1)):
            raise UsageError(f"--map {item!r}: expected RESULT_COLUMN=REFERENCE_COLUMN,"
                             " e.g. angle=plant.angle")
        a, b = (p.strip() for p in item.split("=", 1))
        out[a] = b
    return out


def cmd_check(args: argparse.Namespace) -> int:
    from .baseline import reference_for
    from ..study.compare import (compare_arrays, format_comparison, format_parameter_differences,
                          junit_xml, parameter_differences, parse_tolerance, rename_columns)
    from .references import REFERENCE_DIR, reference_path
    from ..engine.results import read_result
    result = read_result(args.result)
    ref_arg = Path(args.reference) if args.reference else None
    if ref_arg is not None and ref_arg.is_dir():
        ref_path = reference_for(ref_arg, result)
    elif ref_arg is not None:
        ref_path = ref_arg
    else:
        if not result.controller:
            raise UsageError(f"{args.result}: no controller in its .meta.json; give REFERENCE"
                             " (a CSV or a folder written by `vsphs baseline`)")
        ref_path = reference_path(result.scenario, result.controller)
        if not ref_path.is_file():
            raise UsageError(f"no shipped reference for {result.scenario}/{result.controller}"
                             f" in {REFERENCE_DIR}; give REFERENCE (a CSV or a folder written"
                             " by `vsphs baseline`)")
        if result.coupling != "gauss-seidel":
            print(f"note: {args.result} is a {result.coupling} run; the shipped references are"
                  " Gauss-Seidel runs", file=sys.stderr)
    reference = read_result(ref_path)
    ref_names = [n for n in reference.data.dtype.names if n != "time"]
    try:
        data = rename_columns(result.data, prefix=args.prefix or "",
                              mapping=_parse_map(args.map), wanted=ref_names)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    signals = _list(args.signals, "--signals")
    for s in signals or ():
        if s not in ref_names:
            raise UsageError(f"--signals: {s!r} is not a signal of the reference {ref_path}"
                             f" (it has {', '.join(ref_names[:8])}"
                             f"{', ...' if len(ref_names) > 8 else ''})")
    compared = signals if signals is not None else ref_names
    tolerances = {}
    for item in args.tol or ():
        try:
            name, tol = parse_tolerance(item)
        except ValueError as exc:
            raise UsageError(f"--tol {exc}") from None
        if name not in compared:
            raise UsageError(f"--tol {item!r}: {name!r} is not a compared signal"
                             f" ({', '.join(compared[:8])}{', ...' if len(compared) > 8 else ''})")
        tolerances[name] = tol
    cmp = compare_arrays(data, reference.data, tolerances, signals)
    cmp.result_name, cmp.reference_name = str(args.result), str(ref_path)
    pdiffs = parameter_differences(result.parameters, reference.parameters) \
        if result.parameters and reference.parameters else []
    if args.junit:
        try:
            Path(args.junit).parent.mkdir(parents=True, exist_ok=True)
            Path(args.junit).write_text(junit_xml(cmp, pdiffs), encoding="utf-8")
        except OSError as exc:
            raise UsageError(f"--junit {args.junit}: {exc.strerror or exc}") from None
    if args.json:
        out = cmp.as_dict()
        out["parameter_differences"] = [{"parameter": n, "result": a, "reference": b}
                                        for n, a, b in pdiffs]
        print(json.dumps(out, indent=2))
    else:
        for line in format_parameter_differences(pdiffs):
            print(line)
        print(format_comparison(cmp, verbose=args.verbose))
    return 0 if cmp.ok else 1


def add_parsers(sub: Any, common: Callable[..., None], parse_sets: Callable[[Any], dict],
                scenario_path: Callable[[str], Path]) -> None:
    """Add ``baseline`` and ``check`` to the CLI's subparsers."""
    sp = sub.add_parser("baseline", help="write reference results of any scenario for CI",
                        description="Run a scenario (once per controller with --controllers)"
                        " and write each result (CSV + .meta.json) and manifest.json into"
                        " --out, for `check RESULT DIR` later (docs/ci.md).")
    sp.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    sp.add_argument("--controllers", metavar="LIST", help="comma-separated, e.g. deso,pid"
                    " (default: the scenario as it is, one run)")
    sp.add_argument("--out", required=True, metavar="DIR", help="folder to write")
    sp.add_argument("--every", type=int, default=1, metavar="N",
                    help="keep every N-th communication point (default 1: all)")
    common(sp)
    sp.set_defaults(func=lambda a: cmd_baseline(a, parse_sets, scenario_path))

    sp = sub.add_parser("check", help="compare a result CSV with a reference, per signal",
                        description="Compare a result with a reference result signal by signal"
                        " (|diff| <= atol + rtol*|ref|, the tolerances of vsphs/study/compare.py);"
                        " list the parameters that differ first, then the signals that differ,"
                        " where and by how much. Exit code 0 if every signal is within"
                        " tolerance, 1 if one differs, 2 on bad input.")
    sp.add_argument("result", metavar="RESULT_CSV")
    sp.add_argument("reference", metavar="REFERENCE", nargs="?",
                    help="a reference CSV, or a folder written by `vsphs baseline` (the run"
                    " with RESULT's controller is taken); default: the shipped reference"
                    " tests/references/<scenario>/<controller>.csv named by RESULT's .meta.json")
    sp.add_argument("--tol", action="append", metavar="SIGNAL=ATOL[,RTOL]",
                    help="override a signal's tolerance, e.g. plant.p1=5,1e-5 (repeatable)")
    sp.add_argument("--signals", metavar="LIST", help="comma-separated signals to compare"
                    " (default: every signal of the reference)")
    sp.add_argument("--prefix", metavar="P", help="prefix the result's column names with P"
                    " where that gives a reference signal, e.g. --prefix plant. for a plain"
                    " fmpy result of the plant FMU")
    sp.add_argument("--map", action="append", metavar="COLUMN=SIGNAL",
                    help="rename a result column, e.g. angle=plant.angle (repeatable)")
    sp.add_argument("--junit", metavar="FILE", help="also write a JUnit XML report (one test"
                    " case per signal)")
    sp.add_argument("--json", action="store_true", help="print the comparison as JSON")
    sp.add_argument("-v", "--verbose", action="store_true", help="list every signal")
    sp.set_defaults(func=cmd_check)
