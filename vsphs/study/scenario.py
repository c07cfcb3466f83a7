"""Scenario files: TOML in, validated dataclasses out.

A scenario names the FMUs of a co-simulation, their parameters, how their variables are
connected, timed events, what to record and how to score the run. Every check that can be made
without running anything is made here, against each FMU's modelDescription.xml, so that a typo
fails on load with a message that names the file, the key and what was expected.

Format (all times in seconds, all values in the FMUs' SI units)::

    name = "case1_slow"                 # required, string
    description = "..."                 # optional, string
    start_time = 0.0                    # optional, default 0
    stop_time = 40.0                    # required, > start_time
    step = 1e-3                         # optional macro step h; default: the FMUs' parameter Ts
    coupling = "gauss-seidel"           # optional, "gauss-seidel" (default) or "jacobi"
    order = ["controller", "plant", "reference"]   # optional Gauss-Seidel stepping order
    metric_window = [10.0, 40.0]        # optional, default [start_time, stop_time]
    connections = [                     # top-level key: must come before the first [table]
      ["reference.angle_ref", "controller.angle_ref"],  # [from output, to input]
    ]

    [fmus.NAME]                         # one table per FMU instance; NAME is the instance name
    fmu = "vsphs_plant.fmu"             # relative to the FMU directory, or absolute
    parameters = { load_mass = 10.0 }   # parameters or input start values, by variable name
    substeps = 1                        # optional: this FMU makes n equal steps per macro step

    [[events]]                          # optional, any number
    time = 15.0
    set = { "plant.tau_ext" = 5.0 }     # unconnected inputs or tunable parameters only

    [record]                            # optional; default: every output of every FMU
    variables = ["plant.angle", "plant.p1"]
    every = 1                           # optional: keep every n-th communication point

    [metrics]                           # optional
    error = ["reference.angle_ref", "plant.angle"]  # e = first - second, in degrees (docs/metrics.md)
    energy = "plant.pump_energy"        # reported at the end of the run
    paper_case = 1                      # compare with the paper's rig figures (docs/metrics.md)

    [sweep]                             # optional: Monte Carlo samples (python -m vsphs sweep)
    samples = 64                        # number of parameter samples, >= 1
    seed = 1                            # seed of numpy's default_rng, >= 0
    controllers = ["deso", "seso", "pid"]   # optional, default all three
    [sweep.parameters]                  # Real parameters or inputs, one distribution each:
    "plant.J_A" = { uniform = [0.12, 0.18] }      # uniform on [low, high]
    "plant.load_mass" = { normal = [10.0, 1.0] }  # normal with mean and standard deviation
    "plant.beta_e" = { scale = [0.8, 1.2] }       # nominal value times a uniform factor

The FMU directory is, in this order: the ``fmu_dir`` argument (CLI ``--fmu-dir``), the
environment variable ``VSPHS_FMU_DIR``, ``<repository>/build`` when it has FMUs, else the FMUs
installed with the package (``vsphs/fmus``).

Values are checked against the FMUs' modelDescription.xml: type, finiteness (no nan or inf),
the declared min/max of the variable or its declared type, and an enumeration's items.
Events must take effect before the last step begins (an event at stop_time, or inside the last
step, would never be applied: it is refused). The result must fit in memory: a run whose rows
times columns exceed ``VSPHS_MAX_RESULT_MB`` (default 1024 MiB) is refused, naming the size and
the ways out ([record] every, fewer variables).

Without ``order`` the Gauss-Seidel order is implied by the connections (vsphs.engine.ordering):
an output of variability ``discrete`` is a sampled-and-held value valid over the coming step, so
its consumer steps after its producer; a ``continuous`` output's post-step value belongs to the
end of the step, so its consumer steps before its producer (it must read the value at the
start). A cycle is an error. An explicit ``order`` overrides these constraints; those it breaks
are listed in ``Scenario.order_notes``.

The generic part of a scenario is the engine's :class:`~vsphs.engine.SystemDescription`; the
study's parts (controller choice, default step from ``Ts``, [metrics], [sweep]) are defined in
:mod:`vsphs.study.paper`.

The controller (``controller`` argument of :func:`load_scenario`) sets the Integer parameter
``mode`` of the FMU instance named ``controller``: ``deso`` = 1 (DESO-OFRBC), ``seso`` = 2
(SESO-OFRBC), ``pid`` = 3 (VF-PID), docs/controller.md. The numbers 1, 2, 3 are accepted too.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from fmpy import read_model_description
from fmpy.model_description import ModelDescription, ScalarVariable

from ..engine.description import (Connection, DescriptionError, Event, FmuSpec, SystemDescription,
                                 Value, check_value, is_supported, kind_of, parse_start)
from ..engine.execution import COUPLINGS, Grid
from ..engine.manipulators import event_step
from ..engine.ordering import broken_constraints, implied_order
from ..engine.ordering import order_constraints as _constraints
from .paper import (CONTROLLER_INSTANCE, CONTROLLER_PARAMETER, CONTROLLERS, SWEEP_KINDS,
                    MetricsSpec, SweepParameter, SweepSpec, controller_mode, controller_name,
                    default_step, finite_pair)

__all__ = [
    "CONTROLLERS",
    "Connection",
    "Event",
    "FmuSpec",
    "MetricsSpec",
    "Scenario",
    "ScenarioError",
    "SweepParameter",
    "SweepSpec",
    "Value",
    "controller_mode",
    "controller_name",
    "default_fmu_dir",
    "implied_order",
    "load_scenario",
    "order_constraints",
    "parse_value_for",
]

_SUPPORTED_TYPES = ("Real", "Integer", "Boolean")
#: default largest result kept in memory [MiB] (environment: VSPHS_MAX_RESULT_MB)
MAX_RESULT_MB = 1024


class ScenarioError(DescriptionError):
    """A scenario file that cannot be used; the message names the file and the key."""


def _has_fmus(folder: Path) -> bool:
    return folder.is_dir() and any(folder.glob("*.fmu"))


def default_fmu_dir() -> Path:
    """``$VSPHS_FMU_DIR`` if set, else ``<repository>/build`` when it holds FMUs (a checkout),
    else the FMUs installed with the package (``vsphs/fmus``)."""
    env = os.environ.get("VSPHS_FMU_DIR")
    if env:
        return Path(env)
    build = Path(__file__).resolve().parents[2] / "build"
    installed = Path(__file__).resolve().parents[1] / "fmus"
    if not _has_fmus(build) and _has_fmus(installed):
        return installed
    return build


@dataclass
class Scenario(SystemDescription):
    """A validated scenario (see the module docstring for the file format): the engine's
    system description plus the study's metrics and sweep."""

    metrics: MetricsSpec = field(default_factory=MetricsSpec)
    sweep: SweepSpec | None = None

    @property
    def controller_mode(self) -> int | None:
        ctrl = self.fmus.get(CONTROLLER_INSTANCE)
        if ctrl is None or CONTROLLER_PARAMETER not in ctrl.variables:
            return None
        mode = ctrl.start_value(CONTROLLER_PARAMETER)
        return int(mode) if mode is not None else None

    @property
    def controller(self) -> str | None:
        """Short controller name ("deso", "seso", "pid") or None."""
        mode = self.controller_mode
        return None if mode is None else controller_name(mode)


