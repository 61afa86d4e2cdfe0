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

**Time to seat** (issue 45; ``paired_objective: seats_then_time``, the default's): once the start
seats nearly every pose, success leaves nothing for 80 trials to tell, but the time to seat is
measured on every seated trial, and paired on the same pose its noise is small. A trial both
the candidate and the start seated adds its relative gain in time (and, third, in the time its
contact force spent above ``FORCE_LIMIT``):

    D = sum_t w_t [ (s - s_start) + s s_start (TIME_WEIGHT g_t + FORCE_WEIGHT h_t) ],
    g_t = clip((t_start - t) / t_start, -1, 1),   h_t = clip(phi_start - phi, -1, 1) / 1 s

where t is the trial's duration (to the policy's seated call) and phi its seconds above
``FORCE_LIMIT``. TIME_WEIGHT = 0.5 < 1, so a seat lost or won on a trial outweighs any time
gained on it: seats first, then time, then force. A verified candidate then also counts when it
kept every seat and is *faster* (:meth:`Record.faster`): the median of t / t_start over the pool
seats it met at most ``FASTER``; the skill is the verified candidate with the most failures won,
then the lowest median ratio. The pool does not grow when the start failed nowhere in it (time
is there to learn from).

The poses are *stratified* by the start's outcome: with T >= 2 trials and failures and
successes both in the pool, trial 0 meets one of the start's failures and the others its
successes (each stratum cycled in order), weighted by the strata's shares of the pool (w_0 =
the pool's failure share), so D estimates the difference over the whole pool without bias while
every candidate is tried where the start fails. Otherwise the trials cycle through the pool,
equally weighted. The start itself is told D = 0.
"""
from __future__ import annotations

import statistics
from dataclasses import dataclass, field

import numpy as np

#: the paired objectives (:class:`.training_config.TrainingConfig` ``paired_objective``): the
#: difference in seats alone, or seats, then time to seat, then time above the force limit
PAIRED_OBJECTIVES = ("seats", "seats_then_time")
TIME_WEIGHT = 0.5       # of a seated pair's relative time gain g_t (< 1: a seat outweighs any time)
FORCE_WEIGHT = 0.05     # per second less above FORCE_LIMIT (1 s weighs as a 10 % time gain)
FORCE_LIMIT = 20.0      # N: contact force above this counts against a trial (the Intrinsic AI challenge's)
FASTER = 0.95           # a candidate is faster when its median paired time ratio is at most this


def time_above(times, forces, limit: float = FORCE_LIMIT) -> float:
    """Seconds the contact force's magnitude spent above ``limit`` N, from samples at ``times``
    (each sample holds until the next; the last adds nothing)."""
    t = np.asarray(times, dtype=float)
    if len(t) < 2:
        return 0.0
    f = np.linalg.norm(np.asarray(forces, dtype=float).reshape(len(t), -1), axis=1)
    return float(np.sum(np.diff(t)[f[:-1] > limit]))


def pair_gain(duration: float, start_duration: float, force_time: float | None = None,
              start_force_time: float | None = None) -> float:
    """TIME_WEIGHT g + FORCE_WEIGHT h of one trial both seated (module docstring)."""
    g = float(np.clip((start_duration - duration) / max(start_duration, 1e-9), -1.0, 1.0))
    h = 0.0 if force_time is None or start_force_time is None else float(np.clip(start_force_time - force_time, -1, 1))
    return TIME_WEIGHT * g + FORCE_WEIGHT * h


@dataclass(frozen=True)
class Pool:
    """The start's poses: ``seeds`` in the order run, its objective and success on each."""

    seeds: tuple[int, ...]
    objective: dict
    success: dict
    duration: dict = field(default_factory=dict)     # seed -> the start's duration, s (to its seated call)
    force_time: dict = field(default_factory=dict)   # seed -> the start's seconds above FORCE_LIMIT

    @classmethod
    def from_trials(cls, trials: list[dict]) -> "Pool":
        """From the start iterations' trial records (``seed``, ``objective``, ``success``, and
        ``duration_s``, ``force_time_s`` where recorded)."""
        if not trials:
            raise ValueError("a pose pool needs the start's trials")
        return cls(tuple(int(t["seed"]) for t in trials), {int(t["seed"]): float(t["objective"]) for t in trials},
                   {int(t["seed"]): bool(t["success"]) for t in trials},
                   {int(t["seed"]): float(t["duration_s"]) for t in trials if t.get("duration_s") is not None},
                   {int(t["seed"]): float(t["force_time_s"]) for t in trials if t.get("force_time_s") is not None})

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

    def difference(self, seeds: list[int], successes: list[bool], weights: list[float],
                   durations: list[float] | None = None, force_times: list | None = None) -> float:
        """D: the weighted paired difference of a candidate's successes to the start's; with
        ``durations`` (seats_then_time), plus the time (and force) gain on the poses both seated."""
        d = 0.0
        for k, (s, ok, w) in enumerate(zip(seeds, successes, weights)):
            d += w * (float(ok) - float(self.success[s]))
            if durations is not None and ok and self.success[s] and s in self.duration:
                f = None if force_times is None else force_times[k]
                d += w * pair_gain(durations[k], self.duration[s], f, self.force_time.get(s))
        return float(d)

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
    duration: dict = field(default_factory=dict)   # pool seed -> its duration there, s
    timed: bool = False                          # seats_then_time: being faster also counts (:meth:`faster`)

    def time_ratio(self, pool: Pool) -> float | None:
        """The median over the pool seats it kept of its duration / the start's; None if none is timed."""
        r = [self.duration[s] / pool.duration[s] for s, ok in self.met.items()
             if ok and pool.success[s] and s in self.duration and pool.duration.get(s, 0) > 0]
        return float(statistics.median(r)) if r else None

    def faster(self, pool: Pool) -> bool:
        """seats_then_time: its median paired time ratio over the seats met is at most ``FASTER``."""
        r = self.time_ratio(pool)
        return self.timed and r is not None and r <= FASTER

    def gains(self, pool: Pool) -> bool:
        """What makes it better than the start: a failure of the start won, or (timed) faster."""
        return bool(self.won(pool)) or self.faster(pool)

    def won(self, pool: Pool) -> list[int]:
        return [s for s, ok in self.met.items() if ok and not pool.success[s]]

    def lost(self, pool: Pool) -> list[int]:
        return [s for s, ok in self.met.items() if not ok and pool.success[s]]

    def untried_seats(self, pool: Pool) -> list[int]:
        return [s for s in pool.successes if s not in self.met]

    def promising(self, pool: Pool) -> bool:
        """Gains (:meth:`gains`) so far, lost none of the start's seats, some seats still to meet."""
        return self.gains(pool) and not self.lost(pool) and bool(self.untried_seats(pool))

    def verified(self, pool: Pool) -> bool:
        """Every pool seat of the start met and kept, and at least one of its failures won (or,
        timed, faster over them all)."""
        return self.gains(pool) and not self.lost(pool) and not self.untried_seats(pool)

    def rank(self, pool: Pool) -> tuple:
        """Better first: more failures won, then a lower median time ratio, then earlier."""
        r = self.time_ratio(pool) if self.timed else None
        return -len(self.won(pool)), 1.0 if r is None else r, self.iteration

    def summary(self, pool: Pool) -> dict:
        r = self.time_ratio(pool)
        return {"iteration": self.iteration, "met": len(self.met), "won": len(self.won(pool)),
                "lost": len(self.lost(pool)), "untried_seats": len(self.untried_seats(pool)),
                "time_ratio": None if r is None else round(r, 4), "verified": self.verified(pool)}


