"""vsphs: Python master for the co-simulation of a pump-controlled hydraulic actuator.

Layers, each using only those above it:

- :mod:`vsphs.engine`    the generic FMI co-simulation engine (knows nothing of the study):
  system description, FMU units, Gauss-Seidel/Jacobi, observers, events, :class:`Simulator`
- :mod:`vsphs.results`   :class:`Result` (structured array + metadata), CSV via fmpy
- :mod:`vsphs.study`     the paper's study: controllers, default step from Ts, metric and
  sweep specifications
- :mod:`vsphs.scenario`  TOML scenario -> validated :class:`Scenario` (an engine system
  description plus the study's parts)
- :mod:`vsphs.master`    :class:`System` (the engine's Simulator with the study's metadata)
- :mod:`vsphs.metrics`   docs/metrics.md metrics in degrees, pump energy
- :mod:`vsphs.report`    tables beside the paper's rig figures (docs/metrics.md)
- :mod:`vsphs.plots`     PNG figures
- :mod:`vsphs.sweep`     Monte Carlo sweeps on local processes or a Dask cluster
- :mod:`vsphs.cli`       ``python -m vsphs``
"""

from .engine import Simulator, SystemDescription
from .master import LogBook, SimulationError, System, simulate
from .metrics import Metrics, compute_metrics, metrics_of, tracking_error
from .results import Result, read_result
from .scenario import CONTROLLERS, Scenario, ScenarioError, controller_mode, load_scenario

__all__ = [
    "CONTROLLERS", "LogBook", "Metrics", "Result", "Scenario", "ScenarioError",
    "SimulationError", "Simulator", "System", "SystemDescription", "compute_metrics", "controller_mode", "load_scenario",
    "metrics_of", "read_result", "simulate", "tracking_error",
]