def order_constraints(fmus: Mapping[str, FmuSpec], connections: Sequence[Connection]
                      ) -> list[tuple[str, str, str]]:
    """(first, then, reason) pairs for the Gauss-Seidel order (vsphs.engine.ordering)."""
    variability = {c.src: fmus[c.src_fmu].variables[c.src.split(".", 1)[1]].variability
                   for c in connections}
    return _constraints(variability, [(c.src, c.dst) for c in connections])


def parse_value_for(var: ScalarVariable, value: Any) -> Value:
    """Check a TOML value against a variable (type, finite, declared range, enumeration
    items); return it converted (Real -> float). Raises ValueError with what was expected."""
    return check_value(var, value)


# ---------------------------------------------------------------------------------------------
# reading TOML


class _Reader:
    """Typed access to a TOML table with unknown-key detection; errors name file and key."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.path}: {key}: {message}")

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


# ---------------------------------------------------------------------------------------------
# the loader

_TOP_KEYS = ("name", "description", "start_time", "stop_time", "step", "coupling", "order",
             "metric_window", "connections", "fmus", "events", "record", "metrics", "sweep")
_SWEEP_KEYS = ("samples", "seed", "controllers", "parameters")
_SWEEP_KINDS = SWEEP_KINDS
_FMU_KEYS = ("fmu", "parameters", "substeps")
_EVENT_KEYS = ("time", "set")
_RECORD_KEYS = ("variables", "every")
_METRICS_KEYS = ("error", "energy", "paper_case")


def load_scenario(path: str | Path, *, controller: str | int | None = None,
                  fmu_dir: str | Path | None = None,
                  parameters: Mapping[str, Any] | None = None) -> Scenario:
    """Read, check and resolve a scenario file.

    ``controller`` ("deso", "seso", "pid" or 1, 2, 3) sets ``controller.mode``; ``parameters``
    ({"plant.load_mass": 15.0, ...}) override the file's parameters. Raises ScenarioError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    return _build(path, data, controller, Path(fmu_dir) if fmu_dir else default_fmu_dir(),
                  dict(parameters or {}))


