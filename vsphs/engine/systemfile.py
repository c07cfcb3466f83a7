"""The engine's reader of system files: the generic keys of a TOML scenario file (or the same
structure built in Python by :mod:`vsphs.engine.builder`), checked against each FMU's
modelDescription.xml, into a :class:`~vsphs.engine.description.SystemDescription`.

Generic keys (all times in seconds, all values in the FMUs' units)::

    name = "vdp"                        # required, string
    description = "..."                 # optional, string
    start_time = 0.0                    # optional, default 0
    stop_time = 10.0                    # required, > start_time
    step = 1e-2                         # the macro step h; default: the first FMU's
                                        # DefaultExperiment stepSize (a layer above may add its
                                        # own rule)
    coupling = "gauss-seidel"           # optional, "gauss-seidel" (default) or "jacobi"
    order = ["a", "b"]                  # optional Gauss-Seidel order; default: implied by the
                                        # connections (vsphs.engine.ordering)
    connections = [["a.y", "b.u"]]      # [from output, to input]

    [fmus.NAME]                         # one table per FMU instance
    fmu = "model.fmu"                   # relative to the FMU directory, or absolute
    parameters = { k = 1.0 }            # parameters or input start values, by variable name
    substeps = 1                        # optional: n equal steps of this FMU per macro step

    [[events]]                          # at the first communication point >= time
    time = 5.0
    set = { "a.u" = 1.0 }               # unconnected inputs or tunable parameters only

    [record]                            # optional; default: every output of every FMU
    variables = ["a.y"]
    every = 1                           # keep every n-th communication point (and the last)

Derived, never given: the number of steps ``n_steps`` ((stop_time - start_time)/step, which must
be whole), the stepping order (unless ``order`` is given) and each FMU's variables. Every check
that can be made without running is made here, with a message naming the file (or the system)
and the key; a result that would not fit in memory (``VSPHS_MAX_RESULT_MB``, default
1024 MiB) is refused.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from fmpy import read_model_description
from fmpy.model_description import ModelDescription, ScalarVariable

from .description import (Connection, DescriptionError, Event, FmuSpec, SystemDescription,
                          Value, check_value, is_array, is_supported, kind_of)
from .execution import COUPLINGS, Grid
from .files import read_text
from .manipulators import event_step
from .ordering import broken_constraints, implied_order, order_constraints

__all__ = ["DefaultStep", "Reader", "SYSTEM_KEYS", "check_memory", "check_settable",
           "check_signal", "did_you_mean",
           "connection_constraints", "default_experiment_step", "read_system", "read_system_file",
           "split_variable"]

#: the generic top-level keys
SYSTEM_KEYS = ("name", "description", "start_time", "stop_time", "step", "coupling", "order",
               "connections", "fmus", "events", "inputs", "record")
_FMU_KEYS = ("fmu", "parameters", "substeps")
_EVENT_KEYS = ("time", "set")
_RECORD_KEYS = ("variables", "every")
#: default largest result kept in memory [MiB] (environment: VSPHS_MAX_RESULT_MB)
MAX_RESULT_MB = 1024

#: fmus -> (the default macro step, None) or (None, why there is none)
DefaultStep = Callable[[Mapping[str, FmuSpec]], tuple[float | None, str | None]]


def default_experiment_step(fmus: Mapping[str, FmuSpec]) -> tuple[float | None, str | None]:
    """The first FMU's DefaultExperiment stepSize, else (None, why)."""
    for f in fmus.values():
        de = f.model.defaultExperiment
        if de is not None and de.stepSize:
            return float(de.stepSize), None
    return None, ("missing; expected the macro step in s (no FMU has a DefaultExperiment"
                  " stepSize)")


