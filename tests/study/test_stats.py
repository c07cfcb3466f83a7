"""The statistics of the fair comparison (vsphs/study/stats.py): the bootstrap interval covers a known
mean at about its nominal rate, carries the spread of seeds as well as of plants, and a ranking
is stated only where two intervals separate."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vsphs.study.stats import (Interval, bootstrap_mean, bootstrap_paired_difference, ranking,
                               separated)


@pytest.mark.parametrize("draw", ["normal", "lognormal"])
def test_bootstrap_interval_covers_the_true_mean_at_about_the_nominal_rate(draw):
    """400 data sets of 12 plants (the fair comparison's held-out size) from a known
    distribution; the 95 % interval should contain the true mean at about its nominal rate.
    The percentile bootstrap of a mean undercovers at small n: for normal data its interval is
    about mean +- 1.96*sqrt((n-1)/n)*s/sqrt(n), whose coverage is P(|t_(n-1)| < 1.96*sqrt((n-1)/n))
    = 0.913 at n = 12 (computed below). For skewed data (lognormal, sigma = 0.5) it is lower:
    0.877 measured over 2000 other data sets (binomial sd 0.007). Bounds: those rates
    +- 3.5 binomial standard deviations of 400 trials (about 0.05)."""
    from scipy.stats import t as student
    rng = np.random.default_rng(2024 if draw == "normal" else 2025)
    n, trials = 12, 400
    if draw == "normal":
        data, true = rng.normal(3.0, 2.0, (trials, n)), 3.0
        expect = 2 * student.cdf(1.959964 * math.sqrt((n - 1) / n), n - 1) - 1
    else:
        data, true, expect = rng.lognormal(0.0, 0.5, (trials, n)), math.exp(0.125), 0.877
    hits = 0
    for i in range(trials):
        ci = bootstrap_mean(data[i], resamples=2000, seed=i)
        hits += ci.low <= true <= ci.high
    rate = hits / trials
    tol = 3.5 * math.sqrt(expect * (1 - expect) / trials)
    assert abs(rate - expect) <= tol, (rate, expect)


def test_interval_is_reproducible_from_its_seed_and_contains_the_mean():
    x = np.random.default_rng(1).normal(size=(3, 10))
    a = bootstrap_mean(x, seed=5)
    assert a == bootstrap_mean(x, seed=5)
    assert a.low < a.mean < a.high and a.mean == pytest.approx(x.mean(), rel=1e-15)
    assert (a.n_seeds, a.n_plants) == (3, 10)


def test_seed_spread_widens_the_interval():
    """The same plant effects, once with seeds that agree and once with seeds that differ by
    a shift: the second interval must be wider (the resampling of rows carries it)."""
    rng = np.random.default_rng(3)
    plants = rng.normal(0.0, 1.0, 12)
    same = np.tile(plants, (3, 1))
    apart = same + np.array([[-2.0], [0.0], [2.0]])
    w_same = bootstrap_mean(same, seed=1)
    w_apart = bootstrap_mean(apart, seed=1)
    assert (w_apart.high - w_apart.low) > 1.5 * (w_same.high - w_same.low)


@pytest.mark.parametrize("bad, what", [
    ([[1.0, float("nan")]], "NaN"),
    (np.zeros((0, 3)), "expected"),
])
def test_bad_values_are_refused_by_name(bad, what):
    with pytest.raises(ValueError, match=what):
        bootstrap_mean(bad)


def test_separation_and_ranking_claim_only_separated_pairs():
    a = Interval(1.0, 0.9, 1.1, 0.95, 3, 12)
    b = Interval(1.3, 1.15, 1.45, 0.95, 3, 12)   # separates from a
    c = Interval(1.2, 1.05, 1.35, 0.95, 3, 12)   # overlaps a (1.05 < 1.1) and b
    assert separated(a, b) == -1 and separated(b, a) == 1
    assert separated(a, c) == 0 and separated(c, b) == 0
    assert ranking({"B": b, "A": a, "C": c}) == ["A ~ C", "A < B", "C ~ B"]
    # touching intervals are not separated
    d = Interval(1.3, 1.1, 1.5, 0.95, 3, 12)
    assert separated(a, d) == 0


def test_paired_difference_sees_through_the_common_plant_spread():
    """Two controllers on the same 12 plants: b = a + 0.1 with small noise, while the plants
    spread by 1. The two means' own intervals overlap (each carries the plant spread), the
    paired difference's interval is narrow, excludes 0, and contains the true -0.1."""
    rng = np.random.default_rng(7)
    plants = rng.normal(2.0, 1.0, 12)
    a = np.tile(plants, (3, 1)) + rng.normal(0.0, 0.01, (3, 12))
    b = np.tile(plants, (3, 1)) + 0.1 + rng.normal(0.0, 0.01, (3, 12))
    assert separated(bootstrap_mean(a, seed=1), bootstrap_mean(b, seed=2)) == 0
    d = bootstrap_paired_difference(a, b, seed=3)
    assert d.high < 0.0 and d.low <= -0.1 <= d.high and d.high - d.low < 0.05
    assert d.mean == pytest.approx(a.mean() - b.mean(), rel=1e-12)


def test_paired_difference_covers_the_true_difference_at_about_the_nominal_rate():
    """400 data sets of 12 paired plants (one seed each) whose per-plant differences are normal
    (mean 0.2, sd 0.3): the 95 % interval of the paired difference should cover 0.2 at the
    percentile bootstrap's rate for a mean of 12 normal values, 0.913 (the test above), within
    3.5 binomial standard deviations."""
    from scipy.stats import t as student
    rng = np.random.default_rng(11)
    n, trials, hits = 12, 400, 0
    for i in range(trials):
        plants = rng.normal(1.0, 1.0, n)
        a = plants + rng.normal(0.2, 0.3, n)
        hits += (lambda d: d.low <= 0.2 <= d.high)(
            bootstrap_paired_difference(a, plants, resamples=2000, seed=i))
    expect = 2 * student.cdf(1.959964 * math.sqrt((n - 1) / n), n - 1) - 1
    rate = hits / trials
    assert abs(rate - expect) <= 3.5 * math.sqrt(expect * (1 - expect) / trials), (rate, expect)


def test_paired_difference_refuses_different_plants():
    with pytest.raises(ValueError, match="same plants"):
        bootstrap_paired_difference(np.ones((3, 12)), np.ones((3, 11)))
