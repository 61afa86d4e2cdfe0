"""The statistics behind REPORT.md: intervals, the paired sign test, the bootstrap, and the
verdicts the experiment's claims get from them (on made-up tables whose answer is known)."""
from __future__ import annotations

import numpy as np
import pytest

from primlafd_ros.core.learning.significance import bootstrap_interval, sign_test, t_interval
from primlafd_ros.learning.experiment import FAILS, HOLDS, NOT_SHOWN, Cell, ExperimentConfig, claims


def test_t_interval_is_the_textbook_one():
    lo, hi = t_interval([0.8, 0.9, 0.85])
    # mean 0.85, sd 0.05, t(0.975, 2) = 4.303
    assert (lo, hi) == pytest.approx((0.85 - 4.303 * 0.05 / 3 ** 0.5, 0.85 + 4.303 * 0.05 / 3 ** 0.5), abs=1e-3)
    assert t_interval([0.5]) == (None, None) and t_interval([0.5, None]) == (None, None)


def test_sign_test_exact_p_and_ties():
    t = sign_test([1, 1, 1, 1, 1, 1, 0, -1])
    assert (t.better, t.worse, t.ties) == (6, 1, 1)
    assert t.p == pytest.approx(2 * 8 / 128)           # P(X >= 6 | 7, 0.5), two-sided = 16/128
    assert t.verdict() == "no difference shown"
    assert sign_test([1] * 10).verdict() == "better" and sign_test([-1] * 10).verdict() == "worse"
    assert sign_test([0, 0, 0]).p == 1.0


def test_bootstrap_is_reproducible_and_covers_the_statistic():
    v = np.arange(20.0)
    assert bootstrap_interval(v) == bootstrap_interval(v)
    lo, hi = bootstrap_interval(v)
    assert lo < v.mean() < hi and hi - lo < 10
    with pytest.raises(ValueError):
        bootstrap_interval([])


def _cells(cfg, lfd, time):
    """(firsts, rates) per task per seed for LfD and Time; Full/NoSim copies of LfD."""
    cs = {}
    for t in cfg.tasks:
        for m, (f, r) in (("lfd", lfd), ("time", time), ("full", lfd), ("nosim", lfd)):
            cs[("default", m, t)] = Cell("default", m, t, [f] * len(cfg.seeds), [r] * len(cfg.seeds), cfg.iterations)
    return cs


@pytest.mark.parametrize("lfd,time,verdict", [
    ((2, 0.9), (10, 0.5), HOLDS),             # better in both metrics on all 24 pairs
    ((2, 0.5), (10, 0.5), NOT_SHOWN),         # fewer iterations, success tied: 'both metrics' not shown
    ((10, 0.5), (2, 0.9), FAILS),             # worse
    ((None, 0.0), (None, 0.0), NOT_SHOWN),    # all tied
])
def test_claim_verdicts_follow_the_stated_rule(lfd, time, verdict):
    cfg = ExperimentConfig(tasks=("round", "triangle", "parallelogram", "rectangle", "hexadecagon", "ellipse",
                                  "rj45", "waterproof"), presets=("default",), seeds=(0, 1, 2)).validated()
    got = {c["claim"]: c for c in claims(cfg, _cells(cfg, lfd, time), "default")}
    c = got["LfD beats Time on almost all tasks in both metrics"]
    assert c["verdict"] == verdict, c
    assert "sign test" in c["rule"] and "(8 x 3 pairs)" in c["rule"]


def test_full_adapts_in_ten_holds_only_on_runs_that_succeeded():
    """A short run whose Full never succeeds (none counted as iterations + 1 = 3) does not 'adapt
    in <= 10 iterations'; one whose Full succeeds at iteration 2 everywhere does."""
    tasks = ("round", "triangle", "parallelogram", "rectangle")
    cfg = ExperimentConfig(tasks=tasks, presets=("default",), seeds=(0, 1, 2), iterations=2, L=1).validated()
    claim = "Full adapts in as few as 15 iterations on average (target here: median <= 10)"
    never = {c["claim"]: c for c in claims(cfg, _cells(cfg, (None, 0.0), (None, 0.0)), "default")}[claim]
    assert never["verdict"] == NOT_SHOWN and "no run succeeded" in never["evidence"], never
    fast = {c["claim"]: c for c in claims(cfg, _cells(cfg, (2, 0.9), (2, 0.9)), "default")}[claim]
    assert fast["verdict"] == HOLDS, fast
    slow = ExperimentConfig(tasks=tasks, presets=("default",), seeds=(0, 1, 2), iterations=40, L=1).validated()
    late = {c["claim"]: c for c in claims(slow, _cells(slow, (None, 0.0), (None, 0.0)), "default")}[claim]
    assert late["verdict"] == FAILS, late


def test_the_table_gives_each_cell_its_mean_sd_and_95_percent_interval_over_seeds(tmp_path):
    import csv
    from primlafd_ros.learning.experiment import write_table
    cfg = ExperimentConfig(tasks=("round", "triangle"), presets=("default",), seeds=(0, 1, 2), L=1).validated()
    cs = _cells(cfg, (2, 0.9), (10, 0.5))
    cs[("default", "lfd", "round")] = Cell("default", "lfd", "round", [1, 3, None], [0.8, 0.9, 1.0], cfg.iterations)
    md, path = write_table(cfg, cs, tmp_path)
    text = open(md).read()
    assert "95 % interval over the 3 seeds" in text
    # mean ± sd over the seeds with a success (★: how many without), then the interval row
    assert "| round | 10.0 ± 0.0 / 50 % ± 0 | 2.0 ± 1.4 (1★) / 90 % ± 10 |" in text
    assert "| round | 10-10 / 50-50 % | 1-41 / 65-100 % |" in text
    row = next(r for r in csv.DictReader(open(path)) if (r["method"], r["task"]) == ("LfD", "round"))
    lo, hi = t_interval([1, 3, 41])                          # none counted as iterations + 1
    assert float(row["first_success_ci95_low"]) == pytest.approx(lo, abs=0.01)
    assert float(row["first_success_ci95_high"]) == pytest.approx(hi, abs=0.01)
    rlo, rhi = t_interval([0.8, 0.9, 1.0])
    assert float(row["success_rate_ci95_low"]) == pytest.approx(rlo, abs=1e-4)
    assert float(row["success_rate_ci95_high"]) == pytest.approx(min(1.0, rhi), abs=1e-4)
    assert row["first_success_per_seed"] == "1 3 *" and row["runs_without_success"] == "1"


def test_bootstrap_interval_is_the_level_s_central_percentiles():
    """The bootstrap of a mean is ~normal with sd = sd(values, ddof 0) / sqrt(n): for 0..19 that is
    1.289, so the 95 % interval is 9.5 -+ 2.53 and the 50 % one 9.5 -+ 0.87 (quantiles of 10,000
    resamples: within 0.15)."""
    v = np.arange(20.0)
    sd = v.std() / np.sqrt(v.size)
    for level, z in [(0.95, 1.959964), (0.5, 0.674490)]:
        lo, hi = bootstrap_interval(v, level=level)
        assert lo == pytest.approx(9.5 - z * sd, abs=0.15) and hi == pytest.approx(9.5 + z * sd, abs=0.15), level