def _build(path: Path, data: dict[str, Any], controller: str | int | None, fmu_dir: Path,
           overrides: dict[str, Any]) -> Scenario:
    r = _Reader(path)
    r.check_keys(data, _TOP_KEYS, "")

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

    # parameter overrides from the caller, then the controller choice
    for qualified, value in overrides.items():
        fmu_name, var = _split(r, qualified, fmus, "parameters (override)")
        fmus[fmu_name].parameters[var.name] = _check_settable(r, f"override {qualified}", var, value)
    if controller is not None:
        ctrl = fmus.get(CONTROLLER_INSTANCE)
        if ctrl is None or CONTROLLER_PARAMETER not in ctrl.variables:
            raise r.fail(f"fmus.{CONTROLLER_INSTANCE}", "a controller choice needs an FMU"
                         f" instance named '{CONTROLLER_INSTANCE}' with a parameter"
                         f" '{CONTROLLER_PARAMETER}'; this scenario has {', '.join(fmus)}")
        try:
            mode = controller_mode(controller)
        except ValueError as exc:
            raise ScenarioError(f"{path}: controller: {exc}") from None
        ctrl.parameters[CONTROLLER_PARAMETER] = _check_settable(
            r, f"controller {controller!r}", ctrl.variables[CONTROLLER_PARAMETER], mode)

    step = _read_step(r, data, fmus)
    span = stop_time - start_time
    n_steps = round(span / step)
    if n_steps < 1 or abs(n_steps * step - span) > 1e-9 * max(step, span):
        raise r.fail("stop_time", f"expected stop_time - start_time = {span:g} to be a whole"
                     f" multiple of step = {step:g}")

    connections = _read_connections(r, data, fmus)
    order, explicit, notes = _read_order(r, data, fmus, connections)
    events = _read_events(r, data, fmus, connections, start_time, stop_time, step, n_steps)
    metrics = _read_metrics(r, data, fmus, start_time, stop_time)
    record, every = _read_record(r, data, fmus, metrics)
    sweep = _read_sweep(r, data, fmus, connections)

    sc = Scenario(path=path, name=name, description=description, start_time=start_time,
                  stop_time=stop_time, step=step, n_steps=n_steps, coupling=coupling,
                  order=order, order_explicit=explicit, fmus=fmus, connections=connections,
                  events=events, record=record, record_every=every, metrics=metrics,
                  order_notes=notes, sweep=sweep)
    _check_memory(r, sc)
    return sc


def _check_memory(r: _Reader, sc: Scenario) -> None:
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


def _read_fmus(r: _Reader, data: dict[str, Any], fmu_dir: Path) -> dict[str, FmuSpec]:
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
                raise r.fail(key, f"no variable {pname!r} in {fmu_path.name}; expected one of"
                             f" {_names(model, ('parameter', 'input'))}")
            params[pname] = _check_settable(r, key, var, value)
        fmus[inst] = FmuSpec(name=inst, path=fmu_path, parameters=params, model=model,
                             variables=variables, substeps=substeps)
    return fmus


def _names(model: ModelDescription, causalities: tuple[str, ...]) -> str:
    return ", ".join(v.name for v in model.modelVariables if v.causality in causalities)


