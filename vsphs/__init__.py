"""vsphs: Python master for the co-simulation of a pump-controlled hydraulic actuator.

Layers, each using only those above it:

- :mod:`vsphs.engine`    the generic FMI co-simulation engine (knows nothing of the study):
  system description, FMU units, Gauss-Seidel/Jacobi, observers, events, :class:`Simulator`
- :mod:`vsphs.engine.results`   :class:`Result` (structured array + metadata), CSV via fmpy
- :mod:`vsphs.study.paper`     the paper's study: controllers, default step from Ts, metric and
  sweep specifications
- :mod:`vsphs.study.scenario`  TOML scenario -> validated :class:`Scenario` (an engine system
  description plus the study's parts)
- :mod:`vsphs.study.master`    :class:`System` (the engine's Simulator with the study's metadata)
- :mod:`vsphs.study.metrics`   docs/metrics.md metrics in degrees, pump energy
- :mod:`vsphs.study.report`    tables beside the paper's rig figures (docs/metrics.md)
- :mod:`vsphs.study.plots`     PNG figures
- :mod:`vsphs.study.sweep`     Monte Carlo sweeps on local processes or a Dask cluster
- :mod:`vsphs.cli.main`       ``python -m vsphs``
"""

from .engine import Simulator, SystemDescription
from .study.master import LogBook, SimulationError, System, simulate
from .study.metrics import Metrics, compute_metrics, metrics_of, tracking_error
from .engine.results import Result, read_result
from .study.scenario import CONTROLLERS, Scenario, ScenarioError, controller_mode, load_scenario

__all__ = [
    "CONTROLLERS", "LogBook", "Metrics", "Result", "Scenario", "ScenarioError",
    "SimulationError", "Simulator", "System", "SystemDescription", "compute_metrics", "controller_mode", "load_scenario",
    "metrics_of", "read_result", "simulate", "tracking_error",
]
