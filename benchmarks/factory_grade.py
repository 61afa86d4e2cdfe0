"""Benchmark (issue 44): each task's demonstration start alone (no learning), on fresh hole poses, at
three pose-error bounds: the paper's (+-5 mm, +-6 deg), a tenth of it (a decent camera) and none
(the hole exactly where the robot believes). Per episode: whether the peg seated (ground truth),
whether the policy called it (termination ``seated``), false seats (called, not seated),
wrench-limit ends, the time to seat and the failure class (learning.failures).

The start is what ``primlafd train`` reads off the task's 10 demonstrations (default preset).
The policy is told the bound where the code knows how (``PolicyConfig.pose_error``); code from
before it knew (run this file with that checkout first on ``PYTHONPATH``, ``--arm before``)
runs the same poses with the primitives it has, so both arms meet the same holes.

    .venv/bin/python benchmarks/factory_grade.py --seeds 7000-7019 --out /tmp/fg_dev.jsonl        # development poses
    .venv/bin/python benchmarks/factory_grade.py --seeds 4000-4099 --out results/bench_factory_grade.jsonl
    git worktree add /tmp/before 6545596 && cp benchmarks/factory_grade.py /tmp/before/benchmarks/ && \\
      (cd /tmp/before && .venv/bin/python benchmarks/factory_grade.py --arm before ...)   # with a venv there
    .venv/bin/python benchmarks/factory_grade.py --table results/bench_factory_grade.jsonl
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import statistics
import sys
import tempfile
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))       # the checkout, not an installed copy
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from primlafd_ros.core.learning.seeds import parse_seeds  # noqa: E402
from primlafd_ros.core.learning.training_config import TrainingConfig  # noqa: E402
from primlafd_ros.core.params import PrimitiveParams  # noqa: E402
from primlafd_ros.core.robot.pose_error import Perturbation  # noqa: E402
from primlafd_ros.core.skills.primitives import PolicyConfig  # noqa: E402
from primlafd_ros.core.tasks.library import TaskLibrary  # noqa: E402
from primlafd_ros.learning.failures import classify  # noqa: E402
from primlafd_ros.learning.training import demonstration_params  # noqa: E402
from primlafd_ros.recording.demonstrations import N_DEMONSTRATIONS, ensure_demonstrations  # noqa: E402
from primlafd_ros.sim.episode import EpisodeRunner  # noqa: E402
from primlafd_ros.sim.simulator import Simulator  # noqa: E402

#: (name, mm, deg): the bounds of the Must-show
BOUNDS = (("paper", 5.0, 6.0), ("tenth", 0.5, 0.6), ("none", 0.0, 0.0))
_RUNNERS: dict = {}


def policy_told(mm: float, deg: float) -> PolicyConfig:
    """The default preset's policy told the bound, where this code knows of one."""
    try:
        from primlafd_ros.core.skills.error_bound import ErrorBound
    except ImportError:                          # the primitives from before the bound
        return PolicyConfig()
    return PolicyConfig(pose_error=ErrorBound.from_units(mm, deg))


def _episode(job) -> dict:
    task, bound, mm, deg, values, seed = job
    if bound not in _RUNNERS:
        sim = Simulator(perturbation=Perturbation(mm / 1e3, math.radians(deg)))
        _RUNNERS[bound] = EpisodeRunner(sim, policy_told(mm, deg))
    runner = _RUNNERS[bound]
    r = runner.run(task, PrimitiveParams(values), seed, record=False)
    row = {"task": task, "bound": bound, "seed": seed, "success": r.success, "termination": r.termination,
           "duration_s": round(r.duration_s, 3), "primitives": r.primitives, "final_tip_in_hole": r.final_tip_in_hole,
           "hole_perturbation": [round(v, 7) for v in runner.sim.hole_perturbation().tolist()],
           "wrench_limit": int(r.safety.get("wrench_limit", 0))}
    row["failure_class"] = classify(row)
    del row["primitives"]
    return row


def starts(tasks: list[str], demos: Path) -> dict:
    out = {}
    for t in tasks:
        ensure_demonstrations(t, N_DEMONSTRATIONS, demos / t)
        with tempfile.TemporaryDirectory() as tmp:
            out[t] = demonstration_params(TrainingConfig.preset("default", task=t), demos / t, Path(tmp)).as_dict()
    return out


def run(args) -> None:
    tasks = list(TaskLibrary.load().names()) if args.tasks == "all" else args.tasks.split(",")
    bounds = [b for b in BOUNDS if b[0] in args.bounds.split(",")]
    seeds = parse_seeds(args.seeds)
    start = starts(tasks, Path(args.demos))
    jobs = [(t, b, mm, deg, start[t], s) for b, mm, deg in bounds for t in tasks for s in seeds]
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool, open(args.out, "a") as f:
        for row in pool.imap(_episode, jobs, chunksize=4):
            f.write(json.dumps({"arm": args.arm, **row}) + "\n")
            f.flush()


def p90(values: list[float]) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, math.ceil(0.9 * len(v)) - 1)]


def table(path: str) -> None:
    rows = [json.loads(x) for x in Path(path).read_text().splitlines() if x.strip()]
    print("| error | task | arm | seated | called | false seats | wrench ends | time to seat median / p90 (s) | failures |")
    print("|---|---|---|---|---|---|---|---|---|")
    keys = sorted({(r["bound"], r["task"], r["arm"]) for r in rows},
                  key=lambda k: ([b[0] for b in BOUNDS].index(k[0]), k[1], k[2] != "before"))
    for bound, task, arm in keys:
        rr = [r for r in rows if (r["bound"], r["task"], r["arm"]) == (bound, task, arm)]
        called = [r for r in rr if r["termination"] == "seated"]
        times = [r["duration_s"] for r in called if r["success"]]
        fails = Counter(r["failure_class"] for r in rr if r["failure_class"] != "seated")
        fails.update(f"uncalled ({r['termination']})" for r in rr if r["success"] and r["termination"] != "seated")
        t = f"{statistics.median(times):.1f} / {p90(times):.1f}" if times else "-"
        print(f"| {bound} | {task} | {arm} | {sum(r['success'] for r in rr)}/{len(rr)} | {len(called)} | "
              f"{sum(not r['success'] for r in called)} | {sum(r['wrench_limit'] > 0 for r in rr)} | {t} | "
              f"{', '.join(f'{k} {v}' for k, v in sorted(fails.items())) or '-'} |")
    for bound, _, _ in BOUNDS:
        for arm in sorted({r["arm"] for r in rows}):
            rr = [r for r in rows if r["bound"] == bound and r["arm"] == arm]
            if rr:
                called = [r for r in rr if r["termination"] == "seated"]
                print(f"{bound:6s} {arm:7s} all tasks: seated {sum(r['success'] for r in rr)}/{len(rr)}, called "
                      f"{len(called)}, false seats {sum(not r['success'] for r in called)}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", default="all")
    ap.add_argument("--bounds", default="paper,tenth,none")
    ap.add_argument("--seeds", default="7000-7019", help="hole-pose seeds (development: 7000-7019)")
    ap.add_argument("--arm", default="after", help="a name for the code that runs (before: the earlier checkout)")
    ap.add_argument("--demos", default="/tmp/primlafd_reliability_demos", help="where each task's 10 bags are kept")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/bench_factory_grade.jsonl")
    ap.add_argument("--table", metavar="ROWS", help="print the table of a rows file and exit")
    a = ap.parse_args()
    table(a.table) if a.table else run(a)
