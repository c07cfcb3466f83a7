"""Comparison tables like the paper's Tables 2 and 3: simulated M_e and sigma_e per controller
beside the rig figures (docs/metrics.md); as text, markdown or JSON."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

from .metrics import Metrics, metrics_of
from ..engine.results import Result
from .paper import CONTROLLERS, PAPER_RIG, controller_name

__all__ = ["Comparison", "Row", "compare_results", "format_text",
           "format_markdown", "to_json"]

_ROW_ORDER = ("pid", "seso", "deso")   # the paper's table order


@dataclass
class Row:
    controller: str
    metrics: Metrics
    paper: tuple[float, float] | None
    wall_time: float
    error: str | None = None

    @property
    def name(self) -> str:
        return CONTROLLERS[self.controller][1] if self.controller in CONTROLLERS \
            else self.controller


@dataclass
class Comparison:
    scenario: str
    description: str
    paper_case: int | None
    window: tuple[float, float]
    coupling: str
    step: float
    rows: list[Row] = field(default_factory=list)

    def best(self, key: str) -> str | None:
        rows = [r for r in self.rows if r.metrics.completed]
        if not rows:
            return None
        return min(rows, key=lambda r: getattr(r.metrics, key)).controller

    def paper_best(self, index: int) -> str | None:
        if self.paper_case is None:
            return None
        fig = PAPER_RIG[self.paper_case]
        return min(fig, key=lambda c: fig[c][index])


def compare_results(results: Sequence[Result]) -> Comparison:
    """Metrics of each result (one per controller, same scenario) beside the paper's."""
    if not results:
        raise ValueError("no results to compare")
    first = results[0]
    cmp = Comparison(scenario=first.scenario, description=first.description,
                     paper_case=first.paper_case,
                     window=tuple(first.metric_window or (first.start_time, first.stop_time)),
                     coupling=first.coupling, step=first.step)
    rows = []
    for res in results:
        ctrl = res.controller or "?"
        paper = PAPER_RIG.get(cmp.paper_case or 0, {}).get(ctrl)
        rows.append(Row(ctrl, metrics_of(res), paper, res.wall_time, res.error))
    rank = {c: i for i, c in enumerate(_ROW_ORDER)}
    rows.sort(key=lambda r: rank.get(r.controller, len(rank)))
    cmp.rows = rows
    return cmp


def _f(x: float | None, fmt: str = ".4f") -> str:
    return "-" if x is None else format(x, fmt)


def _header(cmp: Comparison) -> list[str]:
    lines = [f"Scenario {cmp.scenario}: {cmp.description}".rstrip(": "),
             f"window {cmp.window[0]:g}-{cmp.window[1]:g} s, step {cmp.step:g} s,"
             f" {cmp.coupling} coupling; errors e = x1d - phi in degrees"]
    return lines


def _table(cmp: Comparison) -> tuple[list[str], list[list[str]]]:
    head = ["controller", "M_e sim", "M_e rig", "sigma_e sim", "sigma_e rig", "mu_e sim",
            "energy [J]", "wall [s]"]
    body = []
    for r in cmp.rows:
        m = r.metrics
        name = r.name + ("" if m.completed else " (failed)")
        body.append([name, _f(m.M_e), _f(r.paper[0] if r.paper else None), _f(m.sigma_e),
                     _f(r.paper[1] if r.paper else None), _f(m.mu_e),
                     _f(m.energy, ".1f"), _f(r.wall_time, ".2f")])
    return head, body


def _ranking(cmp: Comparison) -> list[str]:
    lines = []
    for key, idx, label in (("M_e", 0, "M_e"), ("sigma_e", 1, "sigma_e")):
        sim = cmp.best(key)
        line = f"lowest {label}: simulation {controller_name(_mode(sim), True) if sim else '-'}"
        if cmp.paper_case is not None:
            rig = cmp.paper_best(idx)
            line += f", rig {controller_name(_mode(rig), True)}"
        lines.append(line)
    return lines


def _mode(short: str | None) -> int:
    return CONTROLLERS[short][0] if short in CONTROLLERS else -1


def format_text(cmp: Comparison) -> str:
    head, body = _table(cmp)
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    fmt = lambda cells: "  ".join(c.ljust(w) if i == 0 else c.rjust(w)  # noqa: E731
                                  for i, (c, w) in enumerate(zip(cells, widths)))
    lines = _header(cmp) + [fmt(head), fmt(["-" * w for w in widths])]
    lines += [fmt(b) for b in body]
    lines += _ranking(cmp)
    for r in cmp.rows:
        if r.error:
            lines.append(f"{r.name}: {r.error}")
    return "\n".join(lines)


