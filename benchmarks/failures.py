"""Diagnosis (issue 6): why episodes fail — each episode's primitives, termination and the hole-pose
error it met, as JSON lines, then a summary of failures against the size of the error.

    .venv/bin/python benchmarks/failures.py --task rj45,waterproof --params expert --seeds 5000-5039

"Near the edge" counts poses with a translation error above 4 mm on x or y, or a yaw error above
4.5 deg (the perturbation is uniform in +-5 mm / +-6 deg per axis, so 1 - 0.8^2 * 0.75 = 52 % of
poses are near the edge by this measure).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

from primlafd_ros.core.params import named_params
from primlafd_ros.core.learning.seeds import parse_seeds
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.learning.evaluation import evaluate_sets


def near_edge(delta_mm_deg) -> bool:
    dx, dy, _, _, _, dyaw = delta_mm_deg
    return max(abs(dx), abs(dy)) > 4.0 or abs(dyaw) > 4.5


def diagnosis(task: str, row: dict) -> dict:
    """One ``evaluate_sets`` row in millimetres and degrees."""
    d = row["hole_perturbation"]
    return {"task": task, "seed": row["seed"], "success": row["success"], "termination": row["termination"],
            "primitives": [[p["name"], p["reason"], round(p["t_exit"], 1)] for p in row["primitives"]],
            "hole_error_mm_deg": [round(v * 1000, 2) for v in d[:3]] + [round(math.degrees(v), 2) for v in d[3:]],
            "final_tip_in_hole_mm": [round(v * 1000, 2) for v in row["final_tip_in_hole"]]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", required=True, help="task or comma list")
    ap.add_argument("--params", default="expert", help="expert | mid | a parameter YAML file")
    ap.add_argument("--seeds", default="5000-5039")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    try:
        tasks = args.task.split(",")
        library = TaskLibrary.load()
        for t in tasks:
            library[t]
        params = {t: named_params(args.params, t) for t in tasks}
        seeds = parse_seeds(args.seeds)
    except (ValueError, KeyError) as exc:
        print(f"failures: {exc}", file=sys.stderr)
        return 2
    rows = [diagnosis(t, r) for t in tasks for r in evaluate_sets(t, [params[t]], seeds, args.workers)[0]]
    for r in rows:
        print(json.dumps(r))
    for t in tasks:
        mine = [r for r in rows if r["task"] == t]
        failed = [r for r in mine if not r["success"]]
        never_found = [r for r in failed if "hole_found" not in [p[1] for p in r["primitives"]]]
        edge = lambda rs: sum(near_edge(r["hole_error_mm_deg"]) for r in rs)   # noqa: E731
        ok = [r for r in mine if r["success"]]
        print(f"# {t}: {len(ok)}/{len(mine)} seated; of {len(failed)} failures {len(never_found)} never found "
              f"the hole; near the edge of the error: {edge(failed)}/{len(failed)} failures, "
              f"{edge(ok)}/{len(ok)} successes", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
