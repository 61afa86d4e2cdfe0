"""``REPORT.md``: each claim of the paper judged over tasks x seeds (paired sign tests, bootstrap
intervals: :mod:`primlafd_ros.core.learning.significance`), and :func:`write_outputs`, every output file."""
from __future__ import annotations

import json
import math
import os
import statistics
from collections import Counter
from pathlib import Path

import numpy as np

from primlafd_ros.core.learning.significance import bootstrap_interval, sign_test
from primlafd_ros.learning.experiment.config import LABELS, ExperimentConfig
from primlafd_ros.learning.experiment.endings import endings_sections
from primlafd_ros.learning.experiment.results import (
    RunRow,
    arm_timing,
    cells,
    first_point_spread,
    load_timing,
    read_rows,
    shared_iterations,
)
from primlafd_ros.learning.experiment.tables import (
    write_curves,
    write_figure,
    write_similarity,
    write_table,
    write_traces,
)

COMPARABLE = 0.10       # "comparable success": within 10 percentage points
HOLDS, NOT_SHOWN, FAILS = "HOLDS", "NOT SHOWN", "DOES NOT HOLD"


def paired(cfg: ExperimentConfig, cs: dict, preset: str, a: str, b: str) -> dict:
    """Method ``a`` against ``b`` on every (task, seed) pair of one preset: for each metric the
    per-pair differences (positive: ``a`` better), the sign test, the mean difference and its
    bootstrap 95 % interval. Iterations to the first success: a run with none counts as
    iterations + 1; success rate: of the learned skill's evaluation trials."""
    firsts, rates = [], []
    for t in cfg.tasks:
        ca, cb = cs[(preset, a, t)], cs[(preset, b, t)]
        firsts += [fb - fa for fa, fb in zip(ca.counted_firsts, cb.counted_firsts)]
        for ra, rb in zip(ca.rates, cb.rates):
            if ra is not None and rb is not None:
                rates.append(ra - rb)
    out = {}
    for name, d in (("first_success", firsts), ("success_rate", rates)):
        if d:
            out[name] = {"diffs": d, "test": sign_test(d), "mean": float(np.mean(d)),
                         "interval": bootstrap_interval(d)}
    return out


def _metric_text(name: str, m: dict) -> str:
    unit, scale = ("iterations fewer", 1) if name == "first_success" else ("points of success", 100)
    lo, hi = m["interval"]
    return (f"{'first success' if name == 'first_success' else 'success rate'}: {m['test'].describe()}; "
            f"mean {scale * m['mean']:+.1f} {unit} (95 % bootstrap {scale * lo:+.1f} .. {scale * hi:+.1f})")


def _beats(cfg, cs, preset, a, b, metrics, claim, need_all: bool) -> dict:
    """``a`` beats ``b``: HOLDS when the sign test (p < 0.05) favours ``a`` on every metric
    (``need_all``) or on at least one; DOES NOT HOLD when one favours ``b``; else NOT SHOWN."""
    pr = paired(cfg, cs, preset, a, b)
    v = {m: pr[m]["test"].verdict() for m in metrics if m in pr}
    if any(x == "worse" for x in v.values()):
        holds = FAILS
    elif v and (all(x == "better" for x in v.values()) if need_all else any(x == "better" for x in v.values())):
        holds = HOLDS
    else:
        holds = NOT_SHOWN
    rule = (f"paired sign test over tasks x seeds ({len(cfg.tasks)} x {len(cfg.seeds)} pairs), p < 0.05: "
            f"{LABELS[a]} significantly better in {'both metrics' if need_all else 'at least one metric'} "
            f"and significantly worse in none; significantly worse in one: does not hold; else not shown")
    return {"claim": claim, "rule": rule, "verdict": holds, "holds": holds == HOLDS,
            "evidence": "; ".join(_metric_text(m, pr[m]) for m in metrics if m in pr)}