def read_system(r: "Reader", data: Mapping[str, Any], fmu_dir: Path, *,
                overrides: Mapping[str, Any] | None = None,
                default_step: DefaultStep = default_experiment_step,
                prepare: Callable[[dict[str, FmuSpec]], None] | None = None,
                record_needs: Callable[[dict[str, FmuSpec], float, float], Sequence[str]]
                | None = None) -> dict[str, Any]:
    """The generic keys of ``data`` read and checked: the keyword arguments of a
    :class:`SystemDescription` (``path`` excepted), with ``n_steps``, the order and each FMU's
    variables derived. Unknown keys are the caller's to refuse (a layer above adds its own).

    ``overrides`` ("fmu.variable" -> value) are laid over the FMUs' parameters; ``prepare``
    may set more of them (it runs after the overrides, before the default step is taken);
    ``record_needs`` names signals that must be recorded (called after the events)."""
    name = r.get(data, "name", str, "", "a string", required=True)
    description = r.get(data, "description", str, "", "a string", default="")
    start_time = r.number(data, "start_time", "", default=0.0)
    stop_time = r.number(data, "stop_time", "", required=True)
    if stop_time <= start_time:
        raise r.fail("stop_time", f"expected a time > start_time = {start_time:g}, got {stop_time:g}")
    coupling = r.get(data, "coupling", str, "", "a string", default="gauss-seidel").lower()
    if coupling not in COUPLINGS:
        raise r.fail("coupling", f"expected one of {', '.join(COUPLINGS)}, got {coupling!r}")

    fmus = _read_fmus(r, data, fmu_dir)
    for qualified, value in (overrides or {}).items():
        fmu_name, var = split_variable(r, qualified, fmus, "parameters (override)")
        fmus[fmu_name].parameters[var.name] = check_settable(r, f"override {qualified}", var,
                                                             value, fmus[fmu_name].model)
    if prepare is not None:
        prepare(fmus)

    step = _read_step(r, data, fmus, default_step)
    span = stop_time - start_time
    n_steps = round(span / step)
    if n_steps < 1 or abs(n_steps * step - span) > 1e-9 * max(step, span):
        raise r.fail("stop_time", f"expected stop_time - start_time = {span:g} to be a whole"
                     f" multiple of step = {step:g}")

    connections = _read_connections(r, data, fmus)
    order, explicit, notes = _read_order(r, data, fmus, connections)
    events = _read_events(r, data, fmus, connections, start_time, stop_time, step, n_steps)
    signals = _read_inputs(r, data, fmus, connections, events)
    needed = record_needs(fmus, start_time, stop_time) if record_needs is not None else ()
    record, every = _read_record(r, data, fmus, needed)
    return dict(name=name, description=description, start_time=start_time,
                stop_time=stop_time, step=step, n_steps=n_steps, coupling=coupling,
                order=order, order_explicit=explicit, order_notes=notes, fmus=fmus,
                connections=connections, events=events, record=record, record_every=every,
                signals=signals)
def connection_constraints(fmus: Mapping[str, FmuSpec], connections: Sequence[Connection]
                      ) -> list[tuple[str, str, str]]:
    """(first, then, reason) pairs for the Gauss-Seidel order (vsphs.engine.ordering)."""
    variability = {c.src: fmus[c.src_fmu].variables[c.src.split(".", 1)[1]].variability
                   for c in connections}
    return order_constraints(variability, [(c.src, c.dst) for c in connections])




