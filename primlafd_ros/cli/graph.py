"""Commands on the node graph: ``graph`` (start bridge, controller, policy, recorder and optimizer;
Ctrl-C stops them) and ``training`` (start, follow, cancel a running optimizer's training).
Both need ROS 2 (the ``ros`` extra), imported at module level through ``ros/``: the dispatcher
loads this module only for these commands."""
from __future__ import annotations

import json
import signal
import sys
import tempfile
import time
from pathlib import Path

from primlafd_ros.cli.common import training_config
from primlafd_ros.cli.output import ProgressBar, interrupted, rounded_times
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.ros.client import RosClient
from primlafd_ros.ros.graph import Graph, ros_environment
from primlafd_ros.ros.insertion_client import InsertionError, load_skill, run_insertions
from primlafd_ros.ros.training_client import (
    call_optimizer,
    ensure_demonstrations,
    follow_training,
    start_training_graph,
)


def cmd_graph(args) -> int:
    lib = TaskLibrary.load(args.tasks_file)
    lib[args.task]
    cfg = training_config(args)
    env = ros_environment()
    out = Path(args.out).expanduser().resolve()
    # what `train` does: the demonstrations the objective or the initial design needs, recorded
    # over the graph (the simulated person and bag_recorder) before the training graph starts
    ensure_demonstrations(cfg, out, args.model, args.demos, args.tasks_file or "", args.robot,
                          announce=lambda text: print(text + " ...", flush=True))
    (out / "logs").mkdir(parents=True, exist_ok=True)
    logs = tempfile.mkdtemp(prefix="graph_", dir=out / "logs")     # the nodes' logs stay with the run
    # SIGTERM and SIGINT stop the graph, also when SIGINT arrives ignored from the parent (a
    # script's background job): like `ros2 launch`, the supervisor always answers Ctrl-C
    signal.signal(signal.SIGTERM, interrupted)
    signal.signal(signal.SIGINT, interrupted)
    with Graph(log_dir=logs, env=env) as graph:
        start_training_graph(graph, cfg, out, args.space or "", args.model, args.demos, args.tasks_file or "",
                             in_loop_controller=args.in_loop_controller, robot=args.robot)
        print(f"graph for task {cfg.task}: {', '.join(f'{n.name} (pid {n.pid})' for n in graph.nodes)}\n"
              f"  logs in {logs}; runs in {out}\n"
              f"  in another shell:\n"
              f"    export ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} "
              f"ROS_AUTOMATIC_DISCOVERY_RANGE={env['ROS_AUTOMATIC_DISCOVERY_RANGE']}\n"
              f"    primlafd training start      # or: ros2 service call /optimizer/start_training std_srvs/srv/Trigger\n"
              f"    primlafd training follow     # or: ros2 topic echo /optimizer/progress\n"
              f"    primlafd training cancel     # or: ros2 service call /optimizer/cancel std_srvs/srv/Trigger\n"
              f"  Ctrl-C stops all of them.", flush=True)
        try:
            while not graph.dead():
                time.sleep(0.5)
            print("primlafd graph: " + "; ".join(graph.dead()), file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print("stopping the graph", file=sys.stderr)
        finally:
            # a second signal while the nodes stop (a script's `kill` then its exit trap's, Ctrl-C
            # twice) must not cut their stopping short: measured, it left three nodes running
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    return 0


def cmd_training(args) -> int:
    """Talk to a running optimizer node (``primlafd graph``, the launch file)."""
    ros_environment()
    with RosClient() as client:
        if args.action == "cancel":
            answer = call_optimizer(client, "cancel", args.timeout)
            print(answer.message)
            return 0 if answer.success else 1
        if args.action == "start" and not args.follow:
            answer = call_optimizer(client, "start_training", args.timeout, retrying=True)
            print(answer.message)
            return 0 if answer.success else 2

        bar = ProgressBar()

        def show(event):
            if args.json:
                print(json.dumps(event), flush=True)
            else:
                bar(event)
        last = follow_training(client, progress=show, start=args.action == "start")
        print(json.dumps(last))
        return 0 if last["state"] == "finished" else 1


def cmd_insert(args) -> int:
    """``primlafd insert``: N insertions with a learned skill on the running cell, then its statistics."""
    ros_environment()
    with RosClient() as client:
        if not client.wait_for_services(["/primitive_policy/execute"], 30):
            print("no primitive_policy is running (start a graph, the launch file or the cell's nodes)",
                  file=sys.stderr)
            return 2
        task = args.task or client.get_parameters("primitive_policy", ["task"])["task"]
        nominal = TaskLibrary.load(args.tasks_file)[task].nominal_hole_pose.matrix()

        def show(row):
            print(json.dumps(rounded_times(row)) if args.json else
                  f"insertion {row['seed']}: {row['termination']} after {row['duration_s']:.1f} s"
                  + (f" (ground truth: {'seated' if row['truth_success'] else 'not seated'})"
                     if "truth_success" in row else ""), flush=True)
        try:
            load_skill(client, args.skill)
            out = run_insertions(client, nominal, range(args.first_seed, args.first_seed + args.n), args.hole,
                                 args.retract, progress=show, pose_error=args.pose_error)
        except InsertionError as exc:
            print(f"primlafd insert: {exc}", file=sys.stderr)
            return 2
    mine = rounded_times(next((s for s in out["stats"]["skills"] if s["skill"] == out["stats"]["skill"]), {}))
    print(json.dumps(mine) if args.json else
          f"{mine.get('seated')} of {mine.get('insertions')} seated with {out['stats']['skill']}; "
          f"time to seat median {mine.get('seat_time_median_s')} s, p90 {mine.get('seat_time_p90_s')} s; "
          f"terminations {mine.get('terminations')}")
    return 0