def claims(cfg: ExperimentConfig, cs: dict, preset: str) -> list[dict]:
    """The paper's claims (§4), each judged over tasks x run seeds of one preset by a stated rule."""
    T = list(cfg.tasks)
    c = lambda m, t: cs[(preset, m, t)]  # noqa: E731
    res = []
    has = set(cfg.methods)
    runs = len(T) * len(cfg.seeds)
    if {"time", "lfd"} <= has:
        res.append(_beats(cfg, cs, preset, "lfd", "time", ("first_success", "success_rate"),
                          "LfD beats Time on almost all tasks in both metrics", need_all=True))
        never = [t for t in T if c("time", t).never == len(c("time", t).firsts)]
        some = [t for t in T if 0 < c("time", t).never < len(c("time", t).firsts)]
        res.append({"claim": "Time finds no success within the iterations on some tasks (paper: parallelogram, RJ45)",
                    "rule": "at least one task on which no Time run of any seed succeeded during training",
                    "verdict": HOLDS if never else FAILS, "holds": bool(never),
                    "evidence": f"Time never succeeded on: {', '.join(never) or 'none'}"
                                + (f"; on some seeds only: {', '.join(some)}" if some else "")})
        failed = [(t, s) for t in T for s, f in zip(cfg.seeds, c("lfd", t).firsts) if f is None]
        res.append({"claim": "LfD reaches a successful trial on all tasks",
                    "rule": "every LfD run (every task, every seed) has a successful training trial",
                    "verdict": HOLDS if not failed else FAILS, "holds": not failed,
                    "evidence": f"{runs - len(failed)} of {runs} runs"
                                + (f"; none on {', '.join(f'{t} (seed {s})' for t, s in failed)}" if failed else "")})
    if {"full", "lfd"} <= has:
        pr = paired(cfg, cs, preset, "full", "lfd")
        fewer = pr["first_success"]["test"].verdict()
        lo, hi = pr["success_rate"]["interval"] if "success_rate" in pr else (-math.inf, -math.inf)
        holds = (FAILS if fewer == "worse" or hi < -COMPARABLE else
                 HOLDS if fewer == "better" and lo > -COMPARABLE else NOT_SHOWN)
        res.append({"claim": "Full needs fewer iterations than LfD at comparable or better success",
                    "rule": "iterations: paired sign test over tasks x seeds favours Full (p < 0.05); success: the "
                            f"bootstrap 95 % interval of the mean difference Full - LfD lies above -{100 * COMPARABLE:.0f} "
                            "points. Does not hold: LfD significantly fewer, or the interval lies below "
                            f"-{100 * COMPARABLE:.0f}",
                    "verdict": holds, "holds": holds == HOLDS,
                    "evidence": "; ".join(_metric_text(m, pr[m]) for m in ("first_success", "success_rate") if m in pr)})
        firsts = [f for t in T for f in c("full", t).counted_firsts]
        med = float(np.median(firsts))
        mlo, mhi = bootstrap_interval(firsts, np.median)
        # the interval's top must be a success: with 10 or fewer iterations "none" counts <= 10
        holds = HOLDS if mhi <= min(10, cfg.iterations) else FAILS if mlo > 10 else NOT_SHOWN
        found = [f for f in firsts if f <= cfg.iterations]
        res.append({"claim": "Full adapts in as few as 15 iterations on average (target here: median <= 10)",
                    "rule": "median over tasks x seeds of Full's iterations to the first success (none: "
                            f"{cfg.iterations + 1}); holds when its bootstrap 95 % interval lies at or below 10 "
                            "(and within the successes), does not hold when it lies above",
                    "verdict": holds, "holds": holds == HOLDS,
                    "evidence": f"median {med:.1f} (95 % bootstrap {mlo:.1f} .. {mhi:.1f}) over {len(firsts)} runs"
                                + (f", mean {statistics.fmean(found):.1f} over the {len(found)} that succeeded"
                                   if found else ", no run succeeded")})
    if {"full", "nosim"} <= has:
        res.append(_beats(cfg, cs, preset, "full", "nosim", ("first_success", "success_rate"),
                          "Full beats NoSim on all tasks", need_all=False))
    return res


