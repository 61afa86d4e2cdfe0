"""Benchmark (issue 36): does the controller hold 1 kHz on the wall clock with the driver in
another process?

Per configuration and task, one graph: ``mujoco_bridge`` in real-time mode (``lockstep:=false``,
``rate``) + ``impedance_controller`` + ``primitive_policy`` as three processes (+ ``bag_recorder``
recording each episode with ``--recorder``); expert episodes (config/expert_params.yaml) from a
reset. Per episode the bridge's ``~/stats`` ``trial`` block (since the reset): steps, stale (a
step with no new torque since the last), overruns (a step begun more than a period late), the
torques' arrival period p50 / p99 / max and the gaps over 2 and 5 ms; the CPU each process
used (cores, over the episode's wall time); and the outcome against the lock-step one (the
in-process episode of the same seed, which a lock-step graph episode repeats: issue 32).

``--variants before,after`` in one run: ``before`` runs the controller and the policy from the
commit ``--before`` (default the last one before issue 36) as a user had them, with the bridge
of this checkout (it is the instrument: its ``trial`` statistics) set as it was
(``/clock`` every step, no priority); ``after`` runs everything from this checkout with its
defaults; ``after_priority`` the same with the bridge and the controller at SCHED_FIFO priority
50 (``realtime_priority``; needs root or rtprio). Each graph's first episode is a warm-up (DDS
matching), not counted. ``--bare-loop S``: first, the machine's own floor: a Python loop that
only sleeps to each 1 ms tick, S seconds at normal scheduling and at SCHED_FIFO 50, its lateness
(what no controller on this machine can beat). Rows go to --out as JSON lines; --table prints
the summary.

    .venv/bin/python benchmarks/realtime.py --variants before,after --out results/bench_realtime.jsonl
    .venv/bin/python benchmarks/realtime.py --variants after --rates 0.5 --out results/bench_realtime.jsonl
    .venv/bin/python benchmarks/realtime.py --variants after --recorder --out results/bench_realtime.jsonl
    .venv/bin/python benchmarks/realtime.py --table results/bench_realtime.jsonl
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))                       # the checkout, not an installed copy
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from primlafd_ros.core.params import PrimitiveParams  # noqa: E402
from primlafd_ros.core.resources import config_path  # noqa: E402
from primlafd_ros.core.learning.seeds import parse_seeds  # noqa: E402
from primlafd_ros.sim.episode import EpisodeRunner  # noqa: E402

BEFORE = "5895da5"      # main before issue 36
BEFORE_BRIDGE = {"clock_decimation": 1}      # the bridge as it was: /clock with every step
PRIORITY = 50       # after_priority: the bridge and the controller at SCHED_FIFO 50 (ros2_control's default)


def before_tree(rev: str) -> Path:
    """The package at ``rev`` in a temporary directory (with this checkout's compiled modules)."""
    out = Path(tempfile.mkdtemp(prefix="realtime_before_"))
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "primlafd_ros", "config", "sim_assets"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(out)], input=archive, check=True)
    for so in ROOT.glob("primlafd_ros/*/*.so"):
        shutil.copy(so, out / so.relative_to(ROOT))
    return out


