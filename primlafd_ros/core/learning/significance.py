"""Statistics for judging the paper's claims over tasks x run seeds (the experiment's REPORT.md).

* :func:`t_interval` -- a cell's 95 % interval over run seeds (Student t, n - 1 degrees of freedom);
* :func:`sign_test` -- the paired, exact two-sided sign test on per-(task, seed) differences
  (ties dropped): it assumes nothing about the size or shape of the differences;
* :func:`bootstrap_interval` -- a percentile bootstrap interval of a statistic of the differences
  (mean, median), resampled with a fixed seed so that a report is reproducible.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import binomtest
from scipy.stats import t as student_t

ALPHA = 0.05


def t_interval(xs, level: float = 0.95) -> tuple[float | None, float | None]:
    """mean -+ t_{(1+level)/2, n-1} sd / sqrt(n); (None, None) with fewer than two values."""
    xs = [float(x) for x in xs if x is not None]
    if len(xs) < 2:
        return None, None
    m, sd = float(np.mean(xs)), float(np.std(xs, ddof=1))
    half = float(student_t.ppf((1 + level) / 2, len(xs) - 1)) * sd / math.sqrt(len(xs))
    return m - half, m + half


@dataclass(frozen=True)
class SignTest:
    better: int        # pairs where the first method is better
    worse: int
    ties: int
    p: float           # exact two-sided binomial p on better vs worse (1.0 with no untied pair)

    def verdict(self, alpha: float = ALPHA) -> str:
        """``better`` / ``worse`` where p < alpha, else ``no difference shown``."""
        if self.p < alpha:
            return "better" if self.better > self.worse else "worse"
        return "no difference shown"

    def describe(self) -> str:
        return f"{self.better} better, {self.worse} worse, {self.ties} tied, sign test p = {self.p:.3g}"


def sign_test(diffs, tol: float = 1e-12) -> SignTest:
    """Paired sign test; ``diffs`` > 0 means the first method is better on that pair."""
    d = np.asarray([float(x) for x in diffs], dtype=float)
    better, worse = int(np.sum(d > tol)), int(np.sum(d < -tol))
    ties = int(d.size - better - worse)
    n = better + worse
    if n == 0:
        return SignTest(better, worse, ties, 1.0)
    return SignTest(better, worse, ties, float(binomtest(better, n, 0.5).pvalue))


def bootstrap_interval(values, statistic=np.mean, level: float = 0.95, resamples: int = 10_000,
                       seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over ``values`` (resampled with replacement)."""
    v = np.asarray([float(x) for x in values], dtype=float)
    if v.size == 0:
        raise ValueError("bootstrap of no values")
    rng = np.random.default_rng(seed)
    stats = statistic(v[rng.integers(0, v.size, size=(resamples, v.size))], axis=1)
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)
