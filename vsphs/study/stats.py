"""Statistics of the fair comparison: percentile-bootstrap confidence intervals of a mean over a
crossed design (tuning seeds x held-out plants), of the difference of two such means on the same
plants (paired), and a ranking stated only where intervals separate (or a paired difference's
interval excludes 0). numpy only; every resampling draws from a seeded
``numpy.random.Generator``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

__all__ = ["Interval", "bootstrap_mean", "bootstrap_paired_difference", "ranking", "separated"]


@dataclass(frozen=True)
class Interval:
    """A mean and its confidence interval [low, high] at ``level``."""

    mean: float
    low: float
    high: float
    level: float
    n_seeds: int
    n_plants: int

    def text(self, digits: int = 4) -> str:
        return (f"{self.mean:.{digits}g} [{self.low:.{digits}g}, {self.high:.{digits}g}]")


def _checked(values, name: str) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.size == 0:
        raise ValueError(f"{name} of shape {x.shape}: expected (seeds, plants) with both >= 1")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contain NaN or inf: expected the metrics of completed runs")
    return x


def _check_options(level: float, resamples: int) -> None:
    if not 0.0 < level < 1.0:
        raise ValueError(f"level = {level}: expected a number in (0, 1)")
    if resamples < 100:
        raise ValueError(f"resamples = {resamples}: expected >= 100")


def bootstrap_mean(values: np.ndarray | Sequence[Sequence[float]], *, resamples: int = 10000,
                   level: float = 0.95, seed: int = 0) -> Interval:
    """Percentile-bootstrap interval of the grand mean of ``values[seed, plant]``.

    Each resample draws the seeds (rows) and the plants (columns) with replacement,
    independently, and takes the mean of the resampled matrix, so that the interval carries
    both sources of spread: which tuning run (seed) a controller's gains came from and which
    plant it met. A 1-D array is one seed. NaN is refused (a failed run has no metric)."""
    x = _checked(values, "values")
    _check_options(level, resamples)
    s, p = x.shape
    rng = np.random.default_rng(seed)
    means = np.empty(resamples)
    chunk = max(1, 2_000_000 // (s * p))    # resamples per vectorized batch (memory bound)
    for b0 in range(0, resamples, chunk):
        b = min(chunk, resamples - b0)
        rows = rng.integers(0, s, size=(b, s))
        cols = rng.integers(0, p, size=(b, p))
        means[b0:b0 + b] = x[rows[:, :, None], cols[:, None, :]].mean(axis=(1, 2))
    alpha = (1.0 - level) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    return Interval(float(x.mean()), float(low), float(high), level, s, p)


def bootstrap_paired_difference(a: np.ndarray | Sequence[Sequence[float]],
                                b: np.ndarray | Sequence[Sequence[float]], *,
                                resamples: int = 10000, level: float = 0.95,
                                seed: int = 0) -> Interval:
    """Percentile-bootstrap interval of mean(a) - mean(b), where ``a[seed, plant]`` and
    ``b[seed, plant]`` are two controllers' metrics on the same plants (columns).

    Each resample draws one set of plants with replacement for both (the pairing: a plant that
    is hard for one controller is hard for the other, and that common part cancels in the
    difference) and each controller's seeds independently (its tuning runs are its own). So the
    interval is of the difference a user of the procedure would see on plants from the same
    distribution; it excludes 0 where the data rank the two."""
    x, y = _checked(a, "a"), _checked(b, "b")
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"a has {x.shape[1]} plants and b {y.shape[1]}: expected the same plants")
    _check_options(level, resamples)
    sa, p = x.shape
    sb = y.shape[0]
    rng = np.random.default_rng(seed)
    diffs = np.empty(resamples)
    chunk = max(1, 2_000_000 // (max(sa, sb) * p))
    for b0 in range(0, resamples, chunk):
        n = min(chunk, resamples - b0)
        cols = rng.integers(0, p, size=(n, p))
        ra = rng.integers(0, sa, size=(n, sa))
        rb = rng.integers(0, sb, size=(n, sb))
        diffs[b0:b0 + n] = (x[ra[:, :, None], cols[:, None, :]].mean(axis=(1, 2))
                            - y[rb[:, :, None], cols[:, None, :]].mean(axis=(1, 2)))
    alpha = (1.0 - level) / 2.0
    low, high = np.quantile(diffs, [alpha, 1.0 - alpha])
    return Interval(float(x.mean() - y.mean()), float(low), float(high), level, sa + sb, p)


def separated(a: Interval, b: Interval) -> int:
    """-1 if a's interval lies wholly below b's, 1 if wholly above, 0 if they overlap."""
    if a.high < b.low:
        return -1
    if b.high < a.low:
        return 1
    return 0


def ranking(intervals: Mapping[str, Interval]) -> list[str]:
    """Statements "A < B" (lower is better) for every pair whose intervals separate, and
    "A ~ B" for every pair whose intervals overlap (no ranking claimed), ordered by mean."""
    names = sorted(intervals, key=lambda n: intervals[n].mean)
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            out.append(f"{a} < {b}" if separated(intervals[a], intervals[b]) == -1
                       else f"{a} ~ {b}")
    return out
