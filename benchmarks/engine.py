"""Benchmark (issue 23): the quick experiment (config/experiment_quick.yaml) with the local process
pool and with Ray on this machine, one after the other in one run, and what a job costs in Ray.

Per engine: the experiment's wall time from a fresh output directory (demonstrations included),
the engine's start-up, the sum of the jobs' own wall times (``result.json`` ``wall_s``) and the
scheduling cost per job, ``(wall x slots - sum of job walls) / jobs`` (idle slots while a job
waits on its inputs count too, equally for both engines), and per arm (preset) its jobs' own wall
(timing.json's ``arms``). Also the round trip of an empty task
(submit -> result, median of --empty) on each engine. The two tables must be identical (checked).
One JSON row per engine to --out.

    .venv/bin/python benchmarks/engine.py --out results/bench_engine.jsonl     # ~20 min on 2 cores
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))       # the checkout, not an installed copy

from primlafd_ros.learning.engine import open_engine  # noqa: E402
from primlafd_ros.learning.experiment import ExperimentConfig, plan, run_experiment  # noqa: E402
from primlafd_ros.learning.experiment.results import arm_timing  # noqa: E402
from primlafd_ros.core.resources import config_path  # noqa: E402


def _empty(x):
    return x


def round_trip_ms(engine, n: int) -> float:
    engine.submit(_empty, 0).result()                  # a warm worker
    times = []
    for i in range(n):
        t = time.perf_counter()
        engine.submit(_empty, i).result()
        times.append(1e3 * (time.perf_counter() - t))
    return round(statistics.median(times), 3)


def run(name: str, cfg: ExperimentConfig, out: Path, empty: int) -> dict:
    t = time.perf_counter()
    engine = open_engine(name, None, cfg.workers)
    startup = time.perf_counter() - t
    try:
        rt = round_trip_ms(engine, empty)
        t = time.perf_counter()
        s = run_experiment(cfg, out, log=lambda *_: None, engine=engine)
        wall = time.perf_counter() - t
    finally:
        engine.close()
    if s["failed"]:
        raise SystemExit(f"{name}: jobs failed: {s['failed']}")
    results = [json.loads((out / j.key / "result.json").read_text()) for j in plan(cfg)]
    job_wall = sum(r["wall_s"] for r in results)
    return {"engine": name, "slots": engine.slots, "jobs": len(results), "startup_s": round(startup, 2),
            "wall_s": round(wall, 1), "sum_job_wall_s": round(job_wall, 1),
            "overhead_per_job_s": round((wall * engine.slots - job_wall) / len(results), 2),
            "empty_task_round_trip_ms": rt, "cores": os.cpu_count(), "arms": arm_timing(cfg, out)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=str(config_path("experiment_quick.yaml")))
    ap.add_argument("--empty", type=int, default=200, help="empty tasks for the round-trip median")
    ap.add_argument("--out", default=None, help="append one JSON row per engine here")
    args = ap.parse_args()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    cfg = ExperimentConfig.load(args.config)
    tmp = Path(tempfile.mkdtemp(prefix="bench_engine_"))
    rows = []
    try:
        for name in ("local", "ray"):
            rows.append(run(name, dataclasses.replace(cfg, engine=name), tmp / name, args.empty))
            print(json.dumps(rows[-1]), flush=True)
        same = (tmp / "local" / "table.md").read_text() == (tmp / "ray" / "table.md").read_text()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    ratio = rows[1]["wall_s"] / rows[0]["wall_s"]
    for r in rows:
        r.update(date=time.strftime("%Y-%m-%d %H:%M"), config=Path(args.config).name, tables_identical=same,
                 ray_over_local_wall=round(ratio, 3))
    print(f"ray / local wall time: {ratio:.3f}; tables identical: {same}")
    if args.out:
        with open(args.out, "a") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
