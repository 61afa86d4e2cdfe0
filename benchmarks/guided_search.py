"""Benchmark (issue 20): the guided search against the paper's blind Lissajous, on fresh poses.

Per task, on the same hand-check poses: (1) ``guided``: the demonstration start (the Table-1
values read off the task's demonstrations) with the extension at its reading (the middle of its
ranges: the demonstrations say nothing about it); (2) ``paper``: the same Table-1 values with the
extension off, i.e. eq. 6-7; (3) optionally the paper's primitives with another parameter file
(``--paper-params``, e.g. the grid's best connector sets). Rows (one per episode: success, sim
time to find the opening = the search's exit, termination, engagements) go to --out as JSON
lines; --table prints the summary.

    .venv/bin/python benchmarks/guided_search.py --start results/start_coverage_1.75.yaml \\
        --paper-params results/grid_best_connectors.yaml --seeds 8000-8039 --out results/bench_guided_search.jsonl
    .venv/bin/python benchmarks/guided_search.py --table results/bench_guided_search.jsonl
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))       # the checkout, not an installed copy
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from primlafd_ros.core.params import EXTENSION, EXTENSION_NAMES, PrimitiveParams  # noqa: E402
from primlafd_ros.core.resources import read_yaml  # noqa: E402
from primlafd_ros.learning.evaluation import evaluate_jobs  # noqa: E402

EXTENSION_START = {s.name: (s.low + s.high) / 2 for s in EXTENSION}      # what the demonstration reading gives


def _seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def _search_time(prims: list) -> float | None:
    for p in prims:
        if p["name"] == "search" and p["reason"] == "hole_found":
            return p["t_exit"] - p["t_enter"]
    return None


def run(args) -> None:
    start = read_yaml(args.start, "start file", ValueError)
    other = read_yaml(args.paper_params, "parameter file", ValueError) if args.paper_params else {}
    tasks = args.tasks.split(",") if args.tasks != "all" else list(start)
    seeds = _seeds(args.seeds)
    arms = []
    for t in tasks:
        table1 = {k: v for k, v in start[t].items() if k not in EXTENSION_NAMES}
        arms.append((t, "guided", PrimitiveParams({**table1, **EXTENSION_START})))
        arms.append((t, "paper", PrimitiveParams(table1)))
        if t in other:
            arms.append((t, "paper_grid_best", PrimitiveParams(other[t])))
    jobs = [(t, p, s) for t, _, p in arms for s in seeds]
    rows = evaluate_jobs(jobs, workers=args.workers)
    with open(args.out, "a") as f:
        for i, (t, arm, p) in enumerate(arms):
            for r in rows[i * len(seeds):(i + 1) * len(seeds)]:
                search = next((q for q in r["primitives"] if q["name"] == "search"), {})
                f.write(json.dumps({"task": t, "arm": arm, "seed": r["seed"], "success": r["success"],
                                    "termination": r["termination"], "find_s": _search_time(r["primitives"]),
                                    "engagements": len((search.get("detail") or {}).get("engagements", [])),
                                    "hole_perturbation": r["hole_perturbation"], "params": p.as_dict()}) + "\n")
    table(args.out)


def table(path) -> None:
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    arms = list(dict.fromkeys(r["arm"] for r in rows))
    print("| task | " + " | ".join(f"{a}: success" for a in arms) + " | " +
          " | ".join(f"{a}: find s (median, p90; found/n)" for a in arms) + " |")
    print("|---|" + "---:|" * (2 * len(arms)))
    for t in tasks:
        cells, times = [], []
        for a in arms:
            rr = [r for r in rows if r["task"] == t and r["arm"] == a]
            if not rr:
                cells.append("-"), times.append("-")
                continue
            cells.append(f"{sum(r['success'] for r in rr)}/{len(rr)}")
            ft = sorted(r["find_s"] for r in rr if r["find_s"] is not None)
            times.append(f"{statistics.median(ft):.1f}, {ft[int(0.9 * (len(ft) - 1))]:.1f}; {len(ft)}/{len(rr)}" if ft else f"-; 0/{len(rr)}")
        print(f"| {t} | " + " | ".join(cells) + " | " + " | ".join(times) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--start", help="per-task Table-1 demonstration start (YAML task: {name: value})")
    ap.add_argument("--paper-params", help="per-task parameter sets for a third arm with the paper's primitives")
    ap.add_argument("--tasks", default="all")
    ap.add_argument("--seeds", default="8000-8039")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/bench_guided_search.jsonl")
    ap.add_argument("--table", metavar="ROWS", help="print the table of a rows file and exit")
    args = ap.parse_args()
    if args.table:
        table(args.table)
    else:
        run(args)


if __name__ == "__main__":
    main()
