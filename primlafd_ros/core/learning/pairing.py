"""Common random poses (issue 33): a candidate is judged on the poses the start met, so that the
optimiser sees differences, not pose luck.

The default preset's (``--pairing fresh`` turns it off; the paper preset never pairs). A first
version named the best GP mean of D the skill: measured at run seed 30 it named an rj45 skill
worse than its start (23 vs 29 of 40), hence the verification below.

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

The last ``racing_iterations`` iterations *verify* (:class:`Record`): each re-runs the most
promising candidate — one that has seated a pose the start failed and failed none the start
seated — on the pool seats it has not met yet (:meth:`Pool.draw_seats`); the learned skill is a
*verified* candidate (every pool seat of the start met and kept, at least one of its failures
won; the most wins), else the start (:func:`select`). A candidate that loses one seat is out. A
pool of 16 poses with one failure let the GP's best mean of D (the rule before) name an rj45
candidate that had won that pose and kept 4 checked seats: 23 against the start's 29 of 40
fresh poses (run seed 30, the winner's curse); verified, it would have had to keep all 15.

The poses are *stratified* by the start's outcome: with T >= 2 trials and failures and
successes both in the pool, trial 0 meets one of the start's failures and the others its
successes (each stratum cycled in order), weighted by the strata's shares of the pool (w_0 =
the pool's failure share), so D estimates the difference over the whole pool without bias while
every candidate is tried where the start fails. Otherwise the trials cycle through the pool,
equally weighted. The start itself is told D = 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field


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

    @classmethod
    def from_history(cls, history: dict) -> "Pool":
        """From a common-pairing training's ``history.json``: its first ``start_iterations``' trials."""
        return cls.from_trials([t for it in history["iterations"][:history["start_iterations"]] for t in it["trials"]])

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

    def draw_seats(self, record: "Record", trials: int) -> tuple[list[int], list[float]]:
        """(seeds, weights) of a verifying iteration: the start's pool seats ``record`` has not met,
        the start's hardest first (lowest J: where a candidate near it is likeliest to lose one, so
        a bad candidate is out early and the race's budget goes to the next), then (all met) the
        start's failures and seats cycled. Each seat trial weighs its stratum's share over
        ``trials`` (as :meth:`draw`), so a lost seat tells D < 0."""
        todo = sorted(record.untried_seats(self), key=lambda s: (self.objective[s], self.seeds.index(s)))
        rest = [s for s in self.failures + self.successes if s not in todo]
        seeds = (todo + rest * trials)[:trials]
        share = len(self.failures) / len(self.seeds)
        return seeds, [(share if not self.success[s] else 1.0 - share) / trials for s in seeds]


@dataclass
class Record:
    """A candidate's paired record: every pool pose it met, over its own iteration and the ones
    that re-ran it (a simulated or seeded pose repeats, so one outcome per pose)."""

    iteration: int                               # the candidate's own iteration (1-based)
    met: dict = field(default_factory=dict)      # pool seed -> seated

    def won(self, pool: Pool) -> list[int]:
        return [s for s, ok in self.met.items() if ok and not pool.success[s]]

    def lost(self, pool: Pool) -> list[int]:
        return [s for s, ok in self.met.items() if not ok and pool.success[s]]

    def untried_seats(self, pool: Pool) -> list[int]:
        return [s for s in pool.successes if s not in self.met]

    def promising(self, pool: Pool) -> bool:
        """Won a failure of the start, lost none of its seats, some seats still to meet."""
        return bool(self.won(pool)) and not self.lost(pool) and bool(self.untried_seats(pool))

    def verified(self, pool: Pool) -> bool:
        """Every pool seat of the start met and kept, and at least one of its failures won."""
        return bool(self.won(pool)) and not self.lost(pool) and not self.untried_seats(pool)

    def summary(self, pool: Pool) -> dict:
        return {"iteration": self.iteration, "met": len(self.met), "won": len(self.won(pool)),
                "lost": len(self.lost(pool)), "untried_seats": len(self.untried_seats(pool)),
                "verified": self.verified(pool)}


def records(iterations: list[dict], start_iterations: int, pool: Pool) -> dict[int, Record]:
    """Each candidate's :class:`Record` from a history's iterations after the pool's (a re-run
    counts for the iteration it re-ran, ``retest_of``)."""
    out: dict[int, Record] = {}
    for it in iterations[start_iterations:]:
        key = it.get("retest_of") or it["iteration"]
        rec = out.setdefault(key, Record(key))
        for t in it["trials"]:
            if int(t["seed"]) in pool.success:
                rec.met[int(t["seed"])] = bool(t["success"])
    return out


def most_promising(recs: dict[int, Record], pool: Pool) -> Record | None:
    """The candidate to verify next: the most failures won, then the fewest seats left, then the earliest."""
    cands = [r for r in recs.values() if r.promising(pool)]
    return min(cands, key=lambda r: (-len(r.won(pool)), len(r.untried_seats(pool)), r.iteration)) if cands else None


def select(recs: dict[int, Record], pool: Pool) -> int:
    """The learned skill's iteration: the verified candidate with the most failures won (the
    earliest of a tie), else 1 (the start)."""
    done = [r for r in recs.values() if r.verified(pool)]
    return min(done, key=lambda r: (-len(r.won(pool)), r.iteration)).iteration if done else 1
