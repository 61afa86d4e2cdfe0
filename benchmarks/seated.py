"""Benchmark (issue 3/6): does the policy's "seated" agree with the ground truth? Replays every
trial of finished training runs (each iteration's parameters on its own hole-pose seeds, and the
evaluation of the learned skill) with the current code and compares, episode by episode, the
policy's own success call (termination ``seated``) with the simulator's ground truth, next to
what the run recorded when it was made.

    .venv/bin/python benchmarks/seated.py --runs /tmp/runs14 --workers 2 --out results/bench_seated.json

A *false seated* is an episode the policy ended as seated while the peg was not within the task's
tolerance of the seat (the robot would report a success it did not have); a *missed seat* one the
policy ran to its time limit with the peg seated.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import sys
from pathlib import Path

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.learning.evaluation import evaluate_jobs


def run_trials(run_dir: Path) -> list[tuple]:
    """(task, params, seed, recorded termination, recorded success) of one training run."""
    history = json.loads((run_dir / "history.json").read_text())
    evaluation = json.loads((run_dir / "evaluation.json").read_text())
    task = evaluation["task"]
    out = [(task, PrimitiveParams(it["params"]), t["seed"], t["termination"], t["success"])
           for it in history["iterations"] for t in it["trials"]]
    skill = PrimitiveParams(evaluation["params"])
    out += [(task, skill, t["seed"], t["termination"], t["success"]) for t in evaluation["trials"]]
    return out


def tally(pairs) -> dict:
    c = collections.Counter()
    for termination, success in pairs:
        seated = termination == "seated"
        c["successes"] += bool(success)
        c["false_seated"] += seated and not success
        c["missed_seat"] += (not seated) and bool(success)
        c["seated"] += seated
    return dict(c)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", required=True, help="a --runs folder of benchmarks/learning.py (task/run/history.json)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    runs = sorted(p.parent for p in Path(args.runs).glob("*/*/evaluation.json"))
    if not runs:
        print(f"seated: no finished runs (*/*/evaluation.json) under {args.runs}", file=sys.stderr)
        return 2
    trials = [t for r in runs for t in run_trials(r)]
    rows = evaluate_jobs([(task, p, seed) for task, p, seed, _, _ in trials], args.workers)
    table = {}
    for task in dict.fromkeys(t[0] for t in trials):
        idx = [i for i, t in enumerate(trials) if t[0] == task]
        table[task] = {"episodes": len(idx),
                       "recorded": tally((trials[i][3], trials[i][4]) for i in idx),
                       "now": tally((rows[i]["termination"], rows[i]["success"]) for i in idx)}
    keys = ("successes", "seated", "false_seated", "missed_seat")
    print(f"{'task':14s} {'episodes':>8s}  " + "  ".join(f"{k:>22s}" for k in keys))
    for task, t in table.items():
        print(f"{task:14s} {t['episodes']:8d}  " + "  ".join(
            f"{t['recorded'].get(k, 0):>10d} -> {t['now'].get(k, 0):<9d}" for k in keys))
    total = {w: {k: sum(t[w].get(k, 0) for t in table.values()) for k in keys} for w in ("recorded", "now")}
    print(f"{'all':14s} {len(trials):8d}  " + "  ".join(f"{total['recorded'][k]:>10d} -> {total['now'][k]:<9d}" for k in keys))
    if args.out:
        Path(args.out).write_text(json.dumps({"runs": [str(r) for r in runs], "tasks": table, "all": total}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
