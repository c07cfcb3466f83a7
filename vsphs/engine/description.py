"""The system description the engine runs: FMUs, their parameter values, connections, stepping
order, timed events, what to record and the macro step. It knows nothing of any study: a
scenario file (vsphs.study.scenario) or a program builds one, checked against each FMU's
modelDescription.xml read by fmpy.

Types. FMI 2.0 (Real, Integer, Enumeration, Boolean) and FMI 3.0 (Float32/64, Int8..UInt64,
Enumeration, Boolean) scalar variables are supported; String, Binary and Clock variables are
not (they cannot be connected, recorded or set here). Values of one *kind* connect: real
(Real, Float32, Float64), integer (Integer, Int*, UInt*, Enumeration) and boolean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from fmpy.model_description import ModelDescription, ScalarVariable

from .errors import DescriptionError

__all__ = ["Connection", "Event", "FmuSpec", "SystemDescription", "Value", "KIND",
           "check_value", "declared_range", "enumeration_items", "is_array", "is_supported", "kind_of",
           "parse_start", "settable_phase"]

Value = bool | int | float

#: variable type -> kind (real, integer, boolean); types not listed are unsupported
KIND: dict[str, str] = {
    "Real": "real", "Float64": "real", "Float32": "real",
    "Integer": "integer", "Enumeration": "integer",
    "Int8": "integer", "UInt8": "integer", "Int16": "integer", "UInt16": "integer",
    "Int32": "integer", "UInt32": "integer", "Int64": "integer", "UInt64": "integer",
    "Boolean": "boolean",
}

_INT_BOUNDS: dict[str, tuple[int, int]] = {
    "Integer": (-2**31, 2**31 - 1), "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
    "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1),
    "UInt16": (0, 2**16 - 1), "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1),
}


def kind_of(var: ScalarVariable) -> str | None:
    return KIND.get(var.type)


def is_array(var: ScalarVariable) -> bool:
    """An FMI 3.0 array variable (with Dimension elements)."""
    return bool(getattr(var, "dimensions", None))


def is_supported(var: ScalarVariable) -> bool:
    """A scalar variable of a type the engine exchanges (arrays are not: one value per
    variable is what it connects, records and sets)."""
    return var.type in KIND and not is_array(var)


@dataclass(frozen=True)
class Connection:
    """Output ``src`` of one FMU feeds input ``dst`` of another (names "fmu.variable")."""

    src: str
    dst: str

    @property
    def src_fmu(self) -> str:
        return self.src.split(".", 1)[0]

    @property
    def dst_fmu(self) -> str:
        return self.dst.split(".", 1)[0]


@dataclass(frozen=True)
class Event:
    """At the first communication point t_k >= time, set ``variable`` ("fmu.variable")."""

    time: float
    variable: str
    value: Value


@dataclass
class FmuSpec:
    """One FMU instance: its file, the values its scenario sets (parameters and input start
    values) and its model description. ``substeps`` > 1 divides each macro step into that many
    equal steps of this FMU (its inputs held over the macro step)."""

    name: str
    path: Path
    parameters: dict[str, Value]
    model: ModelDescription = field(repr=False)
    variables: dict[str, ScalarVariable] = field(repr=False)
    substeps: int = 1

    @property
    def fmi_version(self) -> int:
        return 3 if self.model.fmiVersion.startswith("3") else 2

    @property
    def model_identifier(self) -> str:
        return self.model.coSimulation.modelIdentifier

    def outputs(self, supported_only: bool = True) -> list[str]:
        return [v.name for v in self.model.modelVariables if v.causality == "output"
                and (is_supported(v) or not supported_only)]

    def start_value(self, name: str) -> Value | None:
        """The scenario's value of a parameter/input, else the modelDescription start value."""
        if name in self.parameters:
            return self.parameters[name]
        var = self.variables.get(name)
        if var is None or var.start is None or not is_supported(var):
            return None
        return parse_start(var)


@dataclass
class SystemDescription:
    """What the engine runs (see the module docstring). ``order`` is the Gauss-Seidel order
    (vsphs.engine.ordering), ``record`` the "fmu.variable" columns of the result after time,
    ``record_every`` keeps every n-th communication point (the last one always)."""

    fmus: dict[str, FmuSpec]
    connections: list[Connection]
    order: list[str]
    start_time: float
    stop_time: float
    step: float
    n_steps: int
    coupling: str = "gauss-seidel"
    events: list[Event] = field(default_factory=list)
    record: list[str] = field(default_factory=list)
    record_every: int = 1
    name: str = "system"
    description: str = ""
    path: Path | None = None
    order_explicit: bool = False
    order_notes: list[str] = field(default_factory=list)
    #: unconnected Real inputs that follow a time signal (vsphs.engine.signals.InputSignal)
    signals: list[Any] = field(default_factory=list)

    def __post_init__(self) -> None:
        """Refuse a description whose parts disagree (the derived ones are derived by
        vsphs.engine.systemfile and vsphs.engine.builder; this catches one built by hand)."""
        where = self.path or f"system {self.name!r}"
        span = self.stop_time - self.start_time
        if not (self.step > 0.0 and span > 0.0):
            raise DescriptionError(f"{where}: expected step > 0 and stop_time > start_time, got"
                                   f" step = {self.step!r}, [{self.start_time!r},"
                                   f" {self.stop_time!r}]")
        n = round(span / self.step)
        if self.n_steps != n or abs(n * self.step - span) > 1e-9 * max(self.step, span):
            raise DescriptionError(f"{where}: n_steps = {self.n_steps} does not match"
                                   f" (stop_time - start_time)/step = {span:g}/{self.step:g};"
                                   f" expected a whole number of steps, {n}")
        if sorted(self.order) != sorted(self.fmus):
            raise DescriptionError(f"{where}: order {self.order} must name each FMU instance"
                                   f" ({', '.join(self.fmus)}) exactly once")
        for qualified in (*self.record, *(c.src for c in self.connections),
                          *(c.dst for c in self.connections), *(e.variable for e in self.events)):
            fmu, _, name = qualified.partition(".")
            if fmu not in self.fmus or name not in self.fmus[fmu].variables:
                raise DescriptionError(f"{where}: {qualified!r} names no variable of the"
                                       f" system's FMUs ({', '.join(self.fmus)})")

    def variable(self, qualified: str) -> ScalarVariable:
        fmu, name = qualified.split(".", 1)
        return self.fmus[fmu].variables[name]

    @property
    def recorded_rows(self) -> int:
        """Rows of the result: row 0, every ``record_every``-th point, and the last."""
        n, e = self.n_steps, self.record_every
        return n // e + 1 + (1 if n % e else 0)


