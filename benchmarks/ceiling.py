"""Benchmark (issue 6): how high can a task's success rate go inside Table 1? A grid search.

Learning is judged against a target rate; this asks what the primitives of eq. 4-7 reach at all
on a task when a person (or a search) may pick any Table-1 values. A grid over a few parameters
around a base set (the hand-tuned expert by default) is evaluated on *development* hole poses;
the best few grid points and the base are then evaluated again on *confirmation* poses that the
grid never saw, so the reported ceiling is not the luck of the poses it was chosen on (the best
of N noisy points is biased up on the poses that chose it).

Both seed ranges come from the hand-check block (0-9,999 of ``core/learning/seeds.py``), never from a
training or evaluation block. Rows (one per evaluated point and phase) are appended to --out.

    .venv/bin/python benchmarks/ceiling.py --task rj45 \\
        --grid 'search_amplitude_x+search_amplitude_y=0.006,0.007,0.008,0.009,0.01;search_depth=0.008,0.012,0.016' \\
        --dev-seeds 5100-5119 --confirm-seeds 5200-5239 --top 3 --out results/bench_ceiling.jsonl

``--grid``: ``;``-separated axes, each ``name=v1,v2,...``; ``a+b=v,...`` ties parameters to one
value (both search amplitudes, say). The grid is the product of the axes; ``--grid`` repeated
gives the union of several grids (a parameter set in two of them is evaluated once).
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import sys
import time
from collections import Counter

from primlafd_ros.core.params import named_params
from primlafd_ros.core.learning.seeds import parse_seeds
from primlafd_ros.core.params import NAMES, ParameterError
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.learning.evaluation import evaluate_sets


def parse_grid(spec: str) -> list[dict]:
    """``'a+b=1,2;c=3'`` -> ``[{a:1,b:1,c:3}, {a:2,b:2,c:3}]`` (names checked against Table 1)."""
    axes = []
    for part in filter(None, (p.strip() for p in spec.split(";"))):
        if "=" not in part:
            raise ValueError(f"grid axis {part!r}: expected name=v1,v2,...")
        names, values = part.split("=", 1)
        names = [n.strip() for n in names.split("+")]
        unknown = [n for n in names if n not in NAMES]
        if unknown:
            raise ValueError(f"grid axis {part!r}: unknown parameter(s) {', '.join(unknown)}")
        try:
            vals = [float(v) for v in values.split(",")]
        except ValueError:
            raise ValueError(f"grid axis {part!r}: values must be numbers") from None
        axes.append([(names, v) for v in vals])
    if not axes:
        raise ValueError("empty grid")
    return [{n: v for names, v in combo for n in names} for combo in itertools.product(*axes)]


def _row(task, base, change, phase, seeds, results) -> dict:
    return {"task": task, "base": base, "change": change, "phase": phase,
            "seeds": [seeds[0], seeds[-1]], "successes": sum(r["success"] for r in results),
            "trials": len(results),
            "failures": dict(Counter(r["termination"] for r in results if not r["success"])),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores", "date": time.strftime("%Y-%m-%d")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", required=True)
    ap.add_argument("--base", default="expert", help="expert | mid | a parameter YAML file")
    ap.add_argument("--grid", action="append", required=True,
                    help="axes of one grid; repeat --grid for a union of grids")
    ap.add_argument("--dev-seeds", default="5100-5119")
    ap.add_argument("--confirm-seeds", default="5200-5239")
    ap.add_argument("--top", type=int, default=3, help="grid points re-evaluated on the confirmation poses")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default="results/bench_ceiling.jsonl")
    args = ap.parse_args()
    try:
        TaskLibrary.load()[args.task]
        base = named_params(args.base, args.task)
        changes, points = [], []
        for spec in args.grid:
            for c in parse_grid(spec):
                p = base.replace(**c)
                if p not in points:          # the same parameter set from two grids: once
                    changes.append(c)
                    points.append(p)
        dev, confirm = parse_seeds(args.dev_seeds), parse_seeds(args.confirm_seeds)
        if set(dev) & set(confirm):
            raise ValueError("development and confirmation seeds overlap")
        if max(dev + confirm) >= 10_000:
            raise ValueError("use hand-check seeds (0-9,999): the other blocks belong to demonstrations, "
                             "training and evaluation")
    except (ValueError, ParameterError, KeyError) as exc:
        print(f"ceiling: {exc}", file=sys.stderr)
        return 2

    t0 = time.perf_counter()
    rows = []
    dev_results = evaluate_sets(args.task, points, dev, args.workers)
    for change, res in zip(changes, dev_results):
        rows.append(_row(args.task, args.base, change, "dev", dev, res))
        print(f"dev  {rows[-1]['successes']:3d}/{len(dev)}  {change}", flush=True)
    ranked = [i for i in sorted(range(len(points)), key=lambda i: -rows[i]["successes"]) if points[i] != base]
    chosen = [({}, base)] + [(changes[i], points[i]) for i in ranked[:max(0, args.top)]]
    for (change, _), res in zip(chosen, evaluate_sets(args.task, [p for _, p in chosen], confirm, args.workers)):
        rows.append(_row(args.task, args.base, change, "confirm", confirm, res))
        print(f"conf {rows[-1]['successes']:3d}/{len(confirm)}  {change or '(base)'}", flush=True)
    with open(args.out, "a") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")
    print(f"{len(rows)} rows -> {args.out} ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