def _check_settable(r: _Reader, key: str, var: ScalarVariable, value: Any) -> Value:
    if var.causality not in ("parameter", "input"):
        raise r.fail(key, f"{var.name} is an {var.causality} (variability {var.variability});"
                     " expected a parameter or an input")
    if var.causality == "parameter" and var.variability == "constant":
        raise r.fail(key, f"{var.name} is a constant and cannot be set")
    try:
        return parse_value_for(var, value)
    except ValueError as exc:
        raise r.fail(key, str(exc)) from None


def _read_step(r: _Reader, data: dict[str, Any], fmus: dict[str, FmuSpec]) -> float:
    step = r.number(data, "step", "")
    if step is None:
        step, why = default_step(fmus)
        if step is None:
            raise r.fail("step", why)
    if not step > 0.0:
        raise r.fail("step", f"expected a step > 0, got {step:g}")
    return step


def _split(r: _Reader, qualified: Any, fmus: dict[str, FmuSpec], key: str
           ) -> tuple[str, ScalarVariable]:
    """'fmu.variable' -> (fmu, ScalarVariable), with errors naming ``key``."""
    if not isinstance(qualified, str) or "." not in qualified:
        raise r.fail(key, f"expected \"fmu.variable\", got {qualified!r}")
    fmu_name, var_name = qualified.split(".", 1)
    if fmu_name not in fmus:
        raise r.fail(key, f"{qualified}: unknown FMU {fmu_name!r}; expected one of"
                     f" {', '.join(fmus)}")
    var = fmus[fmu_name].variables.get(var_name)
    if var is None:
        raise r.fail(key, f"{qualified}: no variable {var_name!r} in"
                     f" {fmus[fmu_name].path.name}")
    if not is_supported(var):
        raise r.fail(key, f"{qualified}: type {var.type} is not supported (real, integer,"
                     " enumeration and boolean types are)")
    return fmu_name, var


