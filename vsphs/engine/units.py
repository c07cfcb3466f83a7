"""Values with units: ``"20 deg"``, ``"160 bar"``, ``"1500 rpm"``, ``"2.6 L/min/MPa"``.

A Real variable's unit is the FMU's own: its ``unit`` (or its declared type's) and the
UnitDefinitions of modelDescription.xml, where each unit has its SI base-unit exponents (kg, m,
s, A, K, mol, cd, rad) with ``factor`` and ``offset`` (SI value = factor*value + offset) and its
DisplayUnits (display value = factor*value + offset). A text whose unit is the variable's unit
or one of its display units is converted by those definitions alone; any other unit is read by
pint, reduced to SI base units and accepted when its exponents equal the variable unit's. A bare
number is taken as it stands, in the variable's unit (SI in the FMUs here).
"""

from __future__ import annotations

import math
import re
from functools import lru_cache
from typing import Any, Sequence

__all__ = ["UnitError", "parse_quantity", "variable_unit"]

#: pint's base units, in the order of FMI's BaseUnit exponents
_BASE = ("kilogram", "meter", "second", "ampere", "kelvin", "mole", "candela", "radian")
_FMI_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


class UnitError(ValueError):
    """A value whose unit is unknown or of the wrong dimension for its variable."""


def variable_unit(var: Any, unit_definitions: Sequence[Any]) -> tuple[str | None, Any]:
    """(unit name, fmpy Unit definition or None) of a variable (its own unit, else its
    declared type's)."""
    name = getattr(var, "unit", None)
    if name is None and getattr(var, "declaredType", None) is not None:
        name = getattr(var.declaredType, "unit", None)
    if name is None:
        return None, None
    return name, next((u for u in unit_definitions if u.name == name), None)


def _exponents(base: Any) -> tuple[int, ...]:
    return tuple(int(getattr(base, k, 0) or 0) for k in _FMI_BASE)


def _show_dimension(exps: Sequence[float]) -> str:
    parts = [f"{n}^{e:g}" if e != 1 else n for n, e in zip(_FMI_BASE, exps) if e]
    return "*".join(parts) or "1"


@lru_cache(maxsize=1)
def _registry() -> Any:
    import pint
    return pint.UnitRegistry()


def _by_pint(number: float, unit_text: str) -> tuple[float, tuple[float, ...]]:
    """(SI value, base-unit exponents) of ``number unit_text`` read by pint."""
    ureg = _registry()
    try:
        expr = ureg.parse_expression(unit_text)
    except Exception as exc:   # pint raises several types for a text it cannot read
        raise UnitError(f"{unit_text!r} is not a unit pint knows ({type(exc).__name__}:"
                        f" {exc})") from None
    if not hasattr(expr, "to_base_units"):     # the text was a bare number
        raise UnitError(f"{unit_text!r} is not a unit")
    base = (number * expr).to_base_units()
    units = dict(base.unit_items())
    other = sorted(set(units) - set(_BASE))
    if other:
        raise UnitError(f"{unit_text!r} reduces to {', '.join(other)}, which FMI units do not"
                        " have")
    return float(base.magnitude), tuple(float(units.get(b, 0)) for b in _BASE)


def parse_quantity(text: str, var: Any, unit_definitions: Sequence[Any]) -> float:
    """The value of ``text`` ("<number> <unit>") in ``var``'s unit. Raises UnitError saying
    what was wrong and what was expected."""
    m = _NUMBER.match(text)
    if m is None:
        raise UnitError(f"expected a number ({var.type}) or \"<number> <unit>\" (e.g."
                        f" \"20 deg\"), got {text!r}")
    number, unit_text = float(m.group(1)), m.group(2)
    name, unit = variable_unit(var, unit_definitions)
    if not unit_text or unit_text == name:
        return number
    if name is None:
        raise UnitError(f"{text!r}: {var.name} declares no unit; give a bare number")
    if unit is not None:
        for du in getattr(unit, "displayUnits", None) or ():
            if du.name == unit_text:
                return (number - float(du.offset or 0.0)) / float(du.factor or 1.0)
    if unit is None or getattr(unit, "baseUnit", None) is None:
        raise UnitError(f"{text!r}: the FMU defines no base units for {name!r}; give the value"
                        f" in {name} as a bare number")
    si, exps = _by_pint(number, unit_text)
    want = _exponents(unit.baseUnit)
    if any(not math.isclose(a, b) for a, b in zip(exps, want)):
        raise UnitError(f"{text!r} has dimension {_show_dimension(exps)}; {var.name} is in"
                        f" {name} ({_show_dimension(want)})")
    factor = float(unit.baseUnit.factor or 1.0)
    offset = float(unit.baseUnit.offset or 0.0)
    return (si - offset) / factor
