"""One episode over the node graph: mujoco_bridge + impedance_controller + primitive_policy as
three processes in lock-step sim time (or two, with the controller in the bridge's loop), driven
through their services (what the optimizer does)."""
from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from std_srvs.srv import Trigger

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.error_bound import ErrorBound
from primlafd_ros.core.skills.primitives import PolicyConfig
from primlafd_ros.core.robot.description import RobotDescription, robot_parameter
from primlafd_ros.core.learning.skill_file import policy_parameters
from primlafd_ros.recording.messages import pose_vector
from primlafd_ros.ros.client import NodeNotAnswering, RosClient
from primlafd_ros.ros.graph import Graph


def start_robot(graph: Graph, task: str, seed: int, tasks_file: str = "", lockstep: bool = True,
                in_loop_controller: bool = False, robot: RobotDescription | None = None,
                policy_lockstep: bool = True, rate: float = 1.0, realtime_priority: int = 0,
                pose_error: ErrorBound | None = None) -> None:
    """The simulated robot (``robot``: its description, None the FANUC) and its impedance
    controller: two processes over DDS (one torque per joint state), or one with the controller in
    the bridge's loop (``in_loop_controller``). ``policy_lockstep=False``: the bridge does not wait
    for the skill's ticks (``policy_period`` 0; the skill then follows ``/clock`` on its own).
    Real time (``lockstep=False``): the bridge paces ``rate`` x the wall clock, and it and the
    controller run at SCHED_FIFO ``realtime_priority`` where allowed (0: normal scheduling).
    ``pose_error``: the simulated hole's error bound (default the paper's)."""
    common = {"task": task, "tasks_file": tasks_file, "robot": robot_parameter(robot)}
    rt = {} if lockstep else {"realtime_priority": int(realtime_priority)}
    bound = {} if pose_error is None else {"pose_error_translation": float(pose_error.translation),
                                           "pose_error_rotation": float(pose_error.rotation)}
    graph.start("mujoco_bridge", seed=seed, lockstep=lockstep, in_loop_controller=in_loop_controller,
                policy_period=0.1 if policy_lockstep else 0.0, **common, **bound,
                **({} if lockstep else {"rate": float(rate), **rt}))
    if not in_loop_controller:
        graph.start("impedance_controller", **common, **rt)


def start_episode_graph(graph: Graph, task: str, seed: int, tasks_file: str = "", lockstep: bool = True,
                        in_loop_controller: bool = False, robot: RobotDescription | None = None,
                        policy_lockstep: bool = True, rate: float = 1.0, realtime_priority: int = 0,
                        policy: PolicyConfig | None = None):
    """Robot, controller and ``primitive_policy``; in lock-step the policy too (issue 32: a
    graph episode from a reset repeats the in-process one), unless ``policy_lockstep=False``;
    real time (``lockstep=False``): ``rate`` and ``realtime_priority`` as :func:`start_robot`;
    ``policy``: the primitives' time limit and exits (default :class:`PolicyConfig`)."""
    policy_lockstep = bool(lockstep and policy_lockstep)
    start_robot(graph, task, seed, tasks_file, lockstep, in_loop_controller, robot, policy_lockstep, rate,
                realtime_priority, (policy or PolicyConfig()).pose_error)
    graph.start("primitive_policy", use_sim_time=True, lockstep=policy_lockstep, task=task, tasks_file=tasks_file,
                robot=robot_parameter(robot), **policy_parameters(policy or PolicyConfig()))


def run_episode_graph(client: RosClient, params: PrimitiveParams, seed: int | None = None,
                      timeout: float = 300.0, bag_file: str | None = None, reset: bool = True,
                      hole_estimate=None) -> dict:
    """Set the policy's parameters, reset the bridge, (start ``bag_recorder`` on ``bag_file``,
    relative to its output_dir,) execute, (stop the recorder,) and read the ground truth.
    A real cell (``reset=False``): no reset, the policy is given ``hole_estimate`` (4x4), and the
    bridge's ground truth and counters are read only where there is a bridge (else None)."""
    if seed is not None and reset:
        accepted(client.set_parameters("mujoco_bridge", seed=int(seed)), "mujoco_bridge")
    extra = {} if hole_estimate is None else {"hole_estimate": pose_vector(hole_estimate)}
    accepted(client.set_parameters("primitive_policy", **{k: float(v) for k, v in params.items()}, **extra),
             "primitive_policy")
    if reset:
        wait_for_policy_lockstep(client)
        answer = client.call(Trigger, "/mujoco_bridge/reset")
        if not answer.success:
            raise RuntimeError(answer.message)
    sim = reset or client.has_service("/mujoco_bridge/evaluate")
    stats0 = json.loads(client.call(Trigger, "/mujoco_bridge/stats").message) if sim else None
    if bag_file is not None:
        accepted(client.set_parameters("bag_recorder", file_name=bag_file), "bag_recorder")
        started(client.call(Trigger, "/bag_recorder/start", timeout=30), "bag_recorder")
    wall = time.perf_counter()
    result = run_skill(client, "/primitive_policy/execute", timeout)
    wall = time.perf_counter() - wall
    bag = json.loads(started(client.call(Trigger, "/bag_recorder/stop"), "bag_recorder")) if bag_file else None
    truth = json.loads(client.call(Trigger, "/mujoco_bridge/evaluate").message) if sim else None
    stats = json.loads(client.call(Trigger, "/mujoco_bridge/stats").message) if sim else None
    sim_s = stats["time"] - stats0["time"] if sim else None
    return {"success": bool(truth["success"]) if sim else None, "policy_success": bool(result.get("success")),
            "duration_s": result.get("duration_s"), "termination": result.get("termination"),
            "error": result.get("error"), "primitives": result.get("primitives", []),
            "final_tip_in_hole": truth["tip_in_hole"] if sim else None, "wall_s": wall, "sim_s": sim_s,
            "rtf": sim_s / wall if sim and wall > 0 else None,
            "misses": stats["misses"] - stats0["misses"] if sim else None, "bag": bag,
            "policy_misses": stats["policy_misses"] - stats0["policy_misses"] if sim else None,
            "start_error_mm": result.get("start_error_mm"), "start_error_deg": result.get("start_error_deg"),
            "resets": stats["resets"] if sim else None,
            # real time: the loop's timing since the reset (realtime.LoopTiming), its scheduling
            "loop": stats.get("trial") if sim else None, "scheduling": stats.get("scheduling") if sim else None}