def _read_connections(r: _Reader, data: dict[str, Any], fmus: dict[str, FmuSpec]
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
        src_fmu, src = _split(r, item[0], fmus, label)
        dst_fmu, dst = _split(r, item[1], fmus, label)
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


def _read_order(r: _Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
                connections: list[Connection]) -> tuple[list[str], bool, list[str]]:
    constraints = order_constraints(fmus, connections)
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


def _read_events(r: _Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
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
            fmu_name, var = _split(r, qualified, fmus, key)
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
                typed = parse_value_for(var, value)
            except ValueError as exc:
                raise r.fail(key, str(exc)) from None
            events.append(Event(time=time, variable=qualified, value=typed))
    events.sort(key=lambda e: e.time)  # stable: same-time events keep their file order
    return events


def _read_metrics(r: _Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
                  t0: float, t1: float) -> MetricsSpec:
    win = r.get(data, "metric_window", list, "", "[start, end] in s", default=[t0, t1])
    if (len(win) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                 for x in win)):
        raise r.fail("metric_window", f"expected [start, end] in s, got {win!r}")
    a, b = float(win[0]), float(win[1])
    if not t0 <= a < b <= t1:
        raise r.fail("metric_window", f"expected start < end inside [{t0:g}, {t1:g}], got {win!r}")
    table = r.get(data, "metrics", dict, "", "a table", default={})
    r.check_keys(table, _METRICS_KEYS, "metrics")
    error = r.get(table, "error", list, "metrics", "[\"fmu.reference\", \"fmu.actual\"]")
    if error is not None:
        if len(error) != 2:
            raise r.fail("metrics.error", f"expected [\"fmu.reference\", \"fmu.actual\"], got {error!r}")
        for x in error:
            _split(r, x, fmus, "metrics.error")
        error = (error[0], error[1])
    energy = r.get(table, "energy", str, "metrics", "\"fmu.variable\"")
    if energy is not None:
        _split(r, energy, fmus, "metrics.energy")
    paper_case = r.get(table, "paper_case", int, "metrics", "1 or 2")
    if paper_case is not None and paper_case not in (1, 2):
        raise r.fail("metrics.paper_case", f"expected 1 or 2, got {paper_case}")
    return MetricsSpec(error=error, energy=energy, window=(a, b), paper_case=paper_case)


def _read_record(r: _Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
                 metrics: MetricsSpec) -> tuple[list[str], int]:
    table = r.get(data, "record", dict, "", "a table", default={})
    r.check_keys(table, _RECORD_KEYS, "record")
    raw = r.get(table, "variables", list, "record", "a list of \"fmu.variable\"", default=None)
    if raw is None:
        names = [f"{f.name}.{v}" for f in fmus.values() for v in f.outputs()]
    else:
        names = []
        for i, x in enumerate(raw):
            _split(r, x, fmus, f"record.variables[{i}]")
            if x in names:
                raise r.fail(f"record.variables[{i}]", f"{x} is listed twice")
            names.append(x)
    for needed in (*(metrics.error or ()), *((metrics.energy,) if metrics.energy else ())):
        if needed not in names:
            names.append(needed)
    every = r.get(table, "every", int, "record", "an integer >= 1", default=1)
    if every < 1:
        raise r.fail("record.every", f"expected an integer >= 1, got {every}")
    return names, every


def _read_sweep(r: _Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
                connections: list[Connection]) -> SweepSpec | None:
    table = r.get(data, "sweep", dict, "", "a table ([sweep])", default=None)
    if table is None:
        return None
    r.check_keys(table, _SWEEP_KEYS, "sweep")
    samples = r.get(table, "samples", int, "sweep", "an integer >= 1", required=True)
    if samples < 1:
        raise r.fail("sweep.samples", f"expected an integer >= 1, got {samples}")
    seed = r.get(table, "seed", int, "sweep", "an integer >= 0", required=True)
    if seed < 0:
        raise r.fail("sweep.seed", f"expected an integer >= 0, got {seed}")
    raw_ctrl = r.get(table, "controllers", list, "sweep", "a list of controller names",
                     default=list(CONTROLLERS))
    controllers = []
    for i, c in enumerate(raw_ctrl):
        try:
            short = controller_name(controller_mode(c))
        except ValueError as exc:
            raise r.fail(f"sweep.controllers[{i}]", str(exc)) from None
        if short in controllers:
            raise r.fail(f"sweep.controllers[{i}]", f"{short} is listed twice")
        controllers.append(short)
    if not controllers:
        raise r.fail("sweep.controllers", "expected at least one controller")
    raw = r.get(table, "parameters", dict, "sweep", "a table of \"fmu.variable\" = {kind ="
                " [a, b]}", required=True)
    if not raw:
        raise r.fail("sweep.parameters", "expected at least one \"fmu.variable\" = {kind = [a, b]}")
    connected = {c.dst for c in connections}
    params = []
    for qualified, spec in raw.items():
        key = f"sweep.parameters.{qualified}"
        fmu_name, var = _split(r, qualified, fmus, key)
        if var.causality not in ("parameter", "input") or var.variability == "constant":
            raise r.fail(key, f"{qualified} is an {var.causality} ({var.variability}); expected"
                         " a parameter or an unconnected input")
        if qualified in connected:
            raise r.fail(key, f"{qualified} is a connected input; expected a parameter or an"
                         " unconnected input")
        if var.type != "Real":
            raise r.fail(key, f"{qualified} is {var.type}; only Real variables can be sampled")
        if qualified == "controller.mode":
            raise r.fail(key, "the controller is chosen by sweep.controllers")
        if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in _SWEEP_KINDS:
            raise r.fail(key, f"expected one of {{ uniform = [low, high] }}, {{ normal = [mean,"
                         f" sd] }}, {{ scale = [low, high] }}, got {spec!r}")
        kind, pair = next(iter(spec.items()))
        if (not isinstance(pair, list) or len(pair) != 2
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                           and math.isfinite(x) for x in pair)):
            raise r.fail(f"{key}.{kind}", f"expected two finite numbers, got {pair!r}")
        a, b = float(pair[0]), float(pair[1])
        if kind == "normal" and not b > 0.0:
            raise r.fail(f"{key}.{kind}", f"expected a standard deviation > 0, got {b:g}")
        if kind != "normal" and not a < b:
            raise r.fail(f"{key}.{kind}", f"expected low < high, got [{a:g}, {b:g}]")
        nominal = fmus[fmu_name].start_value(var.name)
        if nominal is None:
            raise r.fail(key, f"{qualified} has no start value to scale")
        params.append(SweepParameter(qualified, kind, a, b, float(nominal)))
    return SweepSpec(samples=samples, seed=seed, parameters=tuple(params),
                     controllers=tuple(controllers))
