"""Insert again and again with a learned skill on a running cell (issue 34): the orchestrator's
view. Load the skill on ``primitive_policy`` (``skill`` parameter), then per insertion hand it
the hole pose on ``hole_pose_estimate`` (here: the task's nominal pose off by a seeded error, as
``train --cell real`` does, or the nominal pose), call ``~/execute``, read the ground truth where
the cell is simulated (``/mujoco_bridge/evaluate``, an audit only), and ``~/retract``. No reset:
the peg goes back to the start pose after each insertion."""
from __future__ import annotations

import json

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile
from std_srvs.srv import Trigger

from primlafd_ros.core.robot.pose_error import Perturbation, estimate_from_error
from primlafd_ros.core.skills.error_bound import ErrorBound
from primlafd_ros.recording.messages import pose_stamped
from primlafd_ros.ros.client import RosClient
from primlafd_ros.ros.episode_client import accepted, reset_with_the_hole_in_its_fixture

HOLES = ("seeded", "nominal", "topic")
#: how long to look for the simulation's ground-truth service before taking the cell for a real one
SIM_DISCOVERY_S = 5.0


class InsertionError(RuntimeError):
    """The cell refused the skill, or an insertion could not run."""


def load_skill(client: RosClient, skill: str) -> None:
    result = client.set_parameters("primitive_policy", skill=str(skill))
    if not result[0].successful:
        raise InsertionError(f"primitive_policy refused the skill: {result[0].reason}")


def run_insertions(client: RosClient, nominal: np.ndarray, seeds, hole: str = "seeded", retract: bool = True,
                   timeout: float = 120.0, progress=None, pose_error: ErrorBound | None = None) -> dict:
    """One insertion per seed; rows and the policy's ``~/stats`` at the end. ``pose_error``: the
    bound the policy is told (set on it) and, with ``hole`` seeded, the seeded errors' (default:
    the policy's own)."""
    if hole not in HOLES:
        raise InsertionError(f"unknown hole source {hole!r}: use one of {', '.join(HOLES)}")
    # a simulated cell's ground truth; discovery lags the policy's services by a moment, so it is
    # waited for (a real cell has none: ``insert`` starts SIM_DISCOVERY_S later there)
    sim = client.wait_for_services(["/mujoco_bridge/evaluate"], SIM_DISCOVERY_S)
    if sim:
        _set_up_simulated_cell(client, hole)
    if pose_error is not None:
        accepted(client.set_parameters("primitive_policy", pose_error_translation=float(pose_error.translation),
                                       pose_error_rotation=float(pose_error.rotation)), "primitive_policy")
    told = client.get_parameters("primitive_policy", ["pose_error_translation", "pose_error_rotation"])
    seeded = Perturbation.of(ErrorBound(float(told["pose_error_translation"]), float(told["pose_error_rotation"])))
    publisher = None
    if hole != "topic":
        publisher = client.node.create_publisher(PoseStamped, "/hole_pose_estimate", QoSProfile(depth=1))
        if float(client.get_parameters("primitive_policy", ["hole_estimate_max_age"])["hole_estimate_max_age"]) <= 0:
            client.set_parameters("primitive_policy", hole_estimate_max_age=10.0)
    rows = []
    try:
        for seed in seeds:
            if publisher is not None:
                pose = estimate_from_error(nominal, seeded.sample(seed)) if hole == "seeded" else nominal
                publisher.publish(pose_stamped(pose[:3, 3], pose[:3, :3], 0.0, "base_link"))
                client.spin_for(0.3)            # the policy takes the latest within its age limit
            out = json.loads(client.call(Trigger, "/primitive_policy/execute", timeout=timeout).message)
            if out.get("termination") == "not_started":
                raise InsertionError(f"insertion {seed} refused: {out.get('error')}")
            row = {"seed": seed, "success": bool(out["success"]), "termination": out["termination"],
                   "duration_s": out.get("duration_s")}
            if sim:
                row["truth_success"] = json.loads(client.call(Trigger, "/mujoco_bridge/evaluate").message)["success"]
            if retract:
                back = json.loads(client.call(Trigger, "/primitive_policy/retract", timeout=timeout).message)
                row["retraction"] = back.get("termination")
                if back.get("termination") != "returned":
                    rows.append(row)
                    raise InsertionError(f"the retraction after insertion {seed} failed ({back.get('termination')}):"
                                         f" free the peg and start again")
            rows.append(row)
            if progress:
                progress(row)
    finally:
        if publisher is not None:
            client.node.destroy_publisher(publisher)
    stats = json.loads(client.call(Trigger, "/primitive_policy/stats").message)
    return {"insertions": rows, "stats": stats}


def _set_up_simulated_cell(client: RosClient, hole: str) -> None:
    """A simulated cell never reset since it started (a fresh ``primlafd graph``) holds its arm in
    the brakes with time standing still: reset it once, so it stands as a real cell does, ready,
    and with a seeded or nominal estimate the hole in its fixture at the nominal pose
    (``hole_error:=false``, as ``--cell real`` training sets it: the error is the estimate's, not
    added to one of the bridge's own). A cell reset before (a trial, a previous ``insert``) is
    left as it stands."""
    stats = json.loads(client.call(Trigger, "/mujoco_bridge/stats").message)
    if stats.get("resets"):
        return
    if hole == "topic":                  # the cell's perception places the hole: leave it where it is
        answer = client.call(Trigger, "/mujoco_bridge/reset")
        if not answer.success:
            raise InsertionError(f"the simulated cell did not reset: {answer.message}")
    else:
        reset_with_the_hole_in_its_fixture(client, InsertionError)
