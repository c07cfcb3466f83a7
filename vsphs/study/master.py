"""The study's master: :class:`System` is the engine's :class:`~vsphs.engine.Simulator` with
the study's metadata on each result (controller name, metric window and signals, paper case).
A system without the study (any FMI co-simulation FMU) runs in ``vsphs.engine.Simulator`` or
through ``vsphs.engine.simulate``.
"""

from __future__ import annotations

from typing import Any

from ..engine.description import Value
from ..engine.execution import Execution, Simulator
from ..engine.results import Result
from .paper import CONTROLLER_INSTANCE, CONTROLLER_PARAMETER, controller_name

__all__ = ["System", "simulate"]


class System(Simulator):
    """The FMUs of a scenario, extracted and instantiated once, ready to run repeatedly.

    Use as a context manager so that instances are always freed::

        with System(scenario) as system:
            result = system.run()
            other = system.run(parameters={"plant.load_mass": 15.0})
    """

    def new_result(self, ex: Execution, coupling: str, values: dict[str, dict[str, Value]]
                   ) -> Result:
        result = super().new_result(ex, coupling, values)
        sc = self.description
        mode = values.get(CONTROLLER_INSTANCE, {}).get(CONTROLLER_PARAMETER)
        result.controller = controller_name(int(mode)) if mode is not None else None
        metrics = getattr(sc, "metrics", None)
        if metrics is not None:
            result.metric_window = metrics.window
            result.metric_error = metrics.error
            result.metric_energy = metrics.energy
            result.paper_case = metrics.paper_case
        return result

    def finish_result(self, result: Result) -> None:
        from .limits import run_warnings
        sc = self.description
        result.warnings = list(getattr(sc, "limit_warnings", [])) \
            + (run_warnings(result, sc) if hasattr(sc, "metrics") else [])


def simulate(scenario: Any, **run_options: Any) -> Result:
    """Run a scenario once (System + run + close)."""
    with System(scenario) as system:
        return system.run(**run_options)
