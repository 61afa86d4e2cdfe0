"""Benchmark (issue 32): does a graph episode repeat the in-process one, also under load, and
what does the policy's lock-step cost?

Per task, one graph (``mujoco_bridge`` + ``impedance_controller`` in the bridge's loop or as its
own process + ``primitive_policy`` + ``bag_recorder``); per seed and parameter set, the in-process
episode (the reference) and the graph episode from a reset, compared with
``learning.repeatability.compare`` (termination, success, duration within one tick, TCP within
0.1 mm at every 10 Hz tick). Parameter sets: ``expert`` (config/expert_params.yaml) and
``start`` (each task's demonstration start, ``--starts`` YAML as benchmarks/reliability.py wrote
it). ``--hog``: a busy process pinned to CPU 0 runs beside the graph. ``--policy free`` runs the
graph as before issue 32 (the bridge does not wait for the policy; it follows ``/clock``): the
cost comparison is ``--policy lockstep,free`` in one run (rtf per episode, sim s / wall s).
Each graph's first episode is a warm-up (a fresh bag_recorder may miss the first poses while
DDS matches it), not counted. Rows go to --out as JSON lines; --table prints the summary.

    .venv/bin/python benchmarks/lockstep.py --tasks all --seeds 15000-15004 --modes in_loop,topic --out results/bench_lockstep.jsonl
    .venv/bin/python benchmarks/lockstep.py --tasks all --seeds 15000-15004 --modes in_loop --hog --out results/bench_lockstep.jsonl
    .venv/bin/python benchmarks/lockstep.py --tasks round,rj45 --seeds 15010-15014 --params start --policy lockstep,free --out results/bench_lockstep_cost.jsonl
    .venv/bin/python benchmarks/lockstep.py --table results/bench_lockstep.jsonl
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))       # the checkout, not an installed copy
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import yaml  # noqa: E402

from primlafd_ros.core.params import PrimitiveParams  # noqa: E402
from primlafd_ros.core.resources import config_path  # noqa: E402
from primlafd_ros.core.learning.seeds import parse_seeds  # noqa: E402
from primlafd_ros.core.tasks.library import TaskLibrary  # noqa: E402
from primlafd_ros.learning.repeatability import compare, tick_positions  # noqa: E402
from primlafd_ros.sim.episode import EpisodeRunner  # noqa: E402

HOG = "while True:\n    pass\n"


def parameter_sets(task: str, which: list[str], starts: Path) -> dict:
    out = {}
    for name in which:
        if name == "expert":
            out[name] = PrimitiveParams.load(config_path("expert_params.yaml"), key=task)
        elif name == "start":
            out[name] = PrimitiveParams(yaml.safe_load(starts.read_text())[task])
        else:
            raise SystemExit(f"unknown parameter set {name!r}: expert | start")
    return out


def start_hog() -> subprocess.Popen:
    return subprocess.Popen(["taskset", "-c", "0", sys.executable, "-c", HOG])


def run_task(task: str, seeds: list[int], sets: dict, mode: str, policy: str, hog: bool, out) -> None:
    from primlafd_ros.ros.client import RosClient
    from primlafd_ros.ros.episode_client import run_episode_graph, start_episode_graph
    from primlafd_ros.ros.graph import Graph

    runner = EpisodeRunner()
    bags = Path(tempfile.mkdtemp(prefix="lockstep_"))
    (bags / "logs").mkdir()
    hog_proc = start_hog() if hog else None
    try:
        with Graph(log_dir=str(bags / "logs")) as graph, RosClient() as client:
            start_episode_graph(graph, task, seeds[0], in_loop_controller=mode == "in_loop",
                                policy_lockstep=policy == "lockstep")
            graph.start("bag_recorder", output_dir=str(bags), use_sim_time=True)
            client.wait_for_services(["/mujoco_bridge/reset", "/primitive_policy/execute", "/bag_recorder/start"], 60)
            first = next(iter(sets.values()))
            run_episode_graph(client, first, seeds[0], bag_file="warmup.mcap")       # not counted
            for seed in seeds:
                for name, params in sets.items():
                    ref = runner.run(task, params, seed)
                    g = run_episode_graph(client, params, seed, bag_file=f"{name}_{seed}.mcap")
                    row = {"task": task, "seed": seed, "params": name, "mode": mode, "policy": policy, "hog": hog,
                           **compare(ref, g, tick_positions(g["bag"]["path"])),
                           "rtf": round(g["rtf"], 3), "misses": g["misses"], "policy_misses": g["policy_misses"]}
                    print(json.dumps(row), flush=True)
                    out.write(json.dumps(row) + "\n")
                    out.flush()
    finally:
        if hog_proc is not None:
            hog_proc.terminate()
            hog_proc.wait(timeout=10)


def table(path: Path) -> None:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["mode"], r["policy"], r["hog"]), []).append(r)
    print("| controller | policy | CPU hog | episodes | repeat | same termination and success | "
          "duration within a tick | worst TCP deviation, mm | rtf (median) | policy misses |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for (mode, policy, hog), rs in sorted(groups.items()):
        same = sum(r["termination"][0] == r["termination"][1] and r["success"][0] == r["success"][1] for r in rs)
        dur = sum(r["duration_s"][1] is not None and abs(r["duration_s"][0] - r["duration_s"][1]) <= 0.1 + 1e-6
                  for r in rs)
        dev = [r["max_deviation_mm"] for r in rs if r["max_deviation_mm"] is not None]
        print(f"| {mode} | {policy} | {'yes' if hog else 'no'} | {len(rs)} | {sum(r['repeats'] for r in rs)} | "
              f"{same} | {dur} | {max(dev):.3g} | {statistics.median(r['rtf'] for r in rs):.2f} | "
              f"{sum(r['policy_misses'] or 0 for r in rs)} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", default="all")
    ap.add_argument("--seeds", default="15000-15004")
    ap.add_argument("--params", default="expert,start")
    ap.add_argument("--starts", default=str(Path(__file__).resolve().parents[1] / "results/bench_reliability_starts.yaml"))
    ap.add_argument("--modes", default="in_loop,topic", help="in_loop | topic (the controller as its own process)")
    ap.add_argument("--policy", default="lockstep", help="lockstep | free (before issue 32), comma-separated")
    ap.add_argument("--hog", action="store_true", help="a busy process pinned to CPU 0 beside the graph")
    ap.add_argument("--out", default="results/bench_lockstep.jsonl")
    ap.add_argument("--table")
    args = ap.parse_args()
    if args.table:
        table(Path(args.table))
        return
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
    tasks = TaskLibrary.load().names() if args.tasks == "all" else args.tasks.split(",")
    seeds = parse_seeds(args.seeds)
    with open(args.out, "a") as out:
        for task in tasks:
            sets = parameter_sets(task, args.params.split(","), Path(args.starts))
            for mode in args.modes.split(","):
                for policy in args.policy.split(","):
                    run_task(task, seeds, sets, mode, policy, args.hog, out)


if __name__ == "__main__":
    main()