def records(iterations: list[dict], start_iterations: int, pool: Pool, timed: bool = False) -> dict[int, Record]:
    """Each candidate's :class:`Record` from a history's iterations after the pool's (a re-run
    counts for the iteration it re-ran, ``retest_of``); ``timed``: seats_then_time."""
    out: dict[int, Record] = {}
    for it in iterations[start_iterations:]:
        key = it.get("retest_of") or it["iteration"]
        rec = out.setdefault(key, Record(key, timed=timed))
        for t in it["trials"]:
            if int(t["seed"]) in pool.success:
                rec.met[int(t["seed"])] = bool(t["success"])
                if t.get("duration_s") is not None:
                    rec.duration[int(t["seed"])] = float(t["duration_s"])
    return out


def most_promising(recs: dict[int, Record], pool: Pool, current: int | None = None) -> Record | None:
    """The candidate to verify next: ``current`` (the one the race verified last; timed) while it
    is still promising — a time ratio moves with every seat met, and a race that changed horses
    on it spent its trials on candidates it never finished (measured, round run seed 40: three
    begun, none verified) — else the most failures won, then (timed) the lowest time ratio, then
    the fewest seats left, then the earliest."""
    if current is not None and current in recs and recs[current].promising(pool):
        return recs[current]
    cands = [r for r in recs.values() if r.promising(pool)]
    if not cands:
        return None
    return min(cands, key=lambda r: (r.rank(pool)[:2], len(r.untried_seats(pool)), r.iteration))


def select(recs: dict[int, Record], pool: Pool) -> int:
    """The learned skill's iteration: the verified candidate with the most failures won, then
    (timed) the lowest median time ratio, then the earliest; else 1 (the start)."""
    done = [r for r in recs.values() if r.verified(pool)]
    return min(done, key=lambda r: r.rank(pool)).iteration if done else 1