def _merge(tallies) -> dict:
    return dict(sum((Counter(t) for t in tallies), Counter()).most_common())


def _share(t: dict) -> str:
    n = sum(t.values())
    return ", ".join(f"{k} {100 * v / n:.0f} %" for k, v in t.items()) + f" (of {n})" if n else "-"


def _shared_start(cfg: ExperimentConfig, rows: list[RunRow], preset: str) -> str:
    """Which LfD-Time first successes tie by construction: both came while the two runs still ran
    the same parameters (measured from the histories, not assumed from the configuration)."""
    by = {(r.method, r.task, r.seed): r for r in rows if r.preset == preset}
    pairs = [(by[("lfd", t, s)], by[("time", t, s)]) for t in cfg.tasks for s in cfg.seeds
             if ("lfd", t, s) in by and ("time", t, s) in by]
    if not pairs:
        return ""
    shared = [shared_iterations(a, b) for a, b in pairs]
    inside = sum(a.first_success_iteration is not None and a.first_success_iteration == b.first_success_iteration
                 <= n for (a, b), n in zip(pairs, shared))
    same_across = all(by[("lfd", t, s)].iteration_params[:1] == by[("lfd", cfg.tasks[0], s)].iteration_params[:1]
                      for t in cfg.tasks for s in cfg.seeds if ("lfd", t, s) in by and ("lfd", cfg.tasks[0], s) in by)
    return (f"Shared start: LfD and Time ran the same parameters for their first {min(shared)}-{max(shared)} "
            f"iterations (median {float(np.median(shared)):.0f}: the initial design or the demonstration start, "
            f"chosen before either objective has a say); in {inside} of {len(pairs)} pairs both first succeeded "
            "there, a tie by construction."
            + (" At a run seed every task also starts from the same parameters and meets the same hole poses "
               f"(trial seeds do not name the task): the {len(pairs)} pairs hold {len(cfg.seeds)} independent "
               "initial designs, and the sign tests' p-values are optimistic for it." if same_across and
               len(cfg.tasks) > 1 else ""))


def _first_points(cfg: ExperimentConfig, rows: list[RunRow], preset: str) -> str:
    """Per method: how far apart the tasks' first parameters lie at a run seed, and how many runs first
    succeed there (a near-zero spread makes those successes one event per seed, not one per task)."""
    parts = []
    for m in cfg.methods:
        spread = first_point_spread(rows, preset, m)
        rs = [r for r in rows if (r.preset, r.method) == (preset, m)]
        if spread is None or not rs:
            continue
        at_1 = sum(r.first_success_iteration == 1 for r in rs)
        parts.append(f"{LABELS[m]} {spread:.3f} ({at_1} of {len(rs)} runs first succeed there)")
    if not parts or len(cfg.tasks) < 2:
        return ""
    return ("First points across tasks: rms distance per parameter (unit cube of the full box) between two "
            "tasks' first parameter sets at the same run seed, median over pairs: " + "; ".join(parts) + ". "
            "Near 0 means every task tried the same first point, so its successes at iteration 1 are one event "
            "per seed counted once per task.")


