"""Common random poses (issue 33): a candidate is judged on the poses the start met, so that the
optimiser sees differences, not pose luck.

Opt-in (``--pairing common``); not the default preset's: measured at run seed 30 (80 trials, 40
evaluation poses per task) it named 3 skills other than the start, round 39 vs 38 and
hexadecagon 40 vs 40 of 40, and rj45 23 vs 29 — a pool of 16 poses with one failure of the start
let a candidate that won that pose and kept 4 checked seats pass for better (BENCHMARKS).

With ``pairing: common`` (:class:`.training_config.TrainingConfig`) the first
``start_iterations`` iterations run the demonstration start, each trial on a pose of its own:
these poses are the *pool*, and the start's objective J_s(p) and success on each are known. Every
later candidate runs its trials on poses of the pool, and the optimiser is told its paired
difference in success

    D = sum_t w_t (s(p_t) - s_start(p_t)),     sum_t w_t = 1,  s in {0, 1}

instead of its mean J. The simulator and a seeded real cell repeat a pose exactly, so the pose's
difficulty cancels out of D: a candidate differs from the start only where it seats a pose the
start failed, or fails one it seated (the sd of an unpaired 2-trial success rate, ~0.3 at 85 %,
against a 0.15 gap, is what kept the start unbeaten). Success, not J: paired LfD J differences
on poses both seat vary by +-30 with the trajectory (eq. 8 scores every state), more than a
fixed failure's bonus at its stratum's weight (100 / 16): measured, round at run seed 30, the
J-paired optimiser named a skill that seats 2 poses more and 3 fewer than the start.

A pool where the start seated every pose shows nothing to learn from (measured: 16 of 16 for
triangle and parallelogram at run seed 30, whose starts seat 85-90 %): it grows by one start
iteration at a time, up to ``max_start_iterations`` (twice the share), until the start fails
once; then it is closed.

The last ``racing_iterations`` iterations re-run the incumbent (the best GP mean of D) on the
pool's next poses, so a candidate that won one failure pose must also keep the start's seats
on further poses before it is trusted (:class:`.training_loop.Training`).

The poses are *stratified* by the start's outcome: with T >= 2 trials and failures and
successes both in the pool, trial 0 meets one of the start's failures and the others its
successes (each stratum cycled in order), weighted by the strata's shares of the pool (w_0 =
the pool's failure share), so D estimates the difference over the whole pool without bias while
every candidate is tried where the start fails. Otherwise the trials cycle through the pool,
equally weighted. The start itself is told D = 0.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Pool:
    """The start's poses: ``seeds`` in the order run, its objective and success on each."""

    seeds: tuple[int, ...]
    objective: dict
    success: dict

    @classmethod
    def from_trials(cls, trials: list[dict]) -> "Pool":
        """From the start iterations' trial records (``seed``, ``objective``, ``success``)."""
        if not trials:
            raise ValueError("a pose pool needs the start's trials")
        return cls(tuple(int(t["seed"]) for t in trials), {int(t["seed"]): float(t["objective"]) for t in trials},
                   {int(t["seed"]): bool(t["success"]) for t in trials})

    @property
    def failures(self) -> list[int]:
        return [s for s in self.seeds if not self.success[s]]

    @property
    def successes(self) -> list[int]:
        return [s for s in self.seeds if self.success[s]]

    def draw(self, m: int, trials: int) -> tuple[list[int], list[float]]:
        """(seeds, weights) of the ``m``-th paired iteration (0-based) with ``trials`` trials."""
        f, s = self.failures, self.successes
        if trials >= 2 and f and s:
            share = len(f) / len(self.seeds)
            rest = trials - 1
            seeds = [f[m % len(f)]] + [s[(m * rest + k) % len(s)] for k in range(rest)]
            return seeds, [share] + [(1.0 - share) / rest] * rest
        n = len(self.seeds)
        return [self.seeds[(m * trials + k) % n] for k in range(trials)], [1.0 / trials] * trials

    def difference(self, seeds: list[int], successes: list[bool], weights: list[float]) -> float:
        """D: the weighted paired difference of a candidate's successes to the start's."""
        return float(sum(w * (float(ok) - float(self.success[s])) for s, ok, w in zip(seeds, successes, weights)))
