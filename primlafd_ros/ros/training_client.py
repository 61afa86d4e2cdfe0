"""The training graph as processes (``primlafd graph``, ``primlafd train --ros``): mujoco_bridge,
impedance_controller, primitive_policy, bag_recorder and optimizer, and a client that starts a
training with ``/optimizer/start_training`` and follows ``/optimizer/progress`` to its end."""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_srvs.srv import Trigger

from primlafd_ros.core.robot.description import RobotDescription, robot_parameter
from primlafd_ros.core.learning.skill_file import policy_parameters
from primlafd_ros.core.learning.training_config import TrainingConfig, TrainingError
from primlafd_ros.recording.demonstrations import N_DEMONSTRATIONS
from primlafd_ros.ros.client import RosClient
from primlafd_ros.ros.demo_recording import record_demonstrations
from primlafd_ros.ros.episode_client import start_robot
from primlafd_ros.ros.graph import Graph
from primlafd_ros.ros.optimizer import progress_from_msg

FINAL = ("finished", "cancelled", "failed")


def start_training_graph(graph: Graph, config: TrainingConfig, out: str | Path, space: str = "",
                         model: str | None = None, demos: str | None = None, tasks_file: str = "",
                         recovery_timeout: float = 60.0, in_loop_controller: bool = False, cell: str = "sim",
                         operator_timeout: float = 0.0, robot: RobotDescription | None = None) -> None:
    common = {"task": config.task, "tasks_file": tasks_file}
    out = str(Path(out).expanduser().resolve())
    start_robot(graph, config.task, 0, tasks_file, in_loop_controller=in_loop_controller, robot=robot,
                pose_error=config.pose_error)
    graph.start("primitive_policy", use_sim_time=True, lockstep=True, **policy_parameters(config.policy()),
                robot=robot_parameter(robot), **common)
    graph.start("bag_recorder", output_dir=out, use_sim_time=True)
    graph.start("optimizer", objective=config.objective, iterations=config.iterations,
                trials_per_iteration=config.trials_per_iteration, seed=config.seed,
                evaluation_trials=config.evaluation_trials, initial_points=config.initial_points,
                preset="default", optimizer=config.optimizer, parameterisation=config.parameterisation,
                progress="true" if config.progress else "false", initial_design=config.initial_design,
                primitives=config.primitives, pairing=config.pairing, paired_objective=config.paired_objective,
                search_space=space or "", output_dir=out, objective_model=model or "", demos_dir=demos or "",
                recovery_timeout=float(recovery_timeout), cell=cell, operator_timeout=float(operator_timeout),
                **common)


def call_optimizer(client: RosClient, service: str, timeout: float, retrying: bool = False):
    """Trigger the optimizer node's ``service`` (``start_training``, ``cancel``): its answer
    (``success``, ``message``). ``retrying``: a node just started may drop the first request."""
    call = client.call_retrying if retrying else client.call
    return call(Trigger, f"/optimizer/{service}", timeout=timeout)


def follow_training(client: RosClient, graph: Graph | None = None, progress=None, timeout: float = 24 * 3600.0,
                    start: bool = True) -> dict:
    """Call ``~/start_training`` (unless ``start`` is False) and return the last progress event."""
    last: dict = {}

    def on_progress(msg: DiagnosticStatus) -> None:
        event = progress_from_msg(msg)
        last.clear()
        last.update(event)
        if progress and "iteration" in event:
            progress(event)

    sub = client.node.create_subscription(DiagnosticStatus, "/optimizer/progress", on_progress,
                                          QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    try:
        if start:
            answer = client.call_retrying(Trigger, "/optimizer/start_training", timeout=10, attempts=3)
            if not answer.success:
                raise TrainingError(answer.message)
            last.clear()
        end = time.monotonic() + timeout
        while last.get("state") not in FINAL:
            client.executor.spin_once(timeout_sec=0.2)
            if graph is not None and graph.dead():
                raise TrainingError("a node of the training graph exited: " + "; ".join(graph.dead()))
            if time.monotonic() > end:
                raise TimeoutError(f"training did not end within {timeout:g} s")
        if last["state"] == "failed":
            raise TrainingError(last.get("error", "training failed"))
        return dict(last)
    finally:
        client.node.destroy_subscription(sub)


def ensure_demonstrations(config: TrainingConfig, out: Path, model: str | None = None, demos: str | None = None,
                          tasks_file: str = "", robot: RobotDescription | None = None, progress=None,
                          announce=None) -> bool:
    """Record the training's demonstrations over the graph into OUT/demos, as ``train`` does
    in-process, where the LfD objective or the initial design needs them and none are given or
    there (``announce(text)`` first). True if it recorded."""
    needs = (config.objective == "lfd" and not model) or config.initial_design == "demonstrations"
    if not needs or demos or sorted((Path(out) / "demos").glob("*.mcap")):
        return False
    if announce:
        announce(f"recording {N_DEMONSTRATIONS} demonstrations of {config.task} over the graph into {out}/demos")
    # with the controller in the bridge's loop (~4x faster): lock-stepped, the demonstrations are
    # the same either way (issue 32: to ~1e-10 m at every tick, test_lockstep.py)
    record_demonstrations(config.task, N_DEMONSTRATIONS, Path(out) / "demos", tasks_file=tasks_file,
                          progress=progress or (lambda row: None), robot=robot, in_loop_controller=True)
    return True


def train_over_graph(config: TrainingConfig, out: str | Path, space: str = "", model: str | None = None,
                     demos: str | None = None, tasks_file: str = "", progress=None,
                     in_loop_controller: bool = False, cell: str = "sim",
                     robot: RobotDescription | None = None) -> dict:
    """``primlafd train --ros``: demonstrations over the graph if LfD or the initial design needs
    them, then training."""
    out = Path(out).expanduser().resolve()
    ensure_demonstrations(config, out, model, demos, tasks_file, robot)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    logs = tempfile.mkdtemp(prefix="train_", dir=out / "logs")    # the nodes' logs stay with the run
    with Graph(log_dir=logs) as graph, RosClient() as client:
        start_training_graph(graph, config, out, space, model, demos, tasks_file,
                             in_loop_controller=in_loop_controller, cell=cell, robot=robot)
        client.wait_for_services(["/optimizer/start_training"], 30)
        return follow_training(client, graph, progress)
