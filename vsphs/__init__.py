"""vsphs: Python master for the co-simulation of a pump-controlled hydraulic actuator.

Layers, each using only those above it:

- :mod:`vsphs.scenario`  TOML scenario -> validated :class:`Scenario` (checked against the FMUs)
- :mod:`vsphs.results`   :class:`Result` (structured array + metadata), CSV via fmpy
- :mod:`vsphs.master`    :class:`System` (extract once, reset, run), :class:`SimulationError`
- :mod:`vsphs.metrics`   docs/metrics.md metrics in degrees, pump energy
- :mod:`vsphs.report`    tables beside the paper's rig figures (docs/metrics.md)
- :mod:`vsphs.plots`     PNG figures
- :mod:`vsphs.sweep`     Monte Carlo sweeps on local processes or a Dask cluster
- :mod:`vsphs.cli`       ``python -m vsphs``
"""

from .master import LogBook, SimulationError, System, simulate
from .metrics import Metrics, compute_metrics, metrics_of, tracking_error
from .results import Result, read_result
from .scenario import CONTROLLERS, Scenario, ScenarioError, controller_mode, load_scenario

__all__ = [
    "CONTROLLERS", "LogBook", "Metrics", "Result", "Scenario", "ScenarioError",
    "SimulationError", "System", "compute_metrics", "controller_mode", "load_scenario",
    "metrics_of", "read_result", "simulate", "tracking_error",
]
