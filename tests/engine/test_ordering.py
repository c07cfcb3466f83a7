"""The Gauss-Seidel order implied by the connections (vsphs.engine.ordering): a topological
order whose ties are broken by the order the FMUs are listed in, so that the order printed for
a scenario is the same on every run and every machine."""
from __future__ import annotations

import itertools

import pytest

from vsphs.engine.ordering import broken_constraints, implied_order, order_constraints


def c(first: str, then: str) -> tuple[str, str, str]:
    return (first, then, f"{first} before {then}")


def test_ties_are_broken_by_the_listed_order():
    """a must precede b; c and d are free. When a has stepped, b becomes ready while c and d
    wait: b, listed before them, goes first. Every listing of the four gives the order that
    the rule (the earliest-listed ready FMU next) gives."""
    assert implied_order(["a", "b", "c", "d"], [c("a", "b")]) == ["a", "b", "c", "d"]
    assert implied_order(["c", "a", "d", "b"], [c("a", "b")]) == ["c", "a", "d", "b"]
    assert implied_order(["d", "b", "c", "a"], [c("a", "b")]) == ["d", "c", "a", "b"]
    for names in itertools.permutations("abcd"):
        order = implied_order(names, [c("a", "b"), c("c", "d")])
        done: list[str] = []
        waiting = {"b": "a", "d": "c"}
        while len(done) < 4:  # the rule, stated independently
            ready = [n for n in names if n not in done and (n not in waiting or waiting[n] in done)]
            done.append(ready[0])
        assert order == done, (names, order, done)


def test_the_study_loop_order_follows_the_variabilities():
    """reference -> controller is continuous (the controller reads it at the start of the step,
    before the reference steps); controller -> plant discrete (held: the plant steps after);
    plant -> controller continuous."""
    var = {"ref.angle_ref": "continuous", "ctl.pump_speed_cmd": "discrete",
           "plant.angle_meas": "continuous"}
    conns = [("ref.angle_ref", "ctl.angle_ref"), ("ctl.pump_speed_cmd", "plant.pump_speed_cmd"),
             ("plant.angle_meas", "ctl.angle_meas")]
    cons = order_constraints(var, conns)
    assert implied_order(["plant", "ctl", "ref"], cons) == ["ctl", "plant", "ref"]
    assert implied_order(["ref", "ctl", "plant"], cons) == ["ctl", "ref", "plant"]
    assert implied_order(["ref", "plant", "ctl"], cons) == ["ctl", "ref", "plant"]
    assert broken_constraints(["plant", "ctl", "ref"], cons) == [
        "order overrides: ctl.pump_speed_cmd is discrete: held over the step, plant steps "
        "after ctl",
        "order overrides: plant.angle_meas is continuous: ctl reads it at the start of the "
        "step, before plant steps"]


def test_a_cycle_is_refused_naming_it():
    with pytest.raises(ValueError, match="cycle among a, b"):
        implied_order(["a", "b", "c"], [c("a", "b"), c("b", "a")])