def steal_seconds() -> float:
    """CPU time the hypervisor gave to others while this VM's CPUs wanted it (/proc/stat 'steal')."""
    return int(Path("/proc/stat").read_text().split("\n", 1)[0].split()[8]) / os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_config(variant: str, rate: float, recorder: bool, task: str, seeds: list[int], old: Path | None, out) -> None:
    from std_srvs.srv import Trigger

    from primlafd_ros.ros.client import RosClient
    from primlafd_ros.ros.episode_client import run_episode_graph
    from primlafd_ros.ros.graph import Graph, ros_environment

    params = PrimitiveParams.load(config_path("expert_params.yaml"), key=task)
    runner = EpisodeRunner()
    work = Path(tempfile.mkdtemp(prefix="realtime_"))
    (work / "logs").mkdir()
    env = ros_environment(dict(os.environ))
    old_env = dict(env, PYTHONPATH=str(old)) if old else env
    bridge = dict(BEFORE_BRIDGE) if variant == "before" else {}
    rt = {"realtime_priority": PRIORITY} if variant == "after_priority" else {}
    with Graph(log_dir=str(work / "logs"), env=env, cwd=str(ROOT)) as robot, \
            Graph(log_dir=str(work / "logs"), env=old_env, cwd=str(old or ROOT)) as nodes, RosClient() as client:
        robot.start("mujoco_bridge", task=task, seed=seeds[0], lockstep=False, rate=float(rate), policy_period=0.0,
                    **bridge, **rt)
        nodes.start("impedance_controller", task=task, **rt)
        nodes.start("primitive_policy", use_sim_time=True, lockstep=False, task=task)
        if recorder:
            robot.start("bag_recorder", output_dir=str(work), use_sim_time=True)
        services = ["/mujoco_bridge/reset", "/primitive_policy/execute"] + (["/bag_recorder/start"] if recorder else [])
        client.wait_for_services(services, 60)
        procs = {p.name: p.pid for p in robot.nodes + nodes.nodes}
        for i, seed in enumerate([seeds[0], *seeds]):
            c0, w0, s0 = {n: cpu_seconds(pid) for n, pid in procs.items()}, time.monotonic(), steal_seconds()
            g = run_episode_graph(client, params, seed, bag_file=f"{task}_{seed}_{i}.mcap" if recorder else None)
            trial = json.loads(client.call(Trigger, "/mujoco_bridge/stats").message)["trial"]
            # the controller's own time per cycle (its last 60,000; absent before issue 36)
            cycle = json.loads(client.call(Trigger, "/impedance_controller/stats").message).get("cycle")
            wall = time.monotonic() - w0
            cpu = {n: round((cpu_seconds(pid) - c0[n]) / wall, 3) for n, pid in procs.items()}
            if i == 0:
                continue                                   # warm-up
            ref = runner.run(task, params, seed)
            row = {"variant": variant, "rate": rate, "recorder": recorder, "task": task, "seed": seed,
                   "termination": g["termination"], "success": g["success"],
                   "duration_s": round(g["duration_s"] or 0.0, 3),
                   "lockstep_termination": ref.termination, "lockstep_success": bool(ref.success),
                   "same_outcome": g["termination"] == ref.termination and g["success"] == bool(ref.success),
                   **trial, "stale_share": round(trial["stale"] / max(1, trial["steps"]), 5), "cpu": cpu,
                   "steal_s": round(steal_seconds() - s0, 2), "controller_cycle": cycle}
            print(json.dumps(row), flush=True)
            out.write(json.dumps(row) + "\n")
            out.flush()
    print(f"logs: {work / 'logs'}", file=sys.stderr)


BARE_LOOP = """
import json, os, sys, time
prio = int(sys.argv[2])
if prio:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
late, t, end = [], time.monotonic() + 1e-3, time.monotonic() + float(sys.argv[1])
while t < end:
    d = t - time.monotonic()
    if d > 0:
        time.sleep(d)
    late.append(time.monotonic() - t)
    t += 1e-3
late.sort()
n = len(late)
print(json.dumps({"ticks": n, "late_ms_p50": 1e3 * late[n // 2], "late_ms_p99": 1e3 * late[int(0.99 * n)],
                  "late_ms_max": 1e3 * late[-1], "late_over_1ms": sum(x > 1e-3 for x in late),
                  "late_over_2ms": sum(x > 2e-3 for x in late), "late_over_5ms": sum(x > 5e-3 for x in late)}))
"""


def bare_loop(seconds: float, out) -> None:
    """The machine's floor: a loop that only sleeps to each 1 ms tick, at normal scheduling and at
    SCHED_FIFO 50 (if allowed), and how late it wakes."""
    for prio in (0, PRIORITY):
        run = subprocess.run([sys.executable, "-c", BARE_LOOP, str(seconds), str(prio)], capture_output=True,
                             text=True)
        if run.returncode:
            print(f"bare loop at priority {prio}: {run.stderr.strip().splitlines()[-1]}", file=sys.stderr)
            continue
        row = {"variant": "bare_loop", "priority": prio, "seconds": seconds, **json.loads(run.stdout)}
        print(json.dumps(row), flush=True)
        out.write(json.dumps(row) + "\n")


