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
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..engine.description import Connection, DescriptionError, FmuSpec, SystemDescription
from ..engine.files import read_text
from ..engine.systemfile import (SYSTEM_KEYS, Reader, check_memory, check_settable, read_system,
                                 split_variable)
from .paper import (CONTROLLER_INSTANCE, CONTROLLER_PARAMETER, CONTROLLERS, SWEEP_KINDS,
                    MetricsSpec, SweepParameter, SweepSpec, controller_mode, controller_name,
                    default_fmu_dir, default_step)

__all__ = ["Scenario", "ScenarioError", "default_fmu_dir", "load_scenario"]


class ScenarioError(DescriptionError):
    """A scenario file that cannot be used; the message names the file and the key."""


@dataclass
class Scenario(SystemDescription):
    """A validated scenario (see the module docstring for the file format): the engine's
    system description plus the study's metrics and sweep."""

    metrics: MetricsSpec = field(default_factory=MetricsSpec)
    sweep: SweepSpec | None = None
    #: findings at load (vsphs.study.limits): {"kind", "time", "message"}
    limit_warnings: list[dict[str, Any]] = field(default_factory=list)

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


# ---------------------------------------------------------------------------------------------
# the loader

_TOP_KEYS = (*SYSTEM_KEYS[:7], "metric_window", *SYSTEM_KEYS[7:], "metrics", "sweep")
_SWEEP_KEYS = ("samples", "seed", "controllers", "parameters")
_METRICS_KEYS = ("error", "energy", "paper_case", "window")


def load_scenario(path: str | Path, *, controller: str | int | None = None,
                  fmu_dir: str | Path | None = None,
                  parameters: Mapping[str, Any] | None = None) -> Scenario:
    """Read, check and resolve a scenario file.

    ``controller`` ("deso", "seso", "pid" or 1, 2, 3) sets ``controller.mode``; ``parameters``
    ({"plant.load_mass": 15.0, ...}) override the file's parameters. Raises ScenarioError."""
    path = Path(path)
    text = read_text(path, "scenario file", ScenarioError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    return _build(path, data, controller, Path(fmu_dir) if fmu_dir else default_fmu_dir(),
                  dict(parameters or {}))


def _build(path: Path, data: dict[str, Any], controller: str | int | None, fmu_dir: Path,
           overrides: dict[str, Any]) -> Scenario:
    r = Reader(path, ScenarioError)
    r.check_keys(data, _TOP_KEYS, "")

    def choose_controller(fmus: dict[str, FmuSpec]) -> None:
        if controller is None:
            return
        ctrl = fmus.get(CONTROLLER_INSTANCE)
        if ctrl is None or CONTROLLER_PARAMETER not in ctrl.variables:
            raise r.fail(f"fmus.{CONTROLLER_INSTANCE}", "a controller choice needs an FMU"
                         f" instance named '{CONTROLLER_INSTANCE}' with a parameter"
                         f" '{CONTROLLER_PARAMETER}'; this scenario has {', '.join(fmus)}")
        try:
            mode = controller_mode(controller)
        except ValueError as exc:
            raise ScenarioError(f"{path}: controller: {exc}") from None
        ctrl.parameters[CONTROLLER_PARAMETER] = check_settable(
            r, f"controller {controller!r}", ctrl.variables[CONTROLLER_PARAMETER], mode)

    read: dict[str, MetricsSpec] = {}

    def metric_signals(fmus: dict[str, FmuSpec], t0: float, t1: float) -> list[str]:
        metrics = read["metrics"] = _read_metrics(r, data, fmus, t0, t1)
        return [*(metrics.error or ()), *((metrics.energy,) if metrics.energy else ())]

    system = read_system(r, data, fmu_dir, overrides=overrides, default_step=default_step,
                         prepare=choose_controller, record_needs=metric_signals)
    sweep = _read_sweep(r, data, system["fmus"], system["connections"])
    sc = Scenario(path=path, **system, metrics=read["metrics"], sweep=sweep)
    check_memory(r, sc)
    from .limits import reference_warnings
    sc.limit_warnings = reference_warnings(sc)
    return sc


def _read_metrics(r: Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
                  t0: float, t1: float) -> MetricsSpec:
    table = r.get(data, "metrics", dict, "", "a table", default={})
    r.check_keys(table, _METRICS_KEYS, "metrics")
    # the window: [metrics] window = [a, b], or the top-level metric_window (one of the two)
    key = "metric_window"
    if "window" in table:
        if "metric_window" in data:
            raise r.fail("metrics.window", "the window is given twice (also as the top-level"
                         " metric_window); keep one")
        key = "metrics.window"
        win = r.get(table, "window", list, "metrics", "[start, end] in s")
    else:
        win = r.get(data, "metric_window", list, "", "[start, end] in s", default=[t0, t1])
    if (len(win) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                 for x in win)):
        raise r.fail(key, f"expected [start, end] in s, got {win!r}")
    a, b = float(win[0]), float(win[1])
    if not t0 <= a < b <= t1:
        raise r.fail(key, f"expected start < end inside [{t0:g}, {t1:g}], got {win!r}")
    error = r.get(table, "error", list, "metrics", "[\"fmu.reference\", \"fmu.actual\"]")
    if error is not None:
        if len(error) != 2:
            raise r.fail("metrics.error", f"expected [\"fmu.reference\", \"fmu.actual\"], got {error!r}")
        for x in error:
            split_variable(r, x, fmus, "metrics.error")
        error = (error[0], error[1])
    energy = r.get(table, "energy", str, "metrics", "\"fmu.variable\"")
    if energy is not None:
        split_variable(r, energy, fmus, "metrics.energy")
    paper_case = r.get(table, "paper_case", int, "metrics", "1 or 2")
    if paper_case is not None and paper_case not in (1, 2):
        raise r.fail("metrics.paper_case", f"expected 1 or 2, got {paper_case}")
    return MetricsSpec(error=error, energy=energy, window=(a, b), paper_case=paper_case)


def _read_sweep(r: Reader, data: dict[str, Any], fmus: dict[str, FmuSpec],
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
        fmu_name, var = split_variable(r, qualified, fmus, key)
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
        if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in SWEEP_KINDS:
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
