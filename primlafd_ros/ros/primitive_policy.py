"""``primitive_policy``: the insertion primitives of paper §3.2 at 10 Hz on sim time.

``~/execute`` (std_srvs/Trigger) runs one episode and answers when it ends: ``success`` is the
policy's own success condition, ``message`` is JSON {success, duration_s, termination,
primitives}. The 21 Table-1 parameters and the default preset's extension (the guided search
and aligning insertion: ``search_lead_depth``, ``search_dip_depth``, ``search_dwell_time``,
``alignment_gain``; 0 = eq. 6-7) are declared parameters whose descriptors carry their ranges,
so ROS itself refuses an out-of-range ``ros2 param set``; each episode uses the values at its
start. Subscribes ``ee_pose`` and ``ft_sensor/wrench``; publishes
``impedance_controller/target_pose``, ``impedance_controller/target_stiffness`` and ``~/state``
(the active primitive). If the controller stops sending ``ee_pose`` for ``observation_timeout``
wall-clock seconds mid-episode, the episode ends with termination ``no_observations``; if the
controller reports a safety limit (``impedance_controller/safety``), with ``fault: wrench_limit``.

A real cell (issue 21): ``hole_estimate`` ([x, y, z, qw, qx, qy, qz], base frame; default the
task's nominal pose) is the hole pose the policy works from, as a pose estimator would give it;
one further from the nominal pose than ``max_estimate_translation`` (m) / ``max_estimate_rotation``
(rad) on any axis is refused, naming the axis. Each episode publishes the estimate it uses on
``~/hole_estimate`` (PoseStamped, latched: the trial bags carry it) and reports
``start_error_mm`` / ``start_error_deg`` (its first pose against the start pose: the nominal
hole frame * ``core.tasks.START_OFFSET``). ``~/retract`` (Trigger) takes the peg out along the
estimated hole axis and back to the start pose (``core.retraction``); it fails with termination
``stuck`` if the peg does not come free.
"""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_srvs.srv import Trigger

from primlafd_ros.core.params import NAMES, SPECS, ParameterError, PrimitiveParams
from primlafd_ros.core.policy import InsertionPolicy
from primlafd_ros.core.pose_error import EstimateError, Perturbation, check_estimate
from primlafd_ros.core.primitives import PolicyConfig
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.retraction import Retraction, pose_distance, start_pose
from primlafd_ros.core.sensor_mounting import sensor_mounting
from primlafd_ros.core.tasks import START_OFFSET
from primlafd_ros.recording import messages
from primlafd_ros.ros import node_main
from primlafd_ros.ros.skill_node import SkillNode


def default_params(task: str) -> PrimitiveParams:
    """The task's hand-found expert set if there is one, else the Table-1 mid-range."""
    try:
        return PrimitiveParams.load(config_path("expert_params.yaml"), key=task)
    except ParameterError:
        return PrimitiveParams.mid_range()


class PrimitivePolicyNode(SkillNode):
    SERVICE = "~/execute"

    def __init__(self, **kwargs):
        super().__init__("primitive_policy", **kwargs)
        self.declare_parameter("time_limit", PolicyConfig.time_limit)
        defaults = default_params(self.get_parameter("task").value)
        for name in NAMES:
            s = SPECS[name]
            where = "Table 1" if s.table_1 else "default preset's extension of Table 1; 0 = the paper's primitive"
            self.declare_parameter(name, defaults[name], ParameterDescriptor(
                description=f"{s.symbol} [{s.unit}]: {s.description} ({where})",
                floating_point_range=[FloatingPointRange(from_value=s.low, to_value=s.high, step=0.0)]))
        self.config = PolicyConfig(time_limit=float(self.get_parameter("time_limit").value))
        nominal = self.task().nominal_hole_pose.matrix()
        self.declare_parameter("hole_estimate", messages.pose_vector(nominal))
        self.declare_parameter("max_estimate_translation", Perturbation.max_translation)
        self.declare_parameter("max_estimate_rotation", Perturbation.max_rotation)
        self.pub_estimate = self.create_publisher(PoseStamped, "~/hole_estimate",
                                                  QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_service(Trigger, "~/retract", self.on_retract, callback_group=MutuallyExclusiveCallbackGroup())
        self.estimate = nominal           # what the last episode used (the retraction pulls along its axis)
        self.add_on_set_parameters_callback(self._check_estimate_parameters)

    def _check_estimate_parameters(self, params) -> SetParametersResult:
        """``ros2 param set`` of a bad estimate (or bound) is refused, naming what is wrong."""
        changed = {p.name: p.value for p in params}
        keys = ("hole_estimate", "max_estimate_translation", "max_estimate_rotation")
        if not any(k in changed for k in keys):
            return SetParametersResult(successful=True)
        values = {k: changed.get(k, self.get_parameter(k).value) for k in keys}
        try:
            bounds = [float(values[k]) for k in keys[1:]]
            if not all(math.isfinite(b) and b > 0 for b in bounds):
                raise EstimateError(f"max_estimate_translation / max_estimate_rotation must be finite and > 0, got {bounds}")
            self._estimate_from(values["hole_estimate"], *bounds)
        except (EstimateError, TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def hole_estimate(self) -> np.ndarray:
        """The estimate from ``hole_estimate``, checked against the error the policy was told."""
        return self._estimate_from(self.get_parameter("hole_estimate").value,
                                   float(self.get_parameter("max_estimate_translation").value),
                                   float(self.get_parameter("max_estimate_rotation").value))

    def _estimate_from(self, vector, max_translation: float, max_rotation: float) -> np.ndarray:
        est = messages.pose_from_vector(vector, "hole_estimate")
        bounds = Perturbation(max_translation, max_rotation)
        check_estimate(self.task().nominal_hole_pose.matrix(), est, bounds)
        return est

    def make_skill(self) -> InsertionPolicy:
        params = PrimitiveParams({n: self.get_parameter(n).value for n in NAMES})
        task = self.task()
        self.estimate = self.hole_estimate()
        self.pub_estimate.publish(messages.pose_stamped(self.estimate[:3, 3], self.estimate[:3, :3], self.now()))
        return InsertionPolicy(params, task, self.config, hole_pose=self.estimate, sensor=sensor_mounting(
            task, self.robot))

    def start(self) -> np.ndarray:
        return start_pose(self.task().nominal_hole_pose.matrix(), START_OFFSET)

    def episode_extras(self, skill) -> dict:
        first = getattr(self, "first_pose", None)
        if first is None or self.t_start is None:
            return {}
        dist, angle = pose_distance(*first, self.start())
        return {"start_error_mm": round(dist * 1e3, 3), "start_error_deg": round(math.degrees(angle), 3)}

    async def on_retract(self, request, response):
        return await self.run_skill(lambda: Retraction(self.estimate, self.start()), response)


def main(args=None) -> None:
    node_main.run(PrimitivePolicyNode, "primitive_policy", args)


if __name__ == "__main__":
    main()