def table(path: Path) -> None:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    bare = [r for r in rows if r["variant"] == "bare_loop"]
    rows = [r for r in rows if r["variant"] != "bare_loop"]
    if bare:
        print("| the machine's floor: a 1 kHz loop that only sleeps | ticks | late p50 / p99 / max, ms "
              "| late > 1 ms | > 2 ms | > 5 ms |")
        print("|---|---:|---|---:|---:|---:|")
        for r in bare:
            print(f"| {'SCHED_FIFO ' + str(r['priority']) if r['priority'] else 'normal scheduling'} | {r['ticks']} | "
                  f"{r['late_ms_p50']:.3f} / {r['late_ms_p99']:.3f} / {r['late_ms_max']:.2f} | {r['late_over_1ms']} | "
                  f"{r['late_over_2ms']} | {r['late_over_5ms']} |")
        print()
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["variant"], r["rate"], r["recorder"]), []).append(r)
    print("| nodes | rate | recorder | episodes (steal < 0.1 s) | stale steps | overruns "
          "| command period p50 / p99 (worst) / max, ms | gaps > 2 ms | gaps > 5 ms | same outcome as lock-step "
          "| CPU: bridge / controller / policy, cores | steal, s |")
    print("|---|---:|---|---:|---:|---:|---|---:|---:|---:|---|---:|")
    order = {"before": 0, "after": 1, "after_priority": 2}
    for (variant, rate, recorder), rs in sorted(groups.items(),
                                                key=lambda kv: (kv[0][1] != 1.0, kv[0][2], order.get(kv[0][0], 3))):
        for subset, label in ((rs, f"{len(rs)}"), ([r for r in rs if r.get("steal_s", 0) < 0.1], None)):
            if not subset or (label is None and len(subset) == len(rs)):
                continue
            print(_row(variant if label else "", rate, recorder, subset, label or f"({len(subset)})"))
    print()


def _row(variant: str, rate: float, recorder: bool, rs: list, episodes: str) -> str:
    med = statistics.median
    steps, stale = sum(r["steps"] for r in rs), sum(r["stale"] for r in rs)

    def cpu(name):
        return med(r["cpu"].get(name, 0.0) for r in rs)
    return (f"| {variant} | {rate:g} | {'yes' if recorder else 'no'} | {episodes} | {stale} of {steps} "
            f"({100 * stale / max(1, steps):.2f} %) | {sum(r['overruns'] for r in rs)} | "
            f"{med(r['command_period_ms_p50'] for r in rs):.2f} / {med(r['command_period_ms_p99'] for r in rs):.2f}"
            f" ({max(r['command_period_ms_p99'] for r in rs):.2f}) / "
            f"{max(r['command_period_ms_max'] for r in rs):.1f} | "
            f"{sum(r['gaps_over_2ms'] for r in rs)} | {sum(r['gaps_over_5ms'] for r in rs)} | "
            f"{sum(r['same_outcome'] for r in rs)} of {len(rs)} | "
            f"{cpu('mujoco_bridge'):.2f} / {cpu('impedance_controller'):.2f} / {cpu('primitive_policy'):.2f} | "
            f"{sum(r.get('steal_s', 0) for r in rs):.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", default="round,triangle,rj45")
    ap.add_argument("--seeds", default="16000-16003")
    ap.add_argument("--rates", default="1.0")
    ap.add_argument("--recorder", action="store_true", help="bag_recorder records every episode")
    ap.add_argument("--variants", default="after", help="before | after | after_priority (SCHED_FIFO), "
                    "comma-separated (interleaved per task)")
    ap.add_argument("--before", default=BEFORE, help="the commit whose controller and policy are 'before'")
    ap.add_argument("--out", default="results/bench_realtime.jsonl")
    ap.add_argument("--bare-loop", type=float, default=0.0, metavar="S",
                    help="first the machine's floor: a sleeping 1 kHz loop for S s, normal and SCHED_FIFO")
    ap.add_argument("--table")
    args = ap.parse_args()
    if args.table:
        table(Path(args.table))
        return
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
    variants = args.variants.split(",")
    old = before_tree(args.before) if "before" in variants else None
    seeds = parse_seeds(args.seeds)
    try:
        with open(args.out, "a") as out:
            if args.bare_loop > 0:
                bare_loop(args.bare_loop, out)
            for rate in (float(r) for r in args.rates.split(",")):
                for task in args.tasks.split(","):
                    for variant in variants:
                        run_config(variant, rate, args.recorder, task, seeds, old if variant == "before" else None, out)
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


if __name__ == "__main__":
    main()
