"""Hole-pose seeds, kept apart by purpose so that evaluation never sees a training pose.

| purpose                         | seeds                                              |
|---------------------------------|----------------------------------------------------|
| hand checks (``evaluate``)      | 0 - 9,999 (the experts were checked on 0-19)       |
| demonstrations                  | 10,000 - 999,999 (10,000 + k)                      |
| training trials of run seed s   | 1,000,000 + 10,000 s + (iteration - 1) T + trial   |
| evaluation of run seed s        | 2,000,000 + 10,000 s + i                           |

A run seed s is in [0, 99]; a run holds at most 10,000 training trials and 10,000 evaluations.
Evaluation poses depend only on the run seed, so methods trained with the same run seed are
compared on the same 20 poses.
"""
from __future__ import annotations

DEMONSTRATION_BASE = 10_000
TRAINING_BASE = 1_000_000
EVALUATION_BASE = 2_000_000
BLOCK = 10_000
MAX_RUN_SEED = 99


def check_run_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_RUN_SEED:
        raise ValueError(f"run seed must be an integer in [0, {MAX_RUN_SEED}], got {seed!r}")
    return seed


def training_seed(run_seed: int, iteration: int, trial: int, trials_per_iteration: int) -> int:
    """Seed of trial ``trial`` (0-based) of iteration ``iteration`` (1-based)."""
    k = (iteration - 1) * trials_per_iteration + trial
    if not 0 <= trial < trials_per_iteration or not 0 <= k < BLOCK:
        raise ValueError(f"no training seed for iteration {iteration}, trial {trial}")
    return TRAINING_BASE + BLOCK * check_run_seed(run_seed) + k


def evaluation_seeds(run_seed: int, n: int) -> list[int]:
    if not 0 <= n <= BLOCK:
        raise ValueError(f"evaluation trials must be in [0, {BLOCK}], got {n}")
    base = EVALUATION_BASE + BLOCK * check_run_seed(run_seed)
    return list(range(base, base + n))


def parse_seeds(text: str) -> list[int]:
    """A seed list as a command line writes it: ``0-19`` or ``0,3,7`` or ``5``."""
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        try:
            out += list(range(int(a), int(b) + 1)) if b else [int(a)]
        except ValueError:
            raise ValueError(f"bad seed list {text!r}: use e.g. 0-19 or 0,3,7") from None
    return out