def wait_for_policy_lockstep(client: RosClient, node: str = "primitive_policy", timeout: float = 10.0) -> None:
    """Before the first reset: a lock-step skill node (``node``: the policy, the demonstrator) must
    be seen by the bridge (DDS discovery), or the bridge would not hold the reset's state for it
    and simulated time would run on before the skill starts (measured under load: a first
    demonstration that began 1.4 s after its reset). Once per client and node."""
    seen = getattr(client, "_policy_lockstep_seen", set())
    client._policy_lockstep_seen = seen
    if node in seen:
        return
    try:
        wanted = client.get_parameters(node, ["lockstep"]).get("lockstep")
    except (NodeNotAnswering, KeyError, ValueError):
        wanted = False
    end = time.monotonic() + timeout
    while wanted and not json.loads(client.call(Trigger, "/mujoco_bridge/stats").message).get("policy_lockstep"):
        if time.monotonic() > end:
            raise RuntimeError(f"mujoco_bridge did not see {node}'s policy_tick within {timeout:g} s "
                               f"(is the bridge's policy_period 0, or the bridge not in lock-step?)")
        time.sleep(0.05)
    seen.add(node)


def run_skill(client: RosClient, service: str, timeout: float, wait: float = 5.0) -> dict:
    """Call a skill node's episode service; after a reset it refuses ("not_started") until the
    controller's first ee_pose arrives, so ask again for up to ``wait`` seconds."""
    end = time.monotonic() + wait
    while True:
        result = json.loads(client.call(Trigger, service, timeout=timeout).message)
        if result.get("termination") != "not_started" or time.monotonic() > end:
            return result
        time.sleep(0.1)


def started(answer, node: str) -> str:
    if not answer.success:
        raise RuntimeError(f"{node}: {answer.message}")
    return answer.message


def reset_with_the_hole_in_its_fixture(client: RosClient, error: type[Exception] = RuntimeError) -> None:
    """A simulated cell set up as a real one stands: the hole at its nominal pose
    (``hole_error:=false``: a pose error is then the estimate's alone) and one reset."""
    accepted(client.set_parameters("mujoco_bridge", hole_error=False), "mujoco_bridge")
    answer = client.call(Trigger, "/mujoco_bridge/reset")
    if not answer.success:
        raise error(f"the simulated cell did not reset: {answer.message}")


def accepted(results, node: str) -> None:
    bad = [r.reason for r in results if not r.successful]
    if bad:
        raise ValueError(f"{node} refused parameters: {'; '.join(bad)}")


def run_episode_ros(task: str, params: PrimitiveParams, seed: int, tasks_file: str = "",
                    log_dir: str | None = None, bag: str | None = None, in_loop_controller: bool = False,
                    robot: RobotDescription | None = None, real_time: bool = False, rate: float = 1.0,
                    realtime_priority: int = 0, policy: PolicyConfig | None = None) -> dict:
    """Start the three nodes (two with ``in_loop_controller``; and ``bag_recorder`` for
    ``bag``), run one episode, stop them. ``real_time``: the bridge paces the wall clock
    (``rate``; ``realtime_priority`` as :func:`start_robot`) instead of lock-step. ``policy``: the
    primitives' time limit and exits (a skill file's, :attr:`.skill_file.SkillFile.policy`)."""
    log_dir = log_dir or tempfile.mkdtemp(prefix="primlafd_graph_")
    with Graph(log_dir=log_dir) as graph, RosClient() as client:
        start_episode_graph(graph, task, seed, tasks_file, lockstep=not real_time,
                            in_loop_controller=in_loop_controller, robot=robot, rate=rate,
                            realtime_priority=realtime_priority, policy=policy)
        if bag:
            bag_path = Path(bag).expanduser().resolve()
            graph.start("bag_recorder", output_dir=str(bag_path.parent), use_sim_time=True)
        try:
            out = run_episode_graph(client, params, seed, bag_file=bag_path.name if bag else None)
        except NodeNotAnswering as exc:
            dead = graph.dead()
            raise RuntimeError(f"{exc}; " + ("; ".join(dead) if dead else f"logs in {log_dir}")) from None
    out.update(task=task, seed=seed, logs=log_dir)
    return out
