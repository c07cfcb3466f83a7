"""Parameter overlays: TOML files of parameter values laid over a scenario's (``--params-file``).

An overlay has one table per FMU instance with plain values, and optionally ``tuned_for``, the
controller its values were tuned for (``vsphs tune`` writes it)::

    # vsphs tune: DESO-OFRBC on sweep_case1 (objective, budget, seed and date in comments)
    tuned_for = "deso"

    [controller]
    k1 = 212.5
    omega1 = 81.3

An overlay without ``tuned_for`` applies to every run. One with ``tuned_for`` applies only to the
runs of that controller, so that ``compare``, ``cases`` and ``sweep`` can take one tuned file per
controller at once; ``run`` without ``--controller`` runs the controller the file was tuned for.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from ..engine.files import read_text
from .paper import CONTROLLERS, controller_mode, controller_name
from .scenario import Scenario, ScenarioError

__all__ = ["Overlay", "check_overlay", "overlay_parameters", "read_overlay", "write_overlay"]


@dataclass(frozen=True)
class Overlay:
    path: Path
    parameters: dict[str, Any]            # "fmu.variable" -> value
    tuned_for: str | None = None          # short controller name, or None: every controller
    comments: tuple[str, ...] = field(default=(), compare=False)


def read_overlay(path: str | Path) -> Overlay:
    """Read an overlay file; ScenarioError names the file and the key that is wrong."""
    path = Path(path)
    text = read_text(path, "parameter file", ScenarioError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    tuned_for = data.pop("tuned_for", None)
    if tuned_for is not None:
        try:
            tuned_for = controller_name(controller_mode(tuned_for))
        except ValueError as exc:
            raise ScenarioError(f"{path}: tuned_for: {exc}") from None
    params: dict[str, Any] = {}
    for fmu, table in data.items():
        if not isinstance(table, dict):
            raise ScenarioError(f"{path}: {fmu}: expected a table of parameters ([{fmu}]) or"
                                " tuned_for = \"deso\"|\"seso\"|\"pid\"")
        for name, value in table.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ScenarioError(f"{path}: {fmu}.{name}: expected a number, got {value!r}")
            params[f"{fmu}.{name}"] = value
    if not params:
        raise ScenarioError(f"{path}: no parameters (expected tables such as [controller])")
    comments = tuple(line[1:].strip() for line in text.splitlines() if line.startswith("#"))
    return Overlay(path=path, parameters=params, tuned_for=tuned_for, comments=comments)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    value = float(value)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)                     # shortest repr: reads back to the same double


def write_overlay(path: str | Path, parameters: Mapping[str, Any], *,
                  tuned_for: str | None = None, comments: Sequence[str] = ()) -> Path:
    """Write an overlay (values exactly, comments first); returns the path."""
    path = Path(path)
    tables: dict[str, dict[str, Any]] = {}
    for qualified, value in parameters.items():
        fmu, name = qualified.split(".", 1)
        tables.setdefault(fmu, {})[name] = value
    lines = [f"# {c}" if c else "#" for c in comments]
    if tuned_for is not None:
        lines += ["", f'tuned_for = "{controller_name(controller_mode(tuned_for))}"']
    for fmu, table in tables.items():
        lines += ["", f"[{fmu}]"]
        lines += [f"{name} = {_toml_value(v)}" for name, v in table.items()]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    tmp.replace(path)                      # never a half-written overlay
    return path


def check_overlay(scenario: Scenario, overlay: Overlay) -> None:
    """Every key of the overlay must be a parameter of one of the scenario's FMUs."""
    for qualified in overlay.parameters:
        fmu, name = qualified.split(".", 1)
        spec = scenario.fmus.get(fmu)
        var = spec.variables.get(name) if spec else None
        if var is None or var.causality != "parameter":
            known = ", ".join(scenario.fmus)
            raise ScenarioError(f"{overlay.path}: {qualified}: expected a parameter of one of"
                                f" the scenario's FMUs ({known})")
        if name == "mode":
            raise ScenarioError(f"{overlay.path}: {qualified}: choose the controller with"
                                " tuned_for or --controller, not in the parameter tables")


def overlay_parameters(overlays: Iterable[Overlay], controller: str | None) -> dict[str, Any]:
    """The values for a run of ``controller``: the unscoped overlays, then those tuned for it
    (later files win). ``controller`` None: the unscoped ones only."""
    out: dict[str, Any] = {}
    overlays = list(overlays)
    for o in overlays:
        if o.tuned_for is None:
            out.update(o.parameters)
    if controller is not None:
        name = controller_name(controller_mode(controller))
        for o in overlays:
            if o.tuned_for == name:
                out.update(o.parameters)
    return out


def scoped_controllers(overlays: Iterable[Overlay]) -> list[str]:
    """The controllers the overlays are tuned for, in CONTROLLERS order."""
    found = {o.tuned_for for o in overlays if o.tuned_for}
    return [c for c in CONTROLLERS if c in found]
