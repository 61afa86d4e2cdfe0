"""Record demonstrations over the node graph: bridge + controller + demonstrator + bag_recorder,
one bag per demonstration. Demonstration hole poses use their own seeds (``first_seed`` on, by
default 10000+), apart from training and evaluation seeds.

``hand=True``: kinesthetic teaching. The simulated person pulls the tool by the teaching handle
with the controller in teach mode, and the bags hold only what a stock recorder on a real cell
writes (:data:`STOCK_TOPICS`); ``primlafd demos capture`` turns them into demonstrations.
``direct_dir`` then also records the same demonstrations the direct way (TCP pose, true hole
pose, phase), for comparison."""
from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from std_srvs.srv import Trigger

from primlafd_ros.core.robot.description import RobotDescription, robot_parameter
from primlafd_ros.ros.client import NodeNotAnswering, RosClient
from primlafd_ros.ros.episode_client import accepted, run_skill, start_robot, started, wait_for_policy_lockstep
from primlafd_ros.ros.graph import Graph

DEMO_SEED_BASE = 10_000
STOCK_TOPICS = ["/joint_states", "/ft_sensor/wrench", "/clock"]   # a real cell's driver and sensor


def record_demonstrations(task: str, n: int, out_dir: str | Path, first_seed: int = DEMO_SEED_BASE,
                          tasks_file: str = "", max_attempts: int | None = None, progress=print,
                          robot: RobotDescription | None = None, hand: bool = False, direct_dir: str | Path | None = None,
                          in_loop_controller: bool = False) -> list[dict]:
    out = Path(out_dir).expanduser().resolve()
    out.mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    logs = tempfile.mkdtemp(prefix="demos_", dir=out / "logs")    # the nodes' logs stay with the bags
    done, attempt = [], 0
    common = {"task": task, "tasks_file": tasks_file, "robot": robot_parameter(robot)}
    with Graph(log_dir=logs) as g, RosClient() as c:
        start_robot(g, task, first_seed, tasks_file, robot=robot, in_loop_controller=in_loop_controller)
        g.start("demonstrator", use_sim_time=True, lockstep=True, hand=hand, **common)
        g.start("bag_recorder", output_dir=str(out), use_sim_time=True, **({"topics": STOCK_TOPICS} if hand else {}))
        recorders = ["bag_recorder"]
        if hand and direct_dir:
            direct = Path(direct_dir).expanduser().resolve()
            direct.mkdir(parents=True, exist_ok=True)
            g.start("bag_recorder", node_name="direct_recorder", output_dir=str(direct), use_sim_time=True)
            recorders.append("direct_recorder")
        try:
            while len(done) < n and attempt < (max_attempts or 2 * n):
                seed = first_seed + attempt
                names = {"bag_recorder": f"{task}_{'teach' if hand else 'demo'}_{len(done):02d}.mcap",
                         "direct_recorder": f"{task}_demo_{len(done):02d}.mcap"}
                accepted(c.set_parameters("mujoco_bridge", seed=seed), "mujoco_bridge")
                wait_for_policy_lockstep(c, "demonstrator")
                started(c.call(Trigger, "/mujoco_bridge/reset", timeout=30), "mujoco_bridge")
                truth = json.loads(c.call(Trigger, "/mujoco_bridge/evaluate").message)
                accepted(c.set_parameters("demonstrator", seed=attempt, hole_xyz=[float(v) for v in truth["hole_xyz"]],
                                     hole_quaternion=[float(v) for v in truth["hole_quaternion"]]), "demonstrator")
                for rec in recorders:
                    accepted(c.set_parameters(rec, file_name=names[rec]), rec)
                    started(c.call(Trigger, f"/{rec}/start", timeout=30), rec)
                t = time.perf_counter()
                result = run_skill(c, "/demonstrator/demonstrate", timeout=120)
                infos = [json.loads(started(c.call(Trigger, f"/{rec}/stop"), rec)) for rec in recorders]
                info = infos[0]
                ok = json.loads(c.call(Trigger, "/mujoco_bridge/evaluate").message)["success"]
                misses = json.loads(c.call(Trigger, "/mujoco_bridge/stats").message)["misses"]
                attempt += 1
                row = {"bag": info["path"], "seed": seed, "success": ok, "duration_s": result.get("duration_s"),
                       "messages": info["messages"], "wall_s": round(time.perf_counter() - t, 2),
                       "bridge_misses_so_far": misses}
                if len(infos) > 1:
                    row["direct_bag"] = infos[1]["path"]
                if ok:
                    done.append(row)
                else:                   # a demonstration must show a success: drop it, try another
                    for i in infos:
                        Path(i["path"]).unlink(missing_ok=True)
                progress(json.dumps(row))
        except NodeNotAnswering as exc:
            raise RuntimeError(f"{exc}; " + ("; ".join(g.dead()) or f"logs in {logs}")) from None
    if len(done) < n:
        raise RuntimeError(f"only {len(done)} of {n} demonstrations succeeded in {attempt} attempts")
    return done
