"""The experiment's results read back from the runs' own files: a row per run
(:class:`RunRow`), a cell per (preset, method, task) over the run seeds (:class:`Cell`)."""
from __future__ import annotations

import json
import math
import statistics
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from primlafd_ros.core.params import SPECS
from primlafd_ros.learning.experiment.config import ExperimentConfig, ExperimentError
from primlafd_ros.learning.experiment.plan import plan


def load_timing(out: Path) -> dict:
    """The sittings the runner ran the experiment in (``timing.json``: one per ``primlafd
    experiment`` invocation that ran jobs). A file written before they were called sittings names
    them ``sessions``: read as sittings, written back under the new name."""
    p = out / "timing.json"
    timing = json.loads(p.read_text()) if p.exists() else {}
    timing.setdefault("sittings", timing.pop("sessions", []))
    return timing


def arm_timing(cfg: ExperimentConfig, out: Path) -> dict:
    """Per preset (arm) and for the demonstrations: how many jobs finished and the sum of their own
    wall times (``result.json``'s ``wall_s``: process-seconds; an arm's share of the sittings' wall
    is about this over the workers). A job resumed after an interruption counts its last attempt."""
    arms: dict = {}
    for j in plan(cfg):
        p = out / j.key / "result.json"
        if not p.is_file():
            continue
        arm = arms.setdefault("demonstrations" if j.kind == "demos" else j.preset, {"jobs": 0, "job_wall_s": 0.0})
        arm["jobs"] += 1
        arm["job_wall_s"] = round(arm["job_wall_s"] + float(json.loads(p.read_text()).get("wall_s", 0.0)), 1)
    return arms


@dataclass
class RunRow:
    """One run, as read from its own history.json."""
    preset: str
    method: str
    task: str
    seed: int
    first_success_iteration: int | None
    success_rate: float | None
    cumulative_successes: list     # after each iteration
    evaluation_terminations: dict  # how the learned skill's evaluation trials ended
    training_terminations: dict    # how the training trials ended
    iteration_params: list = None  # each iteration's parameter set, in order


def read_rows(cfg: ExperimentConfig, out: Path) -> list[RunRow]:
    rows = []
    for j in plan(cfg):
        if j.kind == "demos":
            continue
        d = out / j.key
        h = json.loads((d / "history.json").read_text())
        its = h["iterations"]
        first = next((it["iteration"] for it in its if it["successes"] > 0), None)
        if first != h.get("first_success_iteration"):
            raise ExperimentError(f"{d}/history.json: first success {h.get('first_success_iteration')} "
                                  f"does not match its iterations ({first})")
        ev = h.get("evaluation") or {}
        cum = list(np.cumsum([it["successes"] for it in its]).astype(int).tolist())
        ev_file = d / "evaluation.json"
        ev_trials = json.loads(ev_file.read_text()).get("trials", []) if ev_file.exists() else []
        rows.append(RunRow(j.preset, j.method, j.task, j.seed, first, ev.get("success_rate"), cum,
                           _tally(t["termination"] for t in ev_trials),
                           _tally(t["termination"] for it in its for t in it["trials"]), [it["params"] for it in its]))
    return rows


def shared_iterations(a: RunRow, b: RunRow) -> int:
    """How many leading iterations two runs ran with the same parameters (the same random initial
    design or demonstration start: what their objectives did not choose)."""
    n = 0
    for pa, pb in zip(a.iteration_params or [], b.iteration_params or []):
        if pa != pb:
            break
        n += 1
    return n


def first_point_spread(rows: list[RunRow], preset: str, method: str) -> float | None:
    """How far apart different tasks' first parameter sets lie at one run seed: the rms distance per
    parameter on the unit cube of the full box (core/params.py), median over the task pairs of every
    seed. Near 0: every task tried the same first point, so its successes there are one event."""
    by_seed: dict = {}
    for r in rows:
        if (r.preset, r.method) == (preset, method) and r.iteration_params:
            by_seed.setdefault(r.seed, []).append(r.iteration_params[0])
    d = []
    for firsts in by_seed.values():
        for i, a in enumerate(firsts):
            for b in firsts[:i]:
                keys = [k for k in a if k in b and k in SPECS]
                u = [(a[k] - b[k]) / (SPECS[k].high - SPECS[k].low) for k in keys]
                d.append(math.sqrt(sum(x * x for x in u) / len(u)) if u else 0.0)
    return float(np.median(d)) if d else None


def _tally(names) -> dict:
    """{name: count}, most frequent first."""
    return dict(Counter(names).most_common())


def mean_std(xs):
    xs = [x for x in xs if x is not None]
    if not xs:
        return None, None
    return statistics.fmean(xs), (statistics.stdev(xs) if len(xs) > 1 else 0.0)


@dataclass
class Cell:
    preset: str
    method: str
    task: str
    firsts: list               # per seed, None: no success within the iterations
    rates: list                # per seed
    limit: int = 40            # the run's iterations

    @property
    def never(self) -> int:
        return sum(f is None for f in self.firsts)

    @property
    def counted_firsts(self) -> list:
        """Iterations to the first success per seed, a run without one counted as iterations + 1."""
        return [f if f is not None else self.limit + 1 for f in self.firsts]

    @property
    def first_for_ranking(self) -> float:
        """Mean of :attr:`counted_firsts`."""
        return statistics.fmean(self.counted_firsts)

    @property
    def rate_mean(self):
        return mean_std(self.rates)[0]


def cells(cfg: ExperimentConfig, rows: list[RunRow]) -> dict:
    out = {}
    for p in cfg.presets:
        for m in cfg.methods:
            for t in cfg.tasks:
                rs = sorted((r for r in rows if (r.preset, r.method, r.task) == (p, m, t)), key=lambda r: r.seed)
                out[(p, m, t)] = Cell(p, m, t, [r.first_success_iteration for r in rs],
                                      [r.success_rate for r in rs], limit=cfg.iterations)
    return out
