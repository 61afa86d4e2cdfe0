"""Benchmark (issue 34): a skill inserting again and again on one cell, with no reset, against
the same skill with a reset per trial.

Per task, the skill is the task's demonstration start (``--starts`` YAML as
benchmarks/reliability.py wrote it: what the default preset's training ships in 15 of 16 runs),
written as a skill file. The live cell: ``mujoco_bridge`` (``hole_error:=false``, the controller
in its loop) and ``primitive_policy`` with ``skill:=`` that file, reset once; ``primlafd
insert``'s code (``ros.insertion_client``) hands insertion k the nominal hole pose off by the
seeded error of seed k on ``hole_pose_estimate``, executes, reads the ground truth, retracts.
The reference: the same seeds in-process, a reset per trial (the hole moved by the seed's error
instead: the same relative geometry). Rows to --out (JSON lines), --table prints the summary.

    .venv/bin/python benchmarks/skill_at_work.py --tasks round,rj45 --seeds 21000-21039 --out results/bench_skill_at_work.jsonl
    .venv/bin/python benchmarks/skill_at_work.py --table results/bench_skill_at_work.jsonl
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))       # the checkout, not an installed copy
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from primlafd_ros.core.params import PrimitiveParams  # noqa: E402
from primlafd_ros.core.learning.seeds import parse_seeds  # noqa: E402
from primlafd_ros.core.learning.skill_file import write_ros_parameters  # noqa: E402
from primlafd_ros.core.tasks.library import TaskLibrary  # noqa: E402
from primlafd_ros.sim.episode import EpisodeRunner  # noqa: E402


def live(task: str, skill: Path, seeds: list[int]) -> list[dict]:
    from std_srvs.srv import Trigger

    from primlafd_ros.ros.client import RosClient
    from primlafd_ros.ros.graph import Graph
    from primlafd_ros.ros.insertion_client import load_skill, run_insertions
    logs = tempfile.mkdtemp(prefix="skill_at_work_")
    with Graph(log_dir=logs) as graph, RosClient() as client:
        graph.start("mujoco_bridge", task=task, hole_error=False, in_loop_controller=True)
        graph.start("primitive_policy", task=task, use_sim_time=True, lockstep=True, hole_estimate_max_age=30.0)
        client.wait_for_services(["/mujoco_bridge/reset", "/primitive_policy/execute"], 60)
        assert client.call(Trigger, "/mujoco_bridge/reset").success
        load_skill(client, str(skill))
        out = run_insertions(client, TaskLibrary.load()[task].nominal_hole_pose.matrix(), seeds, "seeded",
                             progress=lambda row: print(json.dumps(row), flush=True))
        resets = json.loads(client.call(Trigger, "/mujoco_bridge/stats").message)["resets"]
    return [dict(r, arm="live, no reset", task=task, resets=resets) for r in out["insertions"]]


def reference(task: str, params: PrimitiveParams, seeds: list[int]) -> list[dict]:
    runner = EpisodeRunner()
    rows = []
    for seed in seeds:
        r = runner.run(task, params, seed, record=False)
        rows.append({"arm": "reset per trial", "task": task, "seed": seed, "success": r.termination == "seated",
                     "truth_success": bool(r.success), "termination": r.termination,
                     "duration_s": round(r.duration_s, 3)})
    return rows


def table(path: Path) -> None:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    print("| task | arm | insertions | seated (ground truth) | seated (policy's call) | time to seat, s (median, p90) |")
    print("|---|---|---:|---:|---:|---:|")
    for key in sorted({(r["task"], r["arm"]) for r in rows}):
        rs = [r for r in rows if (r["task"], r["arm"]) == key]
        t = [r["duration_s"] for r in rs if r["truth_success"] and r["success"]]
        times = f"{statistics.median(t):.1f}, {np.percentile(t, 90):.1f}" if t else "-"
        print(f"| {key[0]} | {key[1]} | {len(rs)} | {sum(r['truth_success'] for r in rs)} | "
              f"{sum(r['success'] for r in rs)} | {times} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", default="round,rj45")
    ap.add_argument("--seeds", default="21000-21039")
    ap.add_argument("--starts", default=str(Path(__file__).resolve().parents[1] / "results/bench_reliability_starts.yaml"))
    ap.add_argument("--out", default="results/bench_skill_at_work.jsonl")
    ap.add_argument("--table")
    args = ap.parse_args()
    if args.table:
        table(Path(args.table))
        return
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
    seeds = parse_seeds(args.seeds)
    starts = yaml.safe_load(Path(args.starts).read_text())
    with open(args.out, "a") as out:
        for task in args.tasks.split(","):
            params = PrimitiveParams(starts[task])
            skill = write_ros_parameters(Path(tempfile.mkdtemp()) / "skill_params.yaml", params, task)
            for row in live(task, skill, seeds) + reference(task, params, seeds):
                out.write(json.dumps(row) + "\n")
            out.flush()


if __name__ == "__main__":
    main()
