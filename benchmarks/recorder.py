"""What ``bag_recorder`` costs: CPU of its process, idle and while recording the default topics
of a real-time bridge (~3.1 kHz of messages), with the bridge's own CPU in the same window as
the yardstick. Medians over ``--rounds`` fresh graphs.

    ROS_DOMAIN_ID=78 ../shared/tools/loopback-only .venv/bin/python benchmarks/recorder.py \\
        --rounds 3 --out results/bench_recorder.jsonl
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time


def _cpu_s(pid: int) -> float:
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _share(pids, seconds: float) -> list[float]:
    """Per process: CPU seconds per wall second over ``seconds``, in % of one core."""
    c0, t0 = [_cpu_s(p) for p in pids], time.monotonic()
    time.sleep(seconds)
    dt = time.monotonic() - t0
    return [round(100 * (_cpu_s(p) - c) / dt, 1) for p, c in zip(pids, c0)]


def one_round(window_s: float) -> dict:
    from std_srvs.srv import Trigger
    from primlafd_ros.ros.graph import Graph, ros_environment
    from primlafd_ros.ros.client import RosClient
    ros_environment()
    out = tempfile.mkdtemp(prefix="bench_recorder_")
    with Graph(log_dir=out) as g, RosClient() as c:
        bridge = g.start("mujoco_bridge", task="round", lockstep=False)
        rec = g.start("bag_recorder", output_dir=out, file_name="bench.mcap")
        time.sleep(3.0)                                   # subscribed to what appeared
        idle = _share([rec.pid, bridge.pid], window_s)
        t = time.monotonic()
        ok = c.call(Trigger, "/bag_recorder/start", timeout=30)
        if not ok.success:
            raise RuntimeError(ok.message)
        time.sleep(0.5)
        recording = _share([rec.pid, bridge.pid], window_s)
        info = json.loads(c.call(Trigger, "/bag_recorder/stop", timeout=30).message)
        span = time.monotonic() - t
    return {"idle_recorder_pct": idle[0], "recording_recorder_pct": recording[0], "bridge_pct": recording[1],
            "messages": info["messages"], "messages_per_s": round(info["messages"] / span)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--window", type=float, default=8.0, help="seconds each share is measured over")
    ap.add_argument("--out", default=None, help="append the summary to this JSONL file")
    args = ap.parse_args()
    rows = []
    for _ in range(args.rounds):
        rows.append(one_round(args.window))
        print(json.dumps(rows[-1]), flush=True)
    summary = {"bench": "recorder", "rounds": rows, "cores": os.cpu_count(),
               **{f"median_{k}": statistics.median(r[k] for r in rows) for k in rows[0]}}
    print(json.dumps(summary))
    if args.out:
        with open(args.out, "a") as f:
            f.write(json.dumps(summary) + "\n")


if __name__ == "__main__":
    main()
