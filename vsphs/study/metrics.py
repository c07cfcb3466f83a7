"""Tracking metrics of docs/metrics.md, in degrees, and the pump energy."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..engine.errors import VsphsError

from ..engine.results import Result
from .paper import DEFAULT_ENERGY, DEFAULT_ERROR

__all__ = ["Metrics", "NoMetrics", "tracking_error", "compute_metrics", "metrics_of",
           "has_metrics"]

_DEG = 180.0 / math.pi


@dataclass(frozen=True)
class Metrics:
    """M_e = max|e|, mu_e = mean(e), sigma_e = population std of e, over the window [deg]."""

    M_e: float
    mu_e: float
    sigma_e: float
    samples: int
    window: tuple[float, float]
    energy: float | None = None        # J, at the end of the run
    completed: bool = True

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def tracking_error(data: np.ndarray, reference: str, actual: str) -> np.ndarray:
    """e = reference - actual, converted from rad to degrees."""
    return (np.asarray(data[reference], dtype=float) - np.asarray(data[actual], dtype=float)) * _DEG


def compute_metrics(time: np.ndarray, error_deg: np.ndarray, window: tuple[float, float],
                    energy: float | None = None, completed: bool = True) -> Metrics:
    """Metrics of the samples with window[0] <= t <= window[1] (with a 1e-9 s allowance)."""
    a, b = window
    sel = (time >= a - 1e-9) & (time <= b + 1e-9)
    e = np.asarray(error_deg, dtype=float)[sel]
    if e.size == 0:
        nan = float("nan")
        return Metrics(nan, nan, nan, 0, (a, b), energy, completed)
    mu = float(np.mean(e))
    sigma = float(np.sqrt(np.mean((e - mu) ** 2)))
    return Metrics(M_e=float(np.max(np.abs(e))), mu_e=mu, sigma_e=sigma, samples=int(e.size),
                   window=(float(a), float(b)), energy=energy, completed=completed)


class NoMetrics(VsphsError, KeyError):
    """The result lacks the signals the paper's metrics need."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "no metrics"


def _error_pair(result: Result) -> tuple[str, str] | None:
    pair = result.metric_error or DEFAULT_ERROR
    return pair if all(c in result for c in pair) else None


def has_metrics(result: Result) -> bool:
    """Whether the paper's metrics apply: the result has its error pair's signals."""
    return _error_pair(result) is not None


def metrics_of(result: Result) -> Metrics:
    """The scenario's metrics for a result: its [metrics] error pair over its metric_window
    (default ``reference.angle_ref`` - ``plant.angle``), energy = last ``metrics.energy``.
    Raises NoMetrics when the result lacks those signals."""
    pair = _error_pair(result)
    if pair is None:
        wanted = result.metric_error or DEFAULT_ERROR
        missing = [c for c in wanted if c not in result]
        raise NoMetrics(f"the result of {result.scenario} has no column"
                        f" {', '.join(repr(c) for c in missing)}: the tracking metrics need"
                        " [metrics] error = [\"fmu.reference\", \"fmu.actual\"] naming"
                        " recorded signals")
    ref, act = pair
    window = result.metric_window or (result.start_time, result.stop_time)
    energy_col = result.metric_energy
    if energy_col is None and DEFAULT_ENERGY in result:
        energy_col = DEFAULT_ENERGY
    energy = None
    if energy_col is not None and energy_col in result and len(result.data):
        energy = float(result[energy_col][-1])
    return compute_metrics(result.time, tracking_error(result.data, ref, act), window, energy,
                           result.completed)