def write_report(cfg: ExperimentConfig, cs: dict, rows: list[RunRow], out: Path) -> str:
    timing = load_timing(out)
    wall = sum(s["wall_s"] for s in timing["sittings"])
    sittings = ", ".join(f"{s['jobs_run']} jobs in {s['wall_s']:.0f} s on {s['workers']} "
                         f"{'Ray CPUs' if s.get('engine') == 'ray' else 'processes'}" for s in timing["sittings"])
    arms = timing.get("arms") or {}
    total = sum(a["job_wall_s"] for a in arms.values()) or 1.0
    per_arm = "; ".join(f"`{k}` {a['jobs']} jobs, {a['job_wall_s']:.0f} s ({100 * a['job_wall_s'] / total:.0f} %)"
                        for k, a in arms.items())
    lines = ["# Prim-LAfD experiment: does each claim of the paper hold here?", "",
             f"Configuration: {json.dumps(cfg.as_dict())}", "",
             f"Wall time: {wall:.0f} s over {len(timing['sittings'])} sitting(s) of the runner "
             f"({sittings}); "
             f"{os.cpu_count()} cores.", "",
             *([f"Per arm, the sum of its jobs' own wall times (process-seconds; an arm's share of the wall "
                f"time): {per_arm}.", ""] if arms else []),
             "Every number comes from the runs' own `history.json` (OUT/runs/<preset>/seed<s>/<method>/<task>/); "
             "the table is `table.md`, the figure `figure.png`. Seeds: training trials, evaluation poses and "
             "demonstrations are drawn from disjoint seed ranges (core/learning/seeds.py).", ""]
    for p in cfg.presets:
        lines += [f"## preset `{p}`", ""]
        for r in claims(cfg, cs, p):
            lines += [f"- **{r['claim']}** — {r['verdict']} here. {r['evidence']}. (rule: {r['rule']})"]
        lines += ["", _shared_start(cfg, rows, p), "", _first_points(cfg, rows, p)]
        lines += ["", "How the trials ended (what a failing method gets wrong):", "",
                  "| method | training trials | the learned skills' evaluation trials |", "|---|---|---|"]
        for m in cfg.methods:
            rs = [r for r in rows if (r.preset, r.method) == (p, m)]
            lines.append(f"| {LABELS[m]} | {_share(_merge(r.training_terminations for r in rs))} | "
                         f"{_share(_merge(r.evaluation_terminations for r in rs))} |")
        lines.append("")
        lines += endings_sections(out, p)
    lines += ["## How to read this", "",
              "- `paper` is the paper's method as written (skopt GP-EI over the Table-1 box, eq. 8 summed over the "
              "trajectory, random initial points, best-J skill, a primitive ended only by its exit of eq. 4-7); "
              "`default` is this package's learning configuration (guided primitives with their early exits, "
              "trust region, demonstration start, feasible coordinates, progress terms, the verified or GP-mean "
              "skill); `learner` is `default` from a random initial design (no demonstration start, fresh "
              "poses), so that the objective and the transfer decide when the first success comes. All see the "
              "same demonstrations, hole poses and evaluation poses.",
              "- A claim that does not hold is a finding about this simulated cell and this implementation, "
              "not something tuned away: nothing is set per task.",
              "- Terminations: `seated` is a success; `no_contact` the move-until-contact primitive ran its "
              "displacement without touching (the default's exit; under the paper's exits such a trial holds "
              "x_enter - delta and ends `time_limit`); `time_limit` the episode's 20 s ran out; others are named "
              "after the primitive that ended the episode (core/skills/primitives.py). Which `time_limit` trials never "
              "touched, searched or jammed: the endings tables, where `benchmarks/experiment_endings.py` has "
              "classed the runs (OUT/endings.jsonl).",
              "- Iterations to the first success per method and task, with 95 % intervals over the run seeds: "
              "`table.md` (second table of each preset).", ""]
    findings = out / "FINDINGS.md"
    if findings.exists():
        lines += ["## Findings (hand-written, from this run)", "", findings.read_text().strip(), ""]
    (out / "REPORT.md").write_text("\n".join(lines))
    return str(out / "REPORT.md")


def write_timing(cfg: ExperimentConfig, out: Path) -> str:
    """``timing.json``: the runner's sittings and, per arm, its jobs' own wall times."""
    timing = load_timing(out)
    timing["arms"] = arm_timing(cfg, out)
    (out / "timing.json").write_text(json.dumps(timing, indent=1))
    return str(out / "timing.json")


def write_outputs(cfg: ExperimentConfig, out: Path) -> list[str]:
    rows = read_rows(cfg, out)
    write_timing(cfg, out)
    cs = cells(cfg, rows)
    paths = list(write_table(cfg, cs, out))
    paths.append(write_figure(cfg, cs, out))
    paths.append(write_curves(cfg, rows, out))
    if len(cfg.tasks) > 1:
        paths.append(write_similarity(cfg, out))
    paths += write_traces(cfg, out)
    paths.append(write_report(cfg, cs, rows, out))
    return paths
