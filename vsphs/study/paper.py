"""The study layer: what belongs to the paper's study (Nguyen & Ahn 2023) and not to the engine.

- the controllers compared (modes 1, 2, 3 of the controller FMU's Integer parameter ``mode``)
  and their names, the FMU instance that carries the choice (``controller``);
- the default macro step: the FMUs' parameter ``Ts`` (the controller's sample period) when a
  scenario gives no ``step``;
- the paper's metrics (tracking error e = reference - actual in degrees over a window) and
  which paper case a scenario reproduces (``paper_case``), with the rig figures (report.py);
- the Monte Carlo sweep specification ([sweep] table).

A scenario that uses none of these (the plant alone, instances named ref/ctl/pl, any other
FMI co-simulation FMU) is still a valid scenario: the engine runs it, and the study's parts
apply only where the signals they name exist.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

from ..engine.errors import UsageError
from ..engine.systemfile import default_experiment_step
from .enumerations import ControllerMode

__all__ = ["CONTROLLERS", "CONTROLLER_CHOICES", "CONTROLLER_INSTANCE", "DEFAULT_ERROR", "DEFAULT_ENERGY",
           "MetricsSpec", "PAPER_CASES", "PAPER_RIG", "StudyError", "SweepParameter", "SweepSpec",
           "controller_mode", "controller_name", "default_fmu_dir", "default_step", "needs_controller"]

# The command line's short names for the items of the controller FMU's enumeration type
# ControllerMode (fmu/controller/variables.def); their values (the modes) and long names are
# read from the FMU's modelDescription.xml (TypeDefinitions), so they cannot drift from it.
_CONTROLLER_SHORT_NAMES: dict[str, str] = {"deso": "DESO-OFRBC", "seso": "SESO-OFRBC",
                                           "pid": "VF-PID"}
_CONTROLLER_ENUMERATION = "ControllerMode"
#: paper_case -> controller -> (M_e, sigma_e) in degrees, measured on the rig (docs/metrics.md)
PAPER_RIG: dict[int, dict[str, tuple[float, float]]] = {
    1: {"pid": (1.0033, 0.1329), "seso": (0.9717, 0.1615), "deso": (0.8354, 0.0960)},
    2: {"pid": (1.2260, 0.1971), "seso": (1.1438, 0.2079), "deso": (1.0134, 0.1726)},
}
#: what --controller accepts: the short names and the modes
CONTROLLER_CHOICES = (*_CONTROLLER_SHORT_NAMES, *(str(m) for m in ControllerMode.ITEMS))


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


@functools.lru_cache(maxsize=8)
def _controller_items(fmu: Path) -> dict[str, int]:
    from fmpy import read_model_description
    if not fmu.is_file():
        raise FileNotFoundError(f"{fmu} not found: the controller names come from its"
                                f" {_CONTROLLER_ENUMERATION} enumeration; build it with `make fmus`")
    for t in read_model_description(str(fmu)).typeDefinitions:
        if t.name == _CONTROLLER_ENUMERATION and t.type == "Enumeration":
            return {item.name: int(item.value) for item in t.items}
    raise ValueError(f"{fmu}: no enumeration type {_CONTROLLER_ENUMERATION} in its"
                     " modelDescription.xml")


class _ControllerTable(Mapping[str, tuple[int, str]]):
    """short name -> (mode, long name); the paper's three controllers, the mode and long name
    from the controller FMU's ControllerMode enumeration (read on first use)."""

    def __getitem__(self, short: str) -> tuple[int, str]:
        long_name = _CONTROLLER_SHORT_NAMES[short]
        items = _controller_items(default_fmu_dir() / "vsphs_controller.fmu")
        if long_name not in items:
            raise KeyError(f"controller {short!r}: no item {long_name!r} in the controller FMU's"
                           f" {_CONTROLLER_ENUMERATION} (items: {', '.join(items)})")
        return items[long_name], long_name

    def __iter__(self) -> Iterator[str]:
        return iter(_CONTROLLER_SHORT_NAMES)

    def __len__(self) -> int:
        return len(_CONTROLLER_SHORT_NAMES)


#: short name -> (mode, long name); the paper's three controllers
CONTROLLERS: Mapping[str, tuple[int, str]] = _ControllerTable()
#: the FMU instance whose parameter ``mode`` chooses the controller
CONTROLLER_INSTANCE = "controller"
CONTROLLER_PARAMETER = "mode"
#: the shipped scenarios of the paper's two case studies
PAPER_CASES = ("case1_slow", "case2_fast")
#: the study's tracking error when a scenario's [metrics] does not name one
DEFAULT_ERROR = ("reference.angle_ref", "plant.angle")
DEFAULT_ENERGY = "plant.pump_energy"
#: the parameter whose value is the default macro step
STEP_PARAMETER = "Ts"


class StudyError(UsageError):
    """A study feature asked of a scenario that lacks what it needs."""


