"""Benchmark (issue 5): the paper-faithful method (`--preset paper`), in-process — LfD and Time training on a few
tasks, N iterations x 2 trials, several run seeds; first-success iteration, evaluation success
over 20 fresh poses, wall time. Bags and histories go to --runs (not to git); the table and the
rows to --out.

    .venv/bin/python benchmarks/training.py --tasks round,rectangle,triangle --seeds 0,1,2 \
        --out results/bench_training.json --runs /tmp/primlafd_bench_training
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from primlafd_ros.core.learning.training_config import TrainingConfig  # noqa: E402
from primlafd_ros.recording.demonstrations import record_demonstrations_in_process  # noqa: E402
from primlafd_ros.learning.training import N_DEMONSTRATIONS, train_in_process  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", default="round,rectangle,triangle")
    ap.add_argument("--objectives", default="lfd,time")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--runs", default="/tmp/primlafd_bench_training")
    ap.add_argument("--out", default="results/bench_training.json")
    args = ap.parse_args()
    runs = Path(args.runs)
    rows = []
    for task in args.tasks.split(","):
        demos = runs / task / "demos"
        if not sorted(demos.glob("*.mcap")):
            record_demonstrations_in_process(task, N_DEMONSTRATIONS, demos)
        for objective in args.objectives.split(","):
            for seed in (int(s) for s in args.seeds.split(",")):
                cfg = TrainingConfig.preset("paper", task=task, objective=objective, iterations=args.iterations,
                                            seed=seed)      # issue 5 measured the paper-faithful method
                t = time.perf_counter()
                s = train_in_process(cfg, runs / task / f"{objective}_seed{seed}", demos=str(demos),
                                     workers=args.workers)
                row = {"task": task, "objective": objective, "seed": seed,
                       "first_success_iteration": s["first_success_iteration"],
                       "eval_success_rate": s["eval_success_rate"], "training_successes": s["successes"],
                       "trials": s["trials"], "best_objective": s["best_objective"],
                       "best_iteration": s["best_iteration"], "wall_s": round(time.perf_counter() - t, 1)}
                rows.append(row)
                print(json.dumps(row), flush=True)
    doc = {"command": " ".join(sys.argv), "machine": f"{platform.processor() or platform.machine()}, "
           f"{os.cpu_count()} cores", "iterations": args.iterations, "workers": args.workers, "rows": rows,
           "date": time.strftime("%Y-%m-%d")}
    Path(args.out).write_text(json.dumps(doc, indent=1))
    print(table(rows))
    return 0


def table(rows) -> str:
    lines = ["| task | objective | first success (per seed) | eval success (per seed) | median eval | wall s (median) |",
             "|---|---|---|---|---:|---:|"]
    keys = sorted({(r["task"], r["objective"]) for r in rows}, key=lambda k: (k[0], k[1]))
    for task, objective in keys:
        rs = [r for r in rows if r["task"] == task and r["objective"] == objective]
        first = ", ".join(str(r["first_success_iteration"] or "★") for r in rs)
        ev = ", ".join(f"{round(20 * r['eval_success_rate'])}/20" for r in rs)
        med = statistics.median(r["eval_success_rate"] for r in rs)
        lines.append(f"| {task} | {objective} | {first} | {ev} | {med:.0%} | "
                     f"{statistics.median(r['wall_s'] for r in rs):.0f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