class Reader:
    """Typed access to a TOML table (or the same structure built in Python) with unknown-key
    detection; errors, of type ``error``, name the file (or the system) and the key."""

    def __init__(self, path: Path | str, error: type[DescriptionError] = DescriptionError):
        self.path = path
        self.error = error

    def fail(self, key: str, message: str) -> DescriptionError:
        return self.error(f"{self.path}: {key}: {message}")

    def check_keys(self, table: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
        for key in table:
            if key not in allowed:
                full = f"{where}.{key}" if where else key
                hint = ""
                if key == "connections" and where.startswith("fmus."):
                    hint = (" (connections is a top-level key: put it before the first [table]"
                            " header)")
                raise self.fail(full, f"unknown key; expected one of {', '.join(allowed)}{hint}")

    def get(self, table: Mapping[str, Any], key: str, types: type | tuple[type, ...],
            where: str, what: str, required: bool = False, default: Any = None) -> Any:
        full = f"{where}.{key}" if where else key
        if key not in table:
            if required:
                raise self.fail(full, f"missing; expected {what}")
            return default
        value = table[key]
        if isinstance(value, bool) and bool not in _as_tuple(types):
            raise self.fail(full, f"expected {what}, got {value!r}")
        if not isinstance(value, types):
            raise self.fail(full, f"expected {what}, got {type(value).__name__} {value!r}")
        return value

    def number(self, table: Mapping[str, Any], key: str, where: str, required: bool = False,
               default: float | None = None) -> float | None:
        value = self.get(table, key, (int, float), where, "a number", required, default)
        if value is None:
            return None
        full = f"{where}.{key}" if where else key
        if not math.isfinite(value):
            raise self.fail(full, f"expected a finite number, got {value!r}")
        return float(value)


def _as_tuple(types: type | tuple[type, ...]) -> tuple[type, ...]:
    return types if isinstance(types, tuple) else (types,)




def check_memory(r: Reader, sc: SystemDescription) -> None:
    """Refuse, at load, a run whose memory would not fit the limit. What grows with a run is
    its recorded rows: per row the time and the recorded columns (8 bytes each) and the
    recorder's row index (8 bytes); the communication points are computed per chunk of
    steps (vsphs.engine.execution.Grid), a fixed size."""
    try:
        limit_mb = float(os.environ.get("VSPHS_MAX_RESULT_MB", MAX_RESULT_MB))
    except ValueError:
        limit_mb = float(MAX_RESULT_MB)
    rows, cols = sc.recorded_rows, len(sc.record) + 1
    size = rows * (cols + 1) * 8
    if size > limit_mb * 2**20:
        need = math.ceil(size / (limit_mb * 2**20)) * sc.record_every
        raise r.fail("stop_time", f"the result would take {size / 2**30:.3g} GiB in memory"
                     f" ({rows} rows x {cols} columns of 8 bytes and a row index), more than the limit of"
                     f" {limit_mb:g} MiB (VSPHS_MAX_RESULT_MB). Record every n-th point"
                     f" ([record] every = {need} or more), fewer variables ([record] variables),"
                     " or a shorter run")




def _read_fmus(r: Reader, data: dict[str, Any], fmu_dir: Path) -> dict[str, FmuSpec]:
    table = r.get(data, "fmus", dict, "", "a table of FMU instances ([fmus.NAME])", required=True)
    if not table:
        raise r.fail("fmus", "expected at least one FMU instance ([fmus.NAME])")
    models: dict[Path, ModelDescription] = {}
    fmus: dict[str, FmuSpec] = {}
    for inst, spec in table.items():
        where = f"fmus.{inst}"
        if not inst.isidentifier():
            raise r.fail(where, "expected an instance name made of letters, digits and _")
        if not isinstance(spec, dict):
            raise r.fail(where, f"expected a table, got {type(spec).__name__}")
        r.check_keys(spec, _FMU_KEYS, where)
        fmu_file = r.get(spec, "fmu", str, where, "a path to an .fmu file", required=True)
        fmu_path = Path(fmu_file)
        if not fmu_path.is_absolute():
            fmu_path = fmu_dir / fmu_path
        if not fmu_path.is_file():
            raise r.fail(f"{where}.fmu", f"FMU file not found: {fmu_path} (FMU directory:"
                         f" --fmu-dir, $VSPHS_FMU_DIR or <repo>/build; build with `make fmus`)")
        if fmu_path not in models:
            try:
                models[fmu_path] = read_model_description(fmu_path)
            except Exception as exc:  # fmpy raises assorted errors for a broken archive
                raise r.fail(f"{where}.fmu", f"cannot read modelDescription.xml of {fmu_path}:"
                             f" {exc}") from None
        model = models[fmu_path]
        if model.coSimulation is None:
            raise r.fail(f"{where}.fmu", f"{fmu_path} is not a co-simulation FMU")
        if not model.fmiVersion.startswith(("2.", "3.")):
            raise r.fail(f"{where}.fmu", f"expected an FMI 2.0 or 3.0 FMU, {fmu_path} is"
                         f" FMI {model.fmiVersion}")
        substeps = r.get(spec, "substeps", int, where, "an integer >= 1", default=1)
        if substeps < 1:
            raise r.fail(f"{where}.substeps", f"expected an integer >= 1, got {substeps}")
        variables = {v.name: v for v in model.modelVariables}
        raw = r.get(spec, "parameters", dict, where, "a table of name = value", default={})
        params: dict[str, Value] = {}
        for pname, value in raw.items():
            key = f"{where}.parameters.{pname}"
            var = variables.get(pname)
            if var is None:
                raise r.fail(key, f"no variable {pname!r} in {fmu_path.name}"
                             f"{did_you_mean(pname, variables)}; expected one of"
                             f" {_names(model, ('parameter', 'input'))}")
            params[pname] = check_settable(r, key, var, value, model)
        fmus[inst] = FmuSpec(name=inst, path=fmu_path, parameters=params, model=model,
                             variables=variables, substeps=substeps)
    return fmus


def did_you_mean(name: str, candidates: Any) -> str:
    """"; did you mean X?" for the nearest candidate names (difflib), else ""."""
    import difflib
    near = difflib.get_close_matches(name, list(candidates), n=2, cutoff=0.6)
    return f"; did you mean {' or '.join(near)}?" if near else ""


def _names(model: ModelDescription, causalities: tuple[str, ...]) -> str:
    return ", ".join(v.name for v in model.modelVariables if v.causality in causalities)


def check_settable(r: Reader, key: str, var: ScalarVariable, value: Any,
                   model: ModelDescription | None = None) -> Value:
    """``value`` checked for ``var`` (a Real may carry a unit, "20 deg", converted by
    ``model``'s unit definitions or pint: vsphs.engine.units)."""
    if is_array(var):
        raise r.fail(key, f"{var.name} is an array variable ({len(var.dimensions)} dimensions,"
                     " FMI 3.0); expected a scalar parameter or input (the engine sets one"
                     " value per variable)")
    if var.causality not in ("parameter", "input"):
        raise r.fail(key, f"{var.name} is an {var.causality} (variability {var.variability});"
                     " expected a parameter or an input")
    if var.causality == "parameter" and var.variability == "constant":
        raise r.fail(key, f"{var.name} is a constant and cannot be set")
    try:
        return check_value(var, value, model.unitDefinitions if model is not None else ())
    except ValueError as exc:
        raise r.fail(key, str(exc)) from None


def _read_step(r: Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
               default_step: DefaultStep) -> float:
    step = r.number(data, "step", "")
    if step is None:
        step, why = default_step(fmus)
        if step is None:
            raise r.fail("step", why)
    if not step > 0.0:
        raise r.fail("step", f"expected a step > 0, got {step:g}")
    return step


def split_variable(r: Reader, qualified: Any, fmus: dict[str, FmuSpec], key: str
           ) -> tuple[str, ScalarVariable]:
    """'fmu.variable' -> (fmu, ScalarVariable), with errors naming ``key``."""
    if not isinstance(qualified, str) or "." not in qualified:
        raise r.fail(key, f"expected \"fmu.variable\", got {qualified!r}")
    fmu_name, var_name = qualified.split(".", 1)
    if fmu_name not in fmus:
        raise r.fail(key, f"{qualified}: unknown FMU {fmu_name!r}"
                     f"{did_you_mean(fmu_name, fmus)}; expected one of {', '.join(fmus)}")
    var = fmus[fmu_name].variables.get(var_name)
    if var is None:
        raise r.fail(key, f"{qualified}: no variable {var_name!r} in"
                     f" {fmus[fmu_name].path.name}"
                     f"{did_you_mean(var_name, fmus[fmu_name].variables)}")
    if is_array(var):
        raise r.fail(key, f"{qualified}: an array variable ({len(var.dimensions)} dimensions,"
                     " FMI 3.0); expected a scalar variable (the engine connects, records and"
                     " sets one value per variable)")
    if not is_supported(var):
        raise r.fail(key, f"{qualified}: type {var.type} is not supported (real, integer,"
                     " enumeration and boolean types are)")
    return fmu_name, var


def _read_connections(r: Reader, data: dict[str, Any], fmus: dict[str, FmuSpec]
                      ) -> list[Connection]:
    raw = r.get(data, "connections", list, "", "a list of [\"fmu.output\", \"fmu.input\"] pairs",
                default=[])
    connections: list[Connection] = []
    fed: dict[str, str] = {}
    for i, item in enumerate(raw):
        key = f"connections[{i}]"
        if (not isinstance(item, list) or len(item) != 2
                or not all(isinstance(x, str) for x in item)):
            raise r.fail(key, f"expected [\"fmu.output\", \"fmu.input\"], got {item!r}")
        label = f"{key} {item[0]} -> {item[1]}"
        src_fmu, src = split_variable(r, item[0], fmus, label)
        dst_fmu, dst = split_variable(r, item[1], fmus, label)
        if src.causality != "output":
            raise r.fail(label, f"{item[0]} is a {src.causality}; expected an output to connect from")
        if dst.causality != "input":
            raise r.fail(label, f"{item[1]} is an {dst.causality}; expected an input to connect to")
        if src_fmu == dst_fmu:
            raise r.fail(label, "connects an FMU to itself; expected two different FMUs")
        if kind_of(src) != kind_of(dst):
            raise r.fail(label, f"types differ: {src.type} -> {dst.type}")
        if kind_of(src) == "real" and src.unit and dst.unit and src.unit != dst.unit:
            raise r.fail(label, f"units differ: {src.unit} -> {dst.unit}")
        if item[1] in fed:
            raise r.fail(label, f"input {item[1]} is already connected from {fed[item[1]]};"
                         " expected each input connected at most once")
        fed[item[1]] = item[0]
        connections.append(Connection(item[0], item[1]))
    return connections


def _read_order(r: Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
                connections: list[Connection]) -> tuple[list[str], bool, list[str]]:
    constraints = connection_constraints(fmus, connections)
    names = list(fmus)
    raw = r.get(data, "order", list, "", "a list of FMU instance names", default=None)
    if raw is None:
        try:
            return implied_order(names, constraints), False, []
        except ValueError as exc:
            raise r.fail("connections", f"{exc}. Give the stepping order explicitly with"
                         " order = [...]") from None
    for item in raw:
        if not isinstance(item, str) or item not in fmus:
            raise r.fail("order", f"unknown FMU {item!r}; expected names from {', '.join(names)}")
    if len(set(raw)) != len(raw) or set(raw) != set(names):
        raise r.fail("order", f"expected each of {', '.join(names)} exactly once, got {raw}")
    return list(raw), True, broken_constraints(raw, constraints)


def _read_events(r: Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
                 connections: list[Connection], t0: float, t1: float, step: float,
                 n_steps: int) -> list[Event]:
    raw = r.get(data, "events", list, "", "an array of tables ([[events]])", default=[])
    connected = {c.dst for c in connections}
    events: list[Event] = []
    for i, ev in enumerate(raw):
        where = f"events[{i}]"
        if not isinstance(ev, dict):
            raise r.fail(where, f"expected a table, got {ev!r}")
        r.check_keys(ev, _EVENT_KEYS, where)
        time = r.number(ev, "time", where, required=True)
        if not t0 <= time <= t1:
            raise r.fail(f"{where}.time", f"expected a time in [{t0:g}, {t1:g}], got {time:g}")
        if event_step(time, t0, step) >= n_steps:
            last = Grid(t0, step, n_steps)[n_steps - 1]
            raise r.fail(f"{where}.time", f"an event at t = {time:g} s would never be applied:"
                         " events take effect at the first communication point at or after"
                         " their time, before the FMUs step from it, and the last step begins"
                         f" at t = {last:.9g} s; expected a time <= {last:.9g} s")
        sets = r.get(ev, "set", dict, where, "a table of \"fmu.variable\" = value", required=True)
        if not sets:
            raise r.fail(f"{where}.set", "expected at least one \"fmu.variable\" = value")
        for qualified, value in sets.items():
            key = f"{where}.set.{qualified}"
            fmu_name, var = split_variable(r, qualified, fmus, key)
            if var.causality == "input":
                if qualified in connected:
                    raise r.fail(key, f"{qualified} is a connected input; expected an unconnected"
                                 " input or a tunable parameter")
            elif var.causality == "parameter":
                if var.variability != "tunable":
                    raise r.fail(key, f"{qualified} is a {var.variability} parameter; expected an"
                                 " unconnected input or a tunable parameter")
            else:
                raise r.fail(key, f"{qualified} is an {var.causality}; expected an unconnected"
                             " input or a tunable parameter")
            try:
                typed = check_value(var, value, fmus[fmu_name].model.unitDefinitions)
            except ValueError as exc:
                raise r.fail(key, str(exc)) from None
            events.append(Event(time=time, variable=qualified, value=typed))
    events.sort(key=lambda e: e.time)  # stable: same-time events keep their file order
    return events




def check_signal(r: Reader, qualified: Any, fmus: dict[str, FmuSpec],
                 connections: Sequence[Connection], events: Sequence[Event], where: str
                 ) -> tuple[str, ScalarVariable]:
    """A signal's input: an unconnected Real input that no event sets."""
    fmu_name, var = split_variable(r, qualified, fmus, f"{where}.variable")
    if var.causality != "input" or kind_of(var) != "real":
        raise r.fail(f"{where}.variable", f"{qualified} is a {var.type} {var.causality};"
                     " expected a Real input")
    if qualified in {c.dst for c in connections}:
        raise r.fail(f"{where}.variable", f"{qualified} is a connected input; a signal"
                     " drives an unconnected one")
    if qualified in {e.variable for e in events}:
        raise r.fail(f"{where}.variable", f"{qualified} is also set by [[events]]; give"
                     " it one or the other (a step source does what an event does)")
    return fmu_name, var


def _read_inputs(r: Reader, data: Mapping[str, Any], fmus: dict[str, FmuSpec],
                 connections: list[Connection], events: list[Event]) -> list[Any]:
    """[[inputs]]: time signals on unconnected Real inputs (vsphs.engine.signals); several
    tables on one input are summed."""
    from .signals import InputSignal, source_from_table
    from .units import parse_quantity
    raw = r.get(data, "inputs", list, "", "an array of tables ([[inputs]])", default=[])
    by_var: dict[str, list[Any]] = {}
    base = Path(r.path).parent if r.path else Path.cwd()
    for i, table in enumerate(raw):
        where = f"inputs[{i}]"
        if not isinstance(table, dict):
            raise r.fail(where, f"expected a table, got {table!r}")
        qualified = table.get("variable")
        fmu_name, var = check_signal(r, qualified, fmus, connections, events, where)
        model = fmus[fmu_name].model

        def number(key: str, value: Any, var: ScalarVariable = var,
                   model: ModelDescription = model, where: str = where) -> float:
            if isinstance(value, str):
                try:
                    return parse_quantity(value, var, model.unitDefinitions)
                except ValueError as exc:
                    raise r.fail(f"{where}.{key}", str(exc)) from None
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise r.fail(f"{where}.{key}", f"expected a finite number (in the unit of"
                             f" {var.name}, {var.unit or 'none'}) or a number with a unit,"
                             f" got {value!r}")
            return float(value)
        try:
            source = source_from_table(table, base_dir=base, number=number)
        except ValueError as exc:
            raise r.fail(where, str(exc)) from None
        by_var.setdefault(qualified, []).append(source)
    return [InputSignal(q, tuple(src)) for q, src in by_var.items()]


def _read_record(r: Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
                 needed: Sequence[str]) -> tuple[list[str], int]:
    table = r.get(data, "record", dict, "", "a table", default={})
    r.check_keys(table, _RECORD_KEYS, "record")
    raw = r.get(table, "variables", list, "record", "a list of \"fmu.variable\"", default=None)
    if raw is None:
        names = [f"{f.name}.{v}" for f in fmus.values() for v in f.outputs()]
        for f in fmus.values():
            arrays = [v for v in f.model.modelVariables if v.causality == "output" and is_array(v)]
            if arrays:
                raise r.fail("record", f"{f.name}.{arrays[0].name}: an array output of"
                             f" {f.path.name} (FMI 3.0), which the default record (every output)"
                             " would include; expected scalar variables: list the ones to record"
                             " in [record] variables")
    else:
        names = []
        for i, x in enumerate(raw):
            split_variable(r, x, fmus, f"record.variables[{i}]")
            if x in names:
                raise r.fail(f"record.variables[{i}]", f"{x} is listed twice")
            names.append(x)
    for name in needed:
        if name not in names:
            names.append(name)
    every = r.get(table, "every", int, "record", "an integer >= 1", default=1)
    if every < 1:
        raise r.fail("record.every", f"expected an integer >= 1, got {every}")
    return names, every




def read_system_file(path: str | Path, fmu_dir: str | Path | None = None) -> SystemDescription:
    """A TOML system file with the generic keys only (the module docstring), read and checked.
    Relative FMU paths are relative to ``fmu_dir``, default the file's folder. Raises
    DescriptionError naming the file and the key."""
    import tomllib
    path = Path(path)
    try:
        data = tomllib.loads(read_text(path, "system file", DescriptionError))
    except tomllib.TOMLDecodeError as exc:
        raise DescriptionError(f"{path}: not valid TOML: {exc}") from None
    r = Reader(path)
    r.check_keys(data, SYSTEM_KEYS, "")
    desc = SystemDescription(path=path, **read_system(r, data, Path(fmu_dir) if fmu_dir
                                                      else path.parent))
    check_memory(r, desc)
    return desc
