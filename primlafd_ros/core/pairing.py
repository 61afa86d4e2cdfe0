"""Common random poses (issue 33): a candidate is judged on the poses the start met, so that the
optimiser sees differences, not pose luck.

With ``pairing: common`` (the default preset; :class:`.training_config.TrainingConfig`) the first
``start_iterations`` iterations run the demonstration start, each trial on a pose of its own:
these poses are the *pool*, and the start's objective J_s(p) and success on each are known. Every
later candidate runs its trials on poses of the pool, and the optimiser is told its paired
difference

    D = sum_t w_t (J(p_t) - J_s(p_t)),     sum_t w_t = 1

instead of its mean J. The simulator and a seeded real cell repeat a pose exactly, so the pose's
difficulty cancels out of D: one 2-trial iteration's success differs from the start's only where
a candidate seats a pose the start failed, or fails one it seated (the sd of an unpaired
2-trial success rate, ~0.3 at 85 %, against a 0.15 gap, is what kept the start unbeaten).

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

    def difference(self, seeds: list[int], objectives: list[float], weights: list[float]) -> float:
        """D: the weighted paired difference of a candidate's objectives to the start's."""
        return float(sum(w * (j - self.objective[s]) for s, j, w in zip(seeds, objectives, weights)))
