"""The Gauss-Seidel stepping order implied by the connections.

An output of variability ``discrete`` (or ``fixed``/``tunable``/``constant``) is a
sampled-and-held value valid over the coming step, so its consumer steps after its producer; a
``continuous`` output's post-step value belongs to the end of the step, so its consumer steps
before its producer (it must read the value at the start of the step). A cycle is an error; an
explicit order overrides the constraints, and the ones it breaks are reported.

The times of every FMU are on libcosim's integer-nanosecond grid (see
:func:`vsphs.engine.execution.communication_points`), so that order and grid together say what
each FMU sees at each communication point.
"""

from __future__ import annotations

from typing import Mapping, Sequence

__all__ = ["order_constraints", "implied_order", "broken_constraints"]


def order_constraints(variability: Mapping[str, str], connections: Sequence[tuple[str, str]]
                      ) -> list[tuple[str, str, str]]:
    """(first, then, reason) pairs: ``variability`` maps each connected output
    ("fmu.variable") to its variability, ``connections`` are (output, input) pairs."""
    out = []
    for src, dst in connections:
        src_fmu, dst_fmu = src.split(".", 1)[0], dst.split(".", 1)[0]
        var = variability[src]
        if var == "continuous":
            out.append((dst_fmu, src_fmu, f"{src} is continuous: {dst_fmu} reads it at"
                        f" the start of the step, before {src_fmu} steps"))
        else:
            out.append((src_fmu, dst_fmu, f"{src} is {var}: held over the"
                        f" step, {dst_fmu} steps after {src_fmu}"))
    return out


def implied_order(names: Sequence[str], constraints: Sequence[tuple[str, str, str]]) -> list[str]:
    """Topological order; ties broken by the order of ``names``. ValueError on a cycle."""
    names = list(names)
    after: dict[str, set[str]] = {n: set() for n in names}
    indegree = {n: 0 for n in names}
    for first, then, _ in constraints:
        if then not in after[first]:
            after[first].add(then)
            indegree[then] += 1
    order: list[str] = []
    ready = [n for n in names if indegree[n] == 0]
    while ready:
        n = ready.pop(0)
        order.append(n)
        for m in names:
            if m in after[n]:
                indegree[m] -= 1
                if indegree[m] == 0:
                    ready.append(m)
        ready.sort(key=names.index)
    if len(order) < len(names):
        stuck = [n for n in names if n not in order]
        reasons = [reason for first, then, reason in constraints
                   if first in stuck and then in stuck]
        raise ValueError(f"the connections imply a cycle among {', '.join(stuck)}: "
                         + "; ".join(reasons))
    return order


def broken_constraints(order: Sequence[str], constraints: Sequence[tuple[str, str, str]]
                       ) -> list[str]:
    """The reasons of the constraints an explicit ``order`` breaks."""
    pos = {n: i for i, n in enumerate(order)}
    return [f"order overrides: {reason}" for first, then, reason in constraints
            if pos[first] > pos[then]]
