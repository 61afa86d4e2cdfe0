"""Benchmark (issue 22): the same skills on another arm. The hand-tuned experts
(config/expert_params.yaml) on the FANUC LR Mate 200iD, the UR5e from its DH YAML and the UR5e
from its URDF, in-process, on the same fresh hole poses per task; one JSON row per episode to
--out, --table prints the comparison (successes per arm, the discordant poses and a sign test
between the FANUC and each UR5e).

    .venv/bin/python benchmarks/any_arm.py --tasks round,triangle,rj45 --seeds 9600-9619 \\
        --out results/bench_any_arm.jsonl          # ~4 min on 2 cores
    .venv/bin/python benchmarks/any_arm.py --table results/bench_any_arm.jsonl
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))       # the checkout, not an installed copy

from primlafd_ros.core.params import named_params  # noqa: E402
from primlafd_ros.core.learning.seeds import parse_seeds  # noqa: E402
from primlafd_ros.core.learning.significance import sign_test  # noqa: E402
from primlafd_ros.learning.evaluation import evaluate_jobs  # noqa: E402
from primlafd_ros.core.resources import asset_path  # noqa: E402
from primlafd_ros.core.robot.description import resolve_robot  # noqa: E402

ARMS = {"fanuc": None, "ur5e_dh": asset_path("ur5e.yaml"), "ur5e_urdf": asset_path("ur5e.urdf")}


def run(tasks, seeds, workers: int) -> list[dict]:
    rows = []
    for arm, robot in ARMS.items():
        jobs = [(t, named_params("expert", t), s) for t in tasks for s in seeds]
        for (task, _, seed), r in zip(jobs, evaluate_jobs(jobs, workers, robot=robot and resolve_robot(robot))):
            rows.append({"arm": arm, "task": task, "seed": seed, "success": r["success"],
                         "termination": r["termination"], "duration_s": round(r["duration_s"], 3),
                         "wall_s": round(r["wall_s"], 3), "sim_s": round(r["sim_s"], 3)})
    return rows


def table(rows: list[dict]) -> str:
    by = defaultdict(dict)
    for r in rows:
        by[(r["task"], r["seed"])][r["arm"]] = r
    tasks = sorted({r["task"] for r in rows}, key=[r["task"] for r in rows].index)
    lines = ["| task | FANUC | UR5e (DH YAML) | UR5e (URDF) | FANUC-only / UR5e-only (YAML) | mean time FANUC / UR5e s |",
             "|---|---:|---:|---:|---:|---:|"]
    for t in tasks:
        poses = [v for (task, _), v in by.items() if task == t]
        n = {a: sum(p[a]["success"] for p in poses) for a in ARMS}
        f_only = sum(p["fanuc"]["success"] and not p["ur5e_dh"]["success"] for p in poses)
        u_only = sum(p["ur5e_dh"]["success"] and not p["fanuc"]["success"] for p in poses)
        both = [p for p in poses if p["fanuc"]["success"] and p["ur5e_dh"]["success"]]
        mt = (sum(p["fanuc"]["duration_s"] for p in both) / len(both),
              sum(p["ur5e_dh"]["duration_s"] for p in both) / len(both)) if both else (float("nan"),) * 2
        lines.append(f"| {t} | {n['fanuc']}/{len(poses)} | {n['ur5e_dh']}/{len(poses)} | {n['ur5e_urdf']}/{len(poses)} "
                     f"| {f_only} / {u_only} | {mt[0]:.2f} / {mt[1]:.2f} |")
    pairs = list(by.values())
    for other in ("ur5e_dh", "ur5e_urdf"):
        st = sign_test([int(p["fanuc"]["success"]) - int(p[other]["success"]) for p in pairs])
        lines.append(f"\nFANUC vs {other} over all {len(pairs)} poses: {st.describe()} (better = FANUC)")
    same = sum(p["ur5e_dh"]["success"] == p["ur5e_urdf"]["success"] for p in pairs)
    lines.append(f"UR5e DH YAML vs URDF: same outcome on {same} of {len(pairs)} poses")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", default="round,triangle,rj45")
    ap.add_argument("--seeds", default="9600-9619", help="hole-pose seeds (hand-check range; fresh ones)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=None, help="write one JSON row per episode here")
    ap.add_argument("--table", default=None, metavar="ROWS.jsonl", help="print the table of a finished run")
    args = ap.parse_args()
    if args.table:
        print(table([json.loads(line) for line in Path(args.table).read_text().splitlines() if line.strip()]))
        return 0
    rows = run(args.tasks.split(","), parse_seeds(args.seeds), args.workers)
    if args.out:
        Path(args.out).write_text("".join(json.dumps(r) + "\n" for r in rows))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
