"""Benchmark (issue 21): how often the cell's safety limits (core/control/safety.py, the defaults) act, for
parameter sets drawn uniformly from Table 1 and for the default preset's skills.

In-process episodes, the limits on as in every mode. ``random``: per task, --sets parameter sets
uniform in Table 1 (the extension at 0: the paper's primitives; seeded), each on one pose;
``default``: the default preset's start (each task's Table-1 values read off its demonstrations,
``results/start_coverage_1.75.yaml``, with the extension at the middle of its ranges, as
``primlafd train`` starts) on --poses poses per task. Per episode: whether the wrench limit ended
it, how many targets the workspace box clamped and the speed limit slowed, the peak force and
torque of the F/T reading. One JSON row per episode to --out; --table summarises.

    .venv/bin/python benchmarks/safety_limits.py --tasks all --sets 20 --poses 20 --seeds 8500 \\
        --out results/bench_safety_limits.jsonl       # ~10 min, 2 cores
    .venv/bin/python benchmarks/safety_limits.py --table results/bench_safety_limits.jsonl
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))       # the checkout, not an installed copy

from primlafd_ros.core.params import EXTENSION, SPECS, TABLE_1_NAMES, PrimitiveParams  # noqa: E402
from primlafd_ros.core.tasks.library import TaskLibrary  # noqa: E402

EXTENSION_START = {s.name: (s.low + s.high) / 2 for s in EXTENSION}


class Peaks:
    """on_step hook: the largest force and torque norms of the F/T reading."""

    def __init__(self):
        self.force = self.torque = 0.0

    def __call__(self, state, arm, cmd, active):
        w = state.wrench
        self.force = max(self.force, float(np.linalg.norm(w[:3])))
        self.torque = max(self.torque, float(np.linalg.norm(w[3:])))


def _episode(job) -> dict:
    from primlafd_ros.sim.episode import worker_runner
    kind, task, vector, seed = job
    peaks = Peaks()
    r = worker_runner().run(task, PrimitiveParams.from_vector(vector), seed, record=False, on_step=peaks)
    return {"kind": kind, "task": task, "seed": seed, "success": r.success, "termination": r.termination,
            "wrench_limit": r.safety["wrench_limit"], "workspace_clamped": r.safety["workspace_clamped"],
            "speed_limited": r.safety["speed_limited"], "detail": r.safety.get("detail"),
            "peak_force": round(peaks.force, 2), "peak_torque": round(peaks.torque, 3)}


def jobs(tasks, sets: int, poses: int, seed0: int, start_file: Path) -> list:
    from primlafd_ros.core.resources import read_yaml
    rng = np.random.default_rng(seed0)
    starts = read_yaml(start_file, "start", ValueError)
    out = []
    for task in tasks:
        for k in range(sets):
            values = {n: float(rng.uniform(SPECS[n].low, SPECS[n].high)) for n in TABLE_1_NAMES}
            out.append(("random", task, PrimitiveParams(values).vector(), seed0 + k))
        start = PrimitiveParams({**starts[task], **EXTENSION_START})
        out += [("default", task, start.vector(), seed0 + 1000 + k) for k in range(poses)]
    return out


def table(path: Path) -> None:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    print("| parameters | episodes | ended by the wrench limit | any target clamped to the box | any target speed-limited | "
          "peak force median / p95 / max | peak torque median / max |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for kind in ("random", "default"):
        rs = [r for r in rows if r["kind"] == kind]
        if not rs:
            continue
        f = sorted(r["peak_force"] for r in rs)
        t = sorted(r["peak_torque"] for r in rs)
        n = len(rs)
        print(f"| {kind} | {n} | {sum(r['wrench_limit'] > 0 for r in rs)} | {sum(r['workspace_clamped'] > 0 for r in rs)} | "
              f"{sum(r['speed_limited'] > 0 for r in rs)} | {statistics.median(f):.1f} / {f[int(0.95 * (n - 1))]:.1f} / "
              f"{f[-1]:.1f} N | {statistics.median(t):.2f} / {t[-1]:.2f} N m |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", default="all")
    ap.add_argument("--sets", type=int, default=20)
    ap.add_argument("--poses", type=int, default=20)
    ap.add_argument("--seeds", type=int, default=8500, help="first pose seed (hand-check seeds: not training's)")
    ap.add_argument("--start", type=Path, default=Path("results/start_coverage_1.75.yaml"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("results/bench_safety_limits.jsonl"))
    ap.add_argument("--table", type=Path)
    a = ap.parse_args()
    if a.table:
        table(a.table)
        return
    tasks = list(TaskLibrary.load().names()) if a.tasks == "all" else a.tasks.split(",")
    work = jobs(tasks, a.sets, a.poses, a.seeds, a.start)
    with mp.get_context("spawn").Pool(a.workers) as pool, a.out.open("a") as f:
        for row in pool.imap(_episode, work, chunksize=1):
            f.write(json.dumps(row) + "\n")
            f.flush()
    table(a.out)


if __name__ == "__main__":
    main()
