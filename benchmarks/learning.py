"""Benchmark (issue 6): learning configurations on the task library, in-process.

For each task x run seed: ``primlafd train --task T --seed S`` with a preset (``default`` or
``paper``) and optional overrides (an ablation switches one part of the preset off), from the
Table-1 box and the task's 10 demonstrations (recorded once per task, hole-pose seeds 10000+).
Rows (first-success iteration, learned-skill success over 20 fresh poses, wall time) are
appended to --out as JSON lines, so an interrupted benchmark keeps what it finished and a rerun
skips the rows it has; ``--table`` prints the markdown table of a rows file.

    .venv/bin/python benchmarks/learning.py --tasks all --seeds 0,1,2 --preset default \\
        --out results/bench_learning.jsonl --runs /tmp/primlafd_bench_learning
    .venv/bin/python benchmarks/learning.py --tasks round,triangle,rj45 --seeds 0,1,2 --preset default \\
        --set progress=false --label "no progress terms" --out results/bench_learning.jsonl
    .venv/bin/python benchmarks/learning.py --table results/bench_learning.jsonl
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
from primlafd_ros.core.tasks.library import TaskLibrary  # noqa: E402
from primlafd_ros.recording.demonstrations import record_demonstrations_in_process  # noqa: E402
from primlafd_ros.learning.training import N_DEMONSTRATIONS, train_in_process  # noqa: E402


def _value(text: str):
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", default="all")
    ap.add_argument("--objective", default="lfd")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--preset", default="default")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override a preset field")
    ap.add_argument("--label", default=None, help="the configuration's name in the table")
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--runs", default="/tmp/primlafd_bench_learning")
    ap.add_argument("--out", default="results/bench_learning.jsonl")
    ap.add_argument("--table", default=None, metavar="ROWS.jsonl", help="print the table of a rows file and exit")
    args = ap.parse_args()
    if args.table:
        print(table([json.loads(line) for line in Path(args.table).read_text().splitlines() if line.strip()]))
        return 0
    overrides = dict(kv.split("=", 1) for kv in args.set)
    overrides = {k: _value(v) for k, v in overrides.items()}
    label = args.label or (args.preset + "".join(f" {k}={v}" for k, v in overrides.items()))
    tasks = TaskLibrary.load().names() if args.tasks == "all" else args.tasks.split(",")
    runs, out = Path(args.runs), Path(args.out)
    done = set()
    if out.exists():
        for line in out.read_text().splitlines():
            r = json.loads(line)
            done.add((r["label"], r["task"], r["objective"], r["seed"], r["iterations"]))
    tag = label.replace(" ", "_").replace("=", "-")
    for task in tasks:
        demos = runs / task / "demos"
        if len(sorted(demos.glob("*.mcap"))) < N_DEMONSTRATIONS:        # none, or a recording cut short
            record_demonstrations_in_process(task, N_DEMONSTRATIONS, demos)
        for seed in (int(s) for s in args.seeds.split(",")):
            if (label, task, args.objective, seed, args.iterations) in done:
                continue
            cfg = TrainingConfig.preset(args.preset, task=task, objective=args.objective,
                                        iterations=args.iterations, seed=seed, **overrides)
            t = time.perf_counter()
            s = train_in_process(cfg, runs / task / f"{tag}_{args.objective}_seed{seed}", demos=str(demos),
                                 workers=args.workers)
            row = {"label": label, "preset": args.preset, "overrides": overrides, "task": task,
                   "objective": args.objective, "seed": seed, "iterations": args.iterations,
                   "first_success_iteration": s["first_success_iteration"],
                   "eval_success_rate": s["eval_success_rate"], "training_successes": s["successes"],
                   "trials": s["trials"], "best_iteration": s["best_iteration"], "selected_iteration": s.get("selected_iteration"),
                   "evaluation_trials": cfg.evaluation_trials,
                   "wall_s": round(time.perf_counter() - t, 1),
                   "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
                   "date": time.strftime("%Y-%m-%d")}
            with out.open("a") as f:
                f.write(json.dumps(row) + "\n")
            print(json.dumps(row), flush=True)
    return 0


def table(rows) -> str:
    lines = ["| configuration | task | first success (per seed) | eval success (per seed) | median eval | wall s (median) |",
             "|---|---|---|---|---:|---:|"]
    keys = list(dict.fromkeys((r["label"], r["objective"], r["task"]) for r in rows))
    for label, objective, task in keys:
        rs = sorted((r for r in rows if (r["label"], r["objective"], r["task"]) == (label, objective, task)),
                    key=lambda r: r["seed"])
        first = ", ".join(str(r["first_success_iteration"] or "—") for r in rs)
        ev = ", ".join(f"{round(r.get('evaluation_trials', 20) * r['eval_success_rate'])}/{r.get('evaluation_trials', 20)}"
                       for r in rs)
        med = statistics.median(r["eval_success_rate"] for r in rs)
        lines.append(f"| {label} ({objective}) | {task} | {first} | {ev} | {med:.0%} | "
                     f"{statistics.median(r['wall_s'] for r in rs):.0f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