def format_markdown(cmp: Comparison) -> str:
    head, body = _table(cmp)
    lines = [f"## {cmp.scenario}", "", cmp.description, "",
             f"Window {cmp.window[0]:g}-{cmp.window[1]:g} s, step {cmp.step:g} s, {cmp.coupling}"
             " coupling; e = x1d - phi in degrees. \"rig\" = the paper's measurements"
             " (docs/metrics.md).", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(b) + " |" for b in body]
    lines += [""] + [f"- {x}" for x in _ranking(cmp)]
    for r in cmp.rows:
        if r.error:
            lines.append(f"- {r.name}: {r.error}")
    return "\n".join(lines) + "\n"


def to_json(cmp: Comparison) -> dict[str, Any]:
    return {
        "scenario": cmp.scenario, "description": cmp.description,
        "paper_case": cmp.paper_case, "window": list(cmp.window), "coupling": cmp.coupling,
        "step": cmp.step,
        "rows": [{"controller": r.controller, "name": r.name, **r.metrics.as_dict(),
                  "window": list(r.metrics.window),
                  "paper_M_e": r.paper[0] if r.paper else None,
                  "paper_sigma_e": r.paper[1] if r.paper else None,
                  "wall_time": r.wall_time, "error": r.error} for r in cmp.rows],
        "best_M_e": cmp.best("M_e"), "best_sigma_e": cmp.best("sigma_e"),
        "paper_best_M_e": cmp.paper_best(0), "paper_best_sigma_e": cmp.paper_best(1),
    }


# ---------------------------------------------------------------------------------------------
# prose of the command line (one run, the cases summary, FMU messages)

CASES_HEADER = ["# Simulated tracking errors beside the paper's rig figures", "",
                "Generated by `python -m vsphs cases`. Table 1 parameters as printed"
                " (D_P = 0.1544e-7 m^3/rad, docs/model.md, assumptions) unless a scenario says otherwise.",
                ""]


def run_summary(res: Result, metrics: Metrics | None, csv: str | None = None) -> str:
    """What `vsphs run` prints: the run, its metrics where they apply, the file written."""
    ctrl = controller_name(_mode(res.controller), True) if res.controller else "-"
    steps = len(res.data) - 1
    lines = [f"{res.scenario} [{ctrl}, {res.coupling}, h = {res.step:g} s]:"
             f" {steps if res.record_every == 1 else 'recorded ' + str(len(res.data))}"
             f"{' steps' if res.record_every == 1 else ' points'} in {res.wall_time:.2f} s"]
    if not res.completed:
        lines.append(f"  INCOMPLETE ({res.status}): {res.error}")
    if metrics is not None:
        m = metrics
        lines.append(f"  window {m.window[0]:g}-{m.window[1]:g} s: M_e = {m.M_e:.4f} deg,"
                     f" mu_e = {m.mu_e:.4f} deg, sigma_e = {m.sigma_e:.4f} deg"
                     + (f", pump energy = {m.energy:.1f} J" if m.energy is not None else ""))
    else:
        lines.append("  no tracking metrics: the scenario's [metrics] error signals are not"
                     f" recorded ({len(res.columns) - 1} signals recorded)")
    if csv:
        lines.append(f"  wrote {csv}")
    return "\n".join(lines)


def run_json(res: Result, metrics: Metrics | None, csv: str | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"scenario": res.scenario, "controller": res.controller,
                           "coupling": res.coupling, "step": res.step,
                           "steps": round((res.stop_time - res.start_time) / res.step)
                           if res.step else len(res.data) - 1,
                           "rows": len(res.data), "wall_time": res.wall_time, "csv": csv,
                           "completed": res.completed, "status": res.status,
                           "messages": res.messages, "warnings": res.warnings}
    if not res.completed:
        out["error"] = res.error
        out["stopped_at"] = res.stopped_at
    if metrics is not None:
        out.update(metrics.as_dict())
    else:
        out["metrics"] = None
    from .response import hydraulic_figures
    out.update(hydraulic_figures(res))
    return out


def format_messages(messages: Sequence[dict[str, Any]]) -> list[str]:
    """One line per FMU message kind: "[plant] warning (x123): first message"."""
    lines = []
    for m in messages:
        count = f" (x{m['count']})" if m["count"] > 1 else ""
        lines.append(f"[{m['fmu']}] {m['status']}{count}: {m['message']}")
    return lines
