"""Benchmarks of one insertion episode (issue 3). Not a test: numbers for BENCHMARKS.md.

    .venv/bin/python benchmarks/control.py [--seconds-realtime 60] [--out results/bench_control.json]

1. in-process real-time factor of an episode per task (expert parameters, seeds 0-4, median),
   one process, nothing else running; each impedance law (compiled / numpy) with each simulator
   cycle (compiled / python, sim/compiled_cycle.py), interleaved seed by seed;
   and the bare-physics cap of an episode (its own states replayed through mj_step alone:
   the real-time factor a free controller, sensor chain and policy would give on this machine);
2. the controller's cost per 1 ms step (arm model + impedance law) as a ratio to bare mj_step on
   the same states (peg sliding on the plate);
3. the ROS graph in lock-step: real-time factor of full episodes on `round`, with the controller
   as its own node (three processes, a DDS round trip per 1 ms step) and in the bridge's loop
   (two processes, ``--in-loop-controller``), the two modes alternating;
4. real-time mode over 60 s, both modes: bridge + controller paced to the wall clock, torque
   period p50/p99, missed deadlines (steps taken with no new torque) and overruns (steps begun
   more than a period late).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from primlafd_ros.control import compiled_law  # noqa: E402
from primlafd_ros.sim import compiled_cycle  # noqa: E402
from primlafd_ros.core.params import PrimitiveParams  # noqa: E402
from primlafd_ros.core.tasks.library import TaskLibrary  # noqa: E402
from primlafd_ros.sim.episode import EpisodeRunner  # noqa: E402
from primlafd_ros.core.resources import config_path  # noqa: E402
from primlafd_ros.sim.bench import controller_cost, episode_physics_cap  # noqa: E402


LAWS = {"compiled": "1", "numpy": "0"}     # PRIMLAFD_COMPILED_LAW for each (primlafd_ros.control.compiled_law)
CYCLES = {"compiled": "1", "python": "0"}  # PRIMLAFD_COMPILED_CYCLE for each (primlafd_ros.sim.compiled_cycle)


def _law(name: str, cycle: str = "compiled") -> str:
    os.environ["PRIMLAFD_COMPILED_LAW"] = LAWS[name]
    os.environ["PRIMLAFD_COMPILED_CYCLE"] = CYCLES[cycle]
    if name == "compiled" and not compiled_law.available():
        raise SystemExit("the compiled law is not built: reinstall (./bootstrap.sh) with a C compiler")
    if cycle == "compiled" and not compiled_cycle.available():
        raise SystemExit("the compiled cycle is not built: reinstall (./bootstrap.sh) with a C compiler")
    return name


def in_process(tasks, seeds, laws, cycles=("compiled",)):
    """Per task, law and simulator cycle: episodes with the variants interleaved seed by seed
    (same machine state for all), median real-time factor. Each variant runs on its own runner
    (the cycle is chosen when a world and an arm model are made)."""
    variants = [(law, cycle) for cycle in cycles for law in laws]
    runners = {}
    rows = []
    for t in tasks:
        p = PrimitiveParams.load(config_path("expert_params.yaml"), key=t)
        res = {v: [] for v in variants}
        for s in seeds:
            for v in variants:
                _law(*v)
                if v not in runners:
                    runners[v] = EpisodeRunner()
                res[v].append(runners[v].run(t, p, s, record=False))
        for law, cycle in variants:
            rs = res[(law, cycle)]
            rows.append({"task": t, "law": law, "cycle": cycle,
                         "rtf_median": round(statistics.median(r.rtf for r in rs), 1),
                         "episode_sim_s_median": round(statistics.median(r.sim_s for r in rs), 1),
                         "us_per_step_median": round(statistics.median(1e6 * r.wall_s / (r.sim_s / 1e-3) for r in rs), 1),
                         "successes": sum(r.success for r in rs), "trials": len(rs)})
            print(json.dumps(rows[-1]), flush=True)
    return rows


MODES = {"controller_node": False, "controller_in_loop": True}     # in_loop_controller for each


def ros_lockstep(episodes=3, rounds=2):
    """``rounds`` times each mode in turn, a fresh graph of each with ``episodes`` episodes."""
    from primlafd_ros.ros.graph import Graph, ros_environment
    from primlafd_ros.ros.client import RosClient
    from primlafd_ros.ros.episode_client import run_episode_graph, start_episode_graph
    ros_environment()
    p = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")
    out = {m: [] for m in MODES}
    for _ in range(rounds):
        for mode, in_loop in MODES.items():
            with Graph() as g, RosClient() as c:
                start_episode_graph(g, "round", 0, in_loop_controller=in_loop)
                for seed in range(episodes):
                    r = run_episode_graph(c, p, seed=seed)
                    out[mode].append({k: r[k] for k in ("success", "duration_s", "rtf", "misses", "sim_s", "wall_s")})
                    print(json.dumps({"mode": mode, **out[mode][-1]}), flush=True)
    return {m: {"episodes": rs, "rtf_median": round(statistics.median(r["rtf"] for r in rs), 2)} for m, rs in out.items()}


def ros_realtime(seconds, in_loop=False):
    from std_srvs.srv import Trigger
    from primlafd_ros.ros.graph import Graph, ros_environment
    from primlafd_ros.ros.client import RosClient
    ros_environment()
    with Graph() as g, RosClient() as c:
        g.start("mujoco_bridge", task="round", lockstep=False, rate=1.0, in_loop_controller=in_loop)
        if not in_loop:
            g.start("impedance_controller", task="round")
        c.call(Trigger, "/mujoco_bridge/stats", timeout=30)
        time.sleep(3.0)        # the controller connects and takes the brakes off
        s0 = json.loads(c.call(Trigger, "/mujoco_bridge/stats").message)
        t0 = time.monotonic()
        time.sleep(seconds)
        s1 = json.loads(c.call(Trigger, "/mujoco_bridge/stats").message)
        wall = time.monotonic() - t0
    steps = s1["steps"] - s0["steps"]
    return {"seconds": round(wall, 1), "steps": steps, "steps_per_s": round(steps / wall, 1),
            "missed_deadlines": s1["stale"] - s0["stale"],
            "missed_fraction": round((s1["stale"] - s0["stale"]) / max(1, steps), 4),
            "overruns": s1["overruns"] - s0["overruns"],
            "command_period_ms_p50": round(s1["trial"]["command_period_ms_p50"], 3),
            "command_period_ms_p99": round(s1["trial"]["command_period_ms_p99"], 3)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds-realtime", type=float, default=60.0)
    ap.add_argument("--out", default=None)
    ap.add_argument("--skip-ros", action="store_true")
    ap.add_argument("--laws", default="compiled,numpy", help="impedance laws to time, interleaved")
    ap.add_argument("--cycles", default="compiled,python",
                    help="simulator cycles (sim/compiled_cycle.py) to time, interleaved")
    ap.add_argument("--tasks", default="all")
    a = ap.parse_args()
    laws, cycles = a.laws.split(","), a.cycles.split(",")
    tasks = TaskLibrary.load().names() if a.tasks == "all" else a.tasks.split(",")
    report = {"in_process": in_process(tasks, range(5), laws, cycles), "controller_cost": [], "physics_cap": []}
    _law(laws[0], cycles[0])
    runner = EpisodeRunner()
    for t in tasks:          # the real-time factor bare mj_step allows on this machine, per episode
        p = PrimitiveParams.load(config_path("expert_params.yaml"), key=t)
        for s in range(3):
            report["physics_cap"].append(episode_physics_cap(t, p, s, runner))
            print(json.dumps(report["physics_cap"][-1]), flush=True)
    for t in tasks:
        for cycle in cycles:
            for law in laws:
                _law(law, cycle)
                report["controller_cost"].append({**controller_cost(t), "law": law, "cycle": cycle})
                print(json.dumps(report["controller_cost"][-1]), flush=True)
    _law(laws[0], cycles[0])
    if not a.skip_ros:
        report["ros_lockstep"] = ros_lockstep()
        report["ros_realtime"] = {}
        for mode, in_loop in MODES.items():
            report["ros_realtime"][mode] = ros_realtime(a.seconds_realtime, in_loop)
            print(json.dumps({"mode": mode, **report["ros_realtime"][mode]}), flush=True)
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