# ---------------------------------------------------------------------------------------------
# values


def parse_start(var: ScalarVariable) -> Value:
    kind = kind_of(var)
    if kind == "real":
        return float(var.start)
    if kind == "integer":
        return int(var.start)
    if kind == "boolean":
        return var.start.strip().lower() in ("true", "1")
    raise TypeError(f"unsupported type {var.type}")


def _attr(var: ScalarVariable, name: str) -> str | None:
    own = getattr(var, name, None)
    if own is not None:
        return own
    dt = var.declaredType
    return getattr(dt, name, None) if dt is not None else None


def declared_range(var: ScalarVariable) -> tuple[float | int | None, float | int | None]:
    """(min, max) as declared by the variable or its declared type (None where absent)."""
    conv = float if kind_of(var) == "real" else int
    lo, hi = _attr(var, "min"), _attr(var, "max")
    try:
        return (conv(lo) if lo is not None else None, conv(hi) if hi is not None else None)
    except ValueError:
        return None, None


def enumeration_items(var: ScalarVariable) -> dict[int, str]:
    """value -> name of an enumeration's items (empty for other variables)."""
    dt = var.declaredType
    # an Enumeration variable, or one a reader retyped to Integer (FMI 2.0 reads and writes
    # enumerations with fmi2Get/SetInteger) whose declared type is still the enumeration
    if dt is None or "Enumeration" not in (var.type, dt.type):
        return {}
    return {int(i.value): i.name for i in dt.items}


def _fmt_range(lo: Any, hi: Any) -> str:
    return f"[{'-inf' if lo is None else repr(lo)}, {'inf' if hi is None else repr(hi)}]"


def check_value(var: ScalarVariable, value: Any, unit_definitions: Sequence[Any] = ()) -> Value:
    """Check a value against a variable's type, finiteness, declared min/max and enumeration
    items; return it converted (real -> float). A Real may be given as text with a unit
    ("20 deg", "160 bar"), converted to the variable's unit by ``unit_definitions`` (the FMU's
    modelDescription UnitDefinitions) or pint (vsphs.engine.units). Raises ValueError saying
    what was expected."""
    kind = kind_of(var)
    if kind == "real":
        if isinstance(value, str):
            from .units import parse_quantity
            value = parse_quantity(value, var, unit_definitions)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"expected a number ({var.type}), got {type(value).__name__}"
                             f" {value!r}")
        value = float(value)
        lo, hi = declared_range(var)
        if not math.isfinite(value):
            raise ValueError(f"expected a finite number in {_fmt_range(lo, hi)}, got {value!r}")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise ValueError(f"{value!r} is outside the declared range {_fmt_range(lo, hi)}")
        return value
    if kind == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"expected an integer ({var.type}), got {type(value).__name__}"
                             f" {value!r}")
        items = enumeration_items(var)
        if items:
            if value not in items:
                listed = ", ".join(f"{k} ({n})" for k, n in sorted(items.items()))
                raise ValueError(f"{value} is not an item of {var.declaredType.name}; expected"
                                 f" one of {listed}")
            return value
        lo, hi = declared_range(var)
        tlo, thi = _INT_BOUNDS.get(var.type, (-2**31, 2**31 - 1))
        lo = tlo if lo is None else max(lo, tlo)
        hi = thi if hi is None else min(hi, thi)
        if not lo <= value <= hi:
            raise ValueError(f"{value} is outside the declared range [{lo}, {hi}]")
        return value
    if kind == "boolean":
        if isinstance(value, bool):
            return value
        raise ValueError(f"expected true or false (Boolean), got {type(value).__name__}"
                         f" {value!r}")
    raise ValueError(f"variables of type {var.type} are not supported")


def settable_phase(var: ScalarVariable) -> str | None:
    """When a start value may be set (FMI 2.0 table 'fmi2SetXXX', FMI 3.0 likewise):
    "instantiated" for parameters and other non-constant variables with initial exact/approx,
    "initialization" for inputs, None when it cannot be set at all."""
    if var.variability == "constant":
        return None
    if var.causality == "input":
        return "initialization"
    if var.causality in ("parameter", "structuralParameter"):
        return "instantiated" if var.initial in (None, "exact", "approx") else None
    return None
