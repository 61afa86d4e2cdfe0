"""Benchmark (issue 45): does learning add? The default preset (seats, then time to seat), each
task x run seed: ``primlafd train --task T --seed S --eval-trials 40`` from the task's 10
demonstrations; the learned skill and its demonstration start on the same 40 fresh evaluation
poses (``evaluation.json``: ``start`` beside the skill). One JSON row per run in --out (a rerun
skips the rows it has); ``--table`` prints the per-run table and the summary: the median over
runs of (learned median time to seat / the start's), the worst seat difference, a sign test of
learned vs start success pooled over every run's evaluation poses, wrench-limit ends.

    .venv/bin/python benchmarks/learning_adds.py --tasks all --seeds 50,51 \\
        --out results/bench_learning_adds.jsonl --runs /tmp/primlafd_bench_learning_adds
    .venv/bin/python benchmarks/learning_adds.py --table results/bench_learning_adds.jsonl
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from primlafd_ros.core.learning.significance import sign_test  # noqa: E402
from primlafd_ros.core.learning.training_config import TrainingConfig  # noqa: E402
from primlafd_ros.core.tasks.library import TaskLibrary  # noqa: E402
from primlafd_ros.learning.training import N_DEMONSTRATIONS, train_in_process  # noqa: E402
from primlafd_ros.recording.demonstrations import record_demonstrations_in_process  # noqa: E402


def _part(ev: dict) -> dict:
    return {"seated": ev["successes"], "trials": len(ev["trials"]), "seated_time_s_median": ev["seated_time_s_median"],
            "wrench_limit_ends": ev["wrench_limit_ends"],
            "per_pose": [[t["seed"], t["success"], t["duration_s"]] for t in ev["trials"]]}


def per_iteration_time(history: dict) -> list:
    """Each iteration's median duration over its seated trials (None where none seated)."""
    out = []
    for it in history["iterations"]:
        ok = [t["duration_s"] for t in it["trials"] if t["success"]]
        out.append(round(statistics.median(ok), 3) if ok else None)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", default="all")
    ap.add_argument("--seeds", default="50,51")
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--eval-trials", type=int, default=40)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--runs", default="/tmp/primlafd_bench_learning_adds")
    ap.add_argument("--out", default="results/bench_learning_adds.jsonl")
    ap.add_argument("--table", default=None, metavar="ROWS.jsonl")
    args = ap.parse_args()
    if args.table:
        print(table([json.loads(x) for x in Path(args.table).read_text().splitlines() if x.strip()]))
        return 0
    tasks = TaskLibrary.load().names() if args.tasks == "all" else args.tasks.split(",")
    runs, out = Path(args.runs), Path(args.out)
    done = {(r["task"], r["seed"]) for r in map(json.loads, out.read_text().splitlines())} if out.exists() else set()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    for task in tasks:
        demos = runs / task / "demos"
        if len(sorted(demos.glob("*.mcap"))) < N_DEMONSTRATIONS:
            record_demonstrations_in_process(task, N_DEMONSTRATIONS, demos)
        for seed in (int(s) for s in args.seeds.split(",")):
            if (task, seed) in done:
                continue
            cfg = TrainingConfig.preset("default", task=task, objective="lfd", iterations=args.iterations, seed=seed,
                                        evaluation_trials=args.eval_trials)
            run = runs / task / f"seed{seed}"
            t = time.perf_counter()
            s = train_in_process(cfg, run, demos=str(demos), workers=args.workers)
            ev = json.loads((run / "evaluation.json").read_text())
            h = json.loads((run / "history.json").read_text())
            row = {"task": task, "seed": seed, "iterations": args.iterations, "selected_iteration": s["selected_iteration"],
                   "start": _part(ev["start"]), "learned": _part(ev), "verification": h.get("verification"),
                   "iteration_time_s": per_iteration_time(h), "iteration_successes": [it["successes"] for it in h["iterations"]],
                   "learned_params": ev["params"], "wall_s": round(time.perf_counter() - t, 1),
                   "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
                   "date": time.strftime("%Y-%m-%d"), "commit": commit}
            with out.open("a") as f:
                f.write(json.dumps(row) + "\n")
            print(json.dumps({k: row[k] for k in ("task", "seed", "selected_iteration", "wall_s")}),
                  {k: (row[k]["seated"], row[k]["seated_time_s_median"]) for k in ("start", "learned")}, flush=True)
    return 0


def table(rows) -> str:
    lines = ["| task | run seed | learned = iteration | start seated /40 | learned seated /40 | start median time to seat s | "
             "learned s | ratio |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    ratios, worst, diffs, wrench = [], 0, [], 0
    for r in sorted(rows, key=lambda r: (r["task"], r["seed"])):
        st, le = r["start"], r["learned"]
        ratio = le["seated_time_s_median"] / st["seated_time_s_median"] \
            if st["seated_time_s_median"] and le["seated_time_s_median"] else None
        ratios.append(ratio if ratio is not None else float("inf"))
        worst = min(worst, le["seated"] - st["seated"])
        wrench += st["wrench_limit_ends"] + le["wrench_limit_ends"]
        start_ok = {p[0]: p[1] for p in st["per_pose"]}
        diffs += [float(p[1]) - float(start_ok[p[0]]) for p in le["per_pose"]]
        lines.append(f"| {r['task']} | {r['seed']} | {r['selected_iteration']} | {st['seated']} | {le['seated']} | "
                     f"{st['seated_time_s_median']:.2f} | {le['seated_time_s_median']:.2f} | "
                     f"{'-' if ratio is None else f'{ratio:.3f}'} |")
    s = sign_test(diffs)
    learned = sum(r["selected_iteration"] != 1 for r in rows)
    lines += ["", f"{len(rows)} runs, {learned} of them a learned skill other than the start; median ratio "
              f"{statistics.median(ratios):.3f}; worst seats learned - start {worst}; pooled over "
              f"{len(diffs)} paired evaluation poses: learned better on {s.better}, worse on {s.worse} "
              f"(sign test p = {s.p:.3f}); wrench-limit ends {wrench}"]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
