"""Record demonstrations over the node graph: bridge + controller + demonstrator + bag_recorder,
one bag per demonstration. Demonstration hole poses use their own seeds (``first_seed`` on, by
default 10000+), apart from training and evaluation seeds."""
from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from std_srvs.srv import Trigger

from ..graph import Graph
from .client import NodeNotAnswering, RosClient
from .episode_client import accepted, run_skill, start_robot, started

DEMO_SEED_BASE = 10_000


def record_demonstrations(task: str, n: int, out_dir: str | Path, first_seed: int = DEMO_SEED_BASE,
                          tasks_file: str = "", max_attempts: int | None = None, progress=print,
                          robot: str = "") -> list[dict]:
    out = Path(out_dir).expanduser().resolve()
    out.mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    logs = tempfile.mkdtemp(prefix="demos_", dir=out / "logs")    # the nodes' logs stay with the bags
    done, attempt = [], 0
    common = {"task": task, "tasks_file": tasks_file, "robot": robot}
    with Graph(log_dir=logs) as g, RosClient() as c:
        start_robot(g, task, first_seed, tasks_file, robot=robot)
        g.start("demonstrator", use_sim_time=True, **common)
        g.start("bag_recorder", output_dir=str(out), use_sim_time=True)
        try:
            while len(done) < n and attempt < (max_attempts or 2 * n):
                seed = first_seed + attempt
                name = f"{task}_demo_{len(done):02d}.mcap"
                accepted(c.set_parameters("mujoco_bridge", seed=seed), "mujoco_bridge")
                started(c.call(Trigger, "/mujoco_bridge/reset", timeout=30), "mujoco_bridge")
                truth = json.loads(c.call(Trigger, "/mujoco_bridge/evaluate").message)
                accepted(c.set_parameters("demonstrator", seed=attempt, hole_xyz=[float(v) for v in truth["hole_xyz"]],
                                     hole_quaternion=[float(v) for v in truth["hole_quaternion"]]), "demonstrator")
                accepted(c.set_parameters("bag_recorder", file_name=name), "bag_recorder")
                started(c.call(Trigger, "/bag_recorder/start", timeout=30), "bag_recorder")
                t = time.perf_counter()
                result = run_skill(c, "/demonstrator/demonstrate", timeout=120)
                info = json.loads(started(c.call(Trigger, "/bag_recorder/stop"), "bag_recorder"))
                ok = json.loads(c.call(Trigger, "/mujoco_bridge/evaluate").message)["success"]
                misses = json.loads(c.call(Trigger, "/mujoco_bridge/stats").message)["misses"]
                attempt += 1
                row = {"bag": info["path"], "seed": seed, "success": ok, "duration_s": result.get("duration_s"),
                       "messages": info["messages"], "wall_s": round(time.perf_counter() - t, 2),
                       "bridge_misses_so_far": misses}
                if ok:
                    done.append(row)
                else:                   # a demonstration must show a success: drop it, try another
                    Path(info["path"]).unlink(missing_ok=True)
                progress(json.dumps(row))
        except NodeNotAnswering as exc:
            raise RuntimeError(f"{exc}; " + ("; ".join(g.dead()) or f"logs in {logs}")) from None
    if len(done) < n:
        raise RuntimeError(f"only {len(done)} of {n} demonstrations succeeded in {attempt} attempts")
    return done
