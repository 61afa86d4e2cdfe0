"""Benchmark (issue 7): leave-one-out search-space transfer over the task library, in-process.

For each task T: the library is every *other* task's learned skill (``skill.yaml`` under
--library, one per task); T is learned again in the space transferred from it — ``full`` (the
box of the L = 3 most similar hole shapes) and ``nosim`` (the box of all 7 others) — with the
default configuration, T's 10 demonstrations and the given run seeds. Compare with learning T in
the whole Table-1 space (``benchmarks/learning.py``, same seeds). Rows are appended to --out
(JSON lines; a rerun skips the rows it has); ``--table`` prints the comparison.

    .venv/bin/python benchmarks/transfer.py --library /tmp/primlafd_library --seeds 3 \\
        --out results/bench_transfer.jsonl --runs /tmp/primlafd_bench_transfer
    .venv/bin/python benchmarks/transfer.py --table results/bench_transfer.jsonl \\
        --baseline results/bench_learning.jsonl

``--set FIELD=VALUE`` overrides a field of the default configuration in every transfer run (e.g.
``initial_design=random``, to compare iterations to a first success without the demonstration
start, against ``benchmarks/learning.py --set initial_design=random``); ``--label`` names such a
configuration in the rows, and ``--table --label L --baseline-label M`` compares like with like.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from primlafd_ros.core.learning.training_config import TrainingConfig  # noqa: E402
from primlafd_ros.core.tasks.library import TaskLibrary  # noqa: E402
from primlafd_ros.core.learning.transfer import load_library, transferred_space  # noqa: E402
from primlafd_ros.recording.demonstrations import record_demonstrations_in_process  # noqa: E402
from primlafd_ros.learning.training import N_DEMONSTRATIONS, train_in_process  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from learning import _value  # noqa: E402


def _rows(path):
    p = Path(path)
    return [json.loads(line) for line in p.read_text().splitlines() if line.strip()] if p.exists() else []


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--library", help="directory of learned skills, one per task")
    ap.add_argument("--tasks", default="all")
    ap.add_argument("--methods", default="full,nosim")
    ap.add_argument("--L", type=int, default=3)
    ap.add_argument("--seeds", default="3")
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--demos", default="/tmp/primlafd_bench_learning",
                    help="DIR/<task>/demos holds each task's demonstrations (benchmarks/learning.py --runs)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--runs", default="/tmp/primlafd_bench_transfer")
    ap.add_argument("--out", default="results/bench_transfer.jsonl")
    ap.add_argument("--table", default=None)
    ap.add_argument("--baseline", default="results/bench_learning.jsonl", help="rows of learning in Table 1")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override a default field")
    ap.add_argument("--label", default="default", help="the configuration's name in the rows")
    ap.add_argument("--baseline-label", default="default", help="the Table-1 rows to compare with (--table)")
    args = ap.parse_args()
    if args.table:
        rows = [r for r in _rows(args.table) if r.get("label", "default") == args.label]
        print(table(rows, _rows(args.baseline), args.baseline_label))
        return 0
    overrides = {k: _value(v) for k, v in (kv.split("=", 1) for kv in args.set)}
    skills = load_library(args.library)
    lib = TaskLibrary.load()
    tasks = lib.names() if args.tasks == "all" else args.tasks.split(",")
    done = {(r["task"], r["method"], r["seed"]) for r in _rows(args.out) if r.get("label", "default") == args.label}
    tag = "" if args.label == "default" else args.label.replace(" ", "_").replace("=", "-") + "_"
    for task in tasks:
        demos = Path(args.demos) / task / "demos"
        if len(sorted(demos.glob("*.mcap"))) < N_DEMONSTRATIONS:        # none, or a recording cut short
            record_demonstrations_in_process(task, N_DEMONSTRATIONS, demos)
        for method in args.methods.split(","):
            space, chosen = transferred_space(method, lib[task].hole, skills, args.L, exclude=task)
            for seed in (int(s) for s in args.seeds.split(",")):
                if (task, method, seed) in done:
                    continue
                cfg = TrainingConfig(task=task, iterations=args.iterations, seed=seed, **overrides)
                t = time.perf_counter()
                s = train_in_process(cfg, Path(args.runs) / task / f"{tag}{method}_seed{seed}", space=space,
                                     demos=str(demos), workers=args.workers)
                row = {"label": args.label, "overrides": overrides, "task": task, "method": method, "seed": seed, "L": args.L,
                       "source_tasks": [sk.task for sk, _ in chosen],
                       "distances": [round(d, 4) for _, d in chosen],
                       "first_success_iteration": s["first_success_iteration"],
                       "eval_success_rate": s["eval_success_rate"], "training_successes": s["successes"],
                       "trials": s["trials"], "wall_s": round(time.perf_counter() - t, 1),
                       "date": time.strftime("%Y-%m-%d")}
                with open(args.out, "a") as f:
                    f.write(json.dumps(row) + "\n")
                print(json.dumps(row), flush=True)
    return 0


def table(rows, baseline, baseline_label: str = "default") -> str:
    base = {(r["task"], r["seed"]): r for r in baseline if r["label"] == baseline_label}
    lines = ["| task | similar tasks (full, L=3) | Table 1: first / eval | full: first / eval | nosim: first / eval |",
             "|---|---|---|---|---|"]
    for task in dict.fromkeys(r["task"] for r in rows):
        rs = [r for r in rows if r["task"] == task]
        cells = []
        seeds = sorted({r["seed"] for r in rs})
        b = [base.get((task, s)) for s in seeds]
        cells.append(", ".join(f"{x['first_success_iteration'] or '—'} / {round(20 * x['eval_success_rate'])}"
                               if x else "?" for x in b))
        for m in ("full", "nosim"):
            ms = sorted((r for r in rs if r["method"] == m), key=lambda r: r["seed"])
            cells.append(", ".join(f"{r['first_success_iteration'] or '—'} / {round(20 * r['eval_success_rate'])}"
                                   for r in ms))
        full = next((r for r in rs if r["method"] == "full"), None)
        lines.append(f"| {task} | {', '.join(full['source_tasks']) if full else '-'} | " + " | ".join(cells) + " |")
    for m in ("full", "nosim"):
        ms = [r for r in rows if r["method"] == m]
        if ms:
            firsts = [r["first_success_iteration"] or 41 for r in ms]
            lines.append(f"\n{m}: median first success {statistics.median(firsts)}, median eval "
                         f"{statistics.median(r['eval_success_rate'] for r in ms):.0%} over {len(ms)} runs")
    bs = [base[(r["task"], r["seed"])] for r in rows if r["method"] == "full" and (r["task"], r["seed"]) in base]
    if bs:
        lines.append(f"Table 1 (same tasks and seeds): median first success "
                     f"{statistics.median(r['first_success_iteration'] or 41 for r in bs)}, median eval "
                     f"{statistics.median(r['eval_success_rate'] for r in bs):.0%}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