def controller_mode(choice: str | int) -> int:
    """Map "deso"/"seso"/"pid" (or 1/2/3, or the long names) to the controller's `mode`."""
    expected = (f"controller must be one of {', '.join(_CONTROLLER_SHORT_NAMES)} or"
                f" {', '.join(map(str, ControllerMode.ITEMS))}")
    if isinstance(choice, bool):
        raise ValueError(f"{expected}, not {choice!r}")
    if isinstance(choice, int):
        if choice in (mode for mode, _ in CONTROLLERS.values()):
            return choice
    else:
        key = str(choice).strip().lower()
        if key in CONTROLLERS:
            return CONTROLLERS[key][0]
        for mode, long_name in CONTROLLERS.values():
            if key in (str(mode), long_name.lower()):
                return mode
    raise ValueError(f"{expected}, not {choice!r}")


def controller_name(mode: int, long: bool = False) -> str:
    """The short (or long) name of a controller mode."""
    for short, (m, long_name) in CONTROLLERS.items():
        if m == mode:
            return long_name if long else short
    return f"mode{mode}"


def parse_controller_list(text: str) -> list[str]:
    """"deso,pid" -> ["deso", "pid"]; ValueError on an empty list, an unknown name or a
    repeated one."""
    items = [c.strip() for c in text.split(",")]
    if not any(items):
        raise ValueError(f"--controllers {text!r}: expected a comma-separated list of"
                         f" {', '.join(CONTROLLERS)}")
    out: list[str] = []
    for c in items:
        if not c:
            raise ValueError(f"--controllers {text!r}: empty name in the list")
        short = controller_name(controller_mode(c))
        if short in out:
            raise ValueError(f"--controllers {text!r}: {short} is listed twice")
        out.append(short)
    return out


def has_controller(fmus: Mapping[str, Any]) -> bool:
    ctrl = fmus.get(CONTROLLER_INSTANCE)
    return ctrl is not None and CONTROLLER_PARAMETER in ctrl.variables


def needs_controller(scenario: Any, command: str) -> None:
    """Raise StudyError, plainly, when ``command`` needs a controller instance the scenario
    does not have."""
    if not has_controller(scenario.fmus):
        raise StudyError(f"{scenario.path}: `{command}` compares the paper's controllers and"
                         f" needs an FMU instance named '{CONTROLLER_INSTANCE}' with an Integer"
                         f" parameter '{CONTROLLER_PARAMETER}'; this scenario has"
                         f" {', '.join(scenario.fmus)}. Use `vsphs run` for it.")


def default_step(fmus: Mapping[str, Any]) -> tuple[float | None, str | None]:
    """(the study's default macro step, None) or (None, why not): the common value of the
    FMUs' Real parameter ``Ts``, else the first FMU's DefaultExperiment stepSize."""
    candidates = {}
    for f in fmus.values():
        var = f.variables.get(STEP_PARAMETER)
        if var is not None and var.causality == "parameter" and var.type in ("Real", "Float64"):
            candidates[f.name] = float(f.start_value(STEP_PARAMETER))
    values = set(candidates.values())
    if len(values) == 1:
        return values.pop(), None
    if len(values) > 1:
        return None, f"missing, and the FMUs' Ts differ ({candidates}); give step"
    step, _ = default_experiment_step(fmus)
    if step is not None:
        return step, None
    return None, ("missing; expected the macro step in s (no FMU has a parameter Ts or a"
                  " DefaultExperiment stepSize)")


@dataclass(frozen=True)
class MetricsSpec:
    """The paper's metrics for a scenario: e = error[0] - error[1] in degrees over ``window``;
    ``energy`` is reported at the end of the run. ``error`` None: the study default
    (:data:`DEFAULT_ERROR`) where the scenario has those signals, else no metrics."""

    error: tuple[str, str] | None = None
    energy: str | None = None
    window: tuple[float, float] = (0.0, 0.0)
    paper_case: int | None = None


def resolve_metrics(metrics: MetricsSpec, available: Sequence[str]
                    ) -> tuple[tuple[str, str] | None, str | None]:
    """(error pair, energy) that apply to a result with columns ``available``: the named
    ones, else the study defaults when the result has them, else None."""
    error = metrics.error
    if error is None and all(c in available for c in DEFAULT_ERROR):
        error = DEFAULT_ERROR
    energy = metrics.energy
    if energy is None and DEFAULT_ENERGY in available:
        energy = DEFAULT_ENERGY
    return error, energy


@dataclass(frozen=True)
class SweepParameter:
    """One sampled parameter: ``kind`` "uniform" (a, b = low, high), "normal" (a, b = mean,
    standard deviation) or "scale" (nominal times a uniform factor on [a, b])."""

    name: str           # "fmu.variable"
    kind: str
    a: float
    b: float
    nominal: float      # the scenario's value (or the start value) without sampling


@dataclass(frozen=True)
class SweepSpec:
    """The [sweep] table: ``samples`` parameter sets drawn with ``seed`` (see vsphs.study.sweep)."""

    samples: int
    seed: int
    parameters: tuple[SweepParameter, ...]
    controllers: tuple[str, ...] = ("deso", "seso", "pid")


SWEEP_KINDS = ("uniform", "normal", "scale")


def finite_pair(pair: Any) -> bool:
    return (isinstance(pair, list) and len(pair) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                    for x in pair))
