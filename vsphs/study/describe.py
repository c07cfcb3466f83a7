"""``describe``: a scenario as loaded, readable: times, order, connections, events, metrics,
the [sweep] table, and every FMU's parameters with their values and where each value comes from
(``--set`` on the command line, the scenario file, or the FMU's own default)."""

from __future__ import annotations

from typing import Any

from .scenario import Scenario

__all__ = ["describe_scenario"]


def _fmt(value: Any) -> str:
    """Booleans as in TOML; floats as the shortest text that reads back as the same double
    (0.15, not 0.14999999999999999, and not rounded; 55, not 55.0)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = repr(value)
        return text[:-2] if text.endswith(".0") else text
    return str(value)


def _start(var: Any) -> Any:
    """A variable's start value from modelDescription (text there) as a number."""
    if var.start is None or var.type not in ("Real", "Float64", "Float32"):
        return var.start
    try:
        return float(var.start)
    except ValueError:
        return var.start


def describe_scenario(sc: Scenario, file_only: Scenario | None = None,
                      overrides: dict[str, Any] | None = None) -> str:
    """The listing. ``file_only`` is the same scenario loaded without the ``--set`` values
    (``overrides``), so that each value's source can be told."""
    overrides = overrides or {}
    lines = [f"{sc.name}: {sc.description}" if sc.description else sc.name,
             f"  file      {sc.path}",
             f"  time      {sc.start_time:g} .. {sc.stop_time:g} s, macro step h = {sc.step:g} s"
             f" ({sc.n_steps} steps), {sc.coupling} coupling",
             f"  order     {' -> '.join(sc.order)}"
             f" ({'given in the file' if sc.order_explicit else 'implied by the connections'})"]
    lines += [f"            {note}" for note in sc.order_notes]
    lines.append("  connections")
    lines += [f"    {c.src} -> {c.dst}" for c in sc.connections] or ["    (none)"]
    lines.append("  events")
    lines += [f"    at t = {e.time:g} s: {e.variable} = {_fmt(e.value)}" for e in sc.events] \
        or ["    (none)"]
    lines.append("  inputs")
    for sig in sc.signals:
        parts = []
        for src in sig.sources:
            kind = type(src).__name__.lower()
            what = f"{kind} {src.origin} ({src.interpolation})" if kind == "table" else kind
            parts.append(f"{_fmt(src.offset)} + {_fmt(src.gain)} * {what}")
        lines.append(f"    {sig.variable} = {' + '.join(parts)}")
    if not sc.signals:
        lines.append("    (none)")
    m = sc.metrics
    lines.append("  metrics")
    if m.error:
        lines.append(f"    e = {m.error[0]} - {m.error[1]} [deg], window {m.window[0]:g} .."
                     f" {m.window[1]:g} s")
    else:
        lines.append("    (no tracking error defined)")
    if m.energy:
        lines.append(f"    energy: {m.energy}")
    if m.paper_case:
        lines.append(f"    compared with the paper's rig figures of case {m.paper_case}")
    lines.append(f"  records {len(sc.record)} variables")
    if sc.sweep is not None:
        sw = sc.sweep
        lines.append(f"  sweep     {sw.samples} samples, seed {sw.seed}, controllers"
                     f" {', '.join(sw.controllers)}")
        for p in sw.parameters:
            lines.append(f"    {p.name}: {p.kind}({_fmt(p.a)}, {_fmt(p.b)})")
    for name, spec in sc.fmus.items():
        file_values = file_only.fmus[name].parameters if file_only is not None else spec.parameters
        lines.append(f"  {name}: {spec.path} ({spec.model_identifier}, GUID {spec.model.guid})")
        rows = []
        for var in spec.model.modelVariables:
            if var.causality not in ("parameter", "input") or var.type not in (
                    "Real", "Integer", "Boolean", "Enumeration"):
                continue
            q = f"{name}.{var.name}"
            if q in overrides:
                value, source = spec.parameters.get(var.name), "--set"
            elif var.name in file_values:
                value, source = file_values[var.name], "scenario"
            elif var.causality == "parameter" or var.start is not None:
                value, source = _start(var), "FMU default"
            else:
                continue
            unit = var.unit or ""
            rows.append((var.name, _fmt(value) if not isinstance(value, str) else value, unit,
                         source, var.causality))
        if rows:
            w0 = max(len(r[0]) for r in rows)
            w1 = max(len(r[1]) for r in rows)
            w2 = max(len(r[2]) for r in rows)
            for vname, value, unit, source, causality in rows:
                kind = " (input)" if causality == "input" else ""
                lines.append(f"    {vname:<{w0}} = {value:<{w1}} {unit:<{w2}}  {source}{kind}")
    return "\n".join(lines)
