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

A learned skill at work (issue 34): ``skill:=FILE`` (a training's ``skill.yaml``,
``best_params.yaml`` or ``skill_params.yaml``) sets the parameters at start; ``ros2 param set
skill FILE`` loads another while the node runs; a file of another task, trained on another arm,
missing, or with a parameter out of its range is refused by name and the node keeps its skill
(``core.skill_file``). With ``hole_estimate_max_age`` > 0 each insertion takes the hole pose from
the latest ``hole_pose_estimate`` (PoseStamped, the cell's perception) received within that many
wall-clock seconds, in ``base_frame``; otherwise the insertion is refused, saying why. Every
episode is counted per skill (``core.production``): ``~/stats`` (Trigger, JSON) and
``/diagnostics`` (diagnostic_msgs/DiagnosticArray, after each insertion and every second) with
WARN / ERROR when the success rate over the last ``stats_window`` insertions drops below
``warn_success_rate`` / ``error_success_rate``. ``retract_after:=true`` runs the retraction after
each insertion (its outcome in the answer's ``retraction``), so a cell can insert again and
again with no reset.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_srvs.srv import Trigger

from primlafd_ros.core.params import NAMES, SPECS, ParameterError, PrimitiveParams
from primlafd_ros.core.skills.policy import InsertionPolicy
from primlafd_ros.core.robot.pose_error import EstimateError, Perturbation, check_estimate
from primlafd_ros.core.skills.primitives import PolicyConfig
from primlafd_ros.core.skills.production import LEVEL_NAMES, SkillStats
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.skills.retraction import Retraction, pose_distance, start_pose
from primlafd_ros.core.robot.sensor_mounting import sensor_mounting
from primlafd_ros.core.learning.skill_file import SkillFileError, check_exits, read_skill
from primlafd_ros.core.tasks.library import START_OFFSET
from primlafd_ros.recording import messages
from primlafd_ros.ros import node_main, pose_error_parameters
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
        self.declare_parameter("paper_exits", PolicyConfig.paper_exits, ParameterDescriptor(
            description="end a primitive only by its exit condition of eq. 4-7 (the paper preset); false: also the "
                        "default preset's alignment_timeout and no_contact", read_only=True))
        defaults = default_params(self.get_parameter("task").value)
        for name in NAMES:
            s = SPECS[name]
            where = "Table 1" if s.table_1 else "default preset's extension of Table 1; 0 = the paper's primitive"
            self.declare_parameter(name, defaults[name], ParameterDescriptor(
                description=f"{s.symbol} [{s.unit}]: {s.description} ({where})",
                floating_point_range=[FloatingPointRange(from_value=s.low, to_value=s.high, step=0.0)]))
        self.config = PolicyConfig(time_limit=float(self.get_parameter("time_limit").value),
                                   paper_exits=bool(self.get_parameter("paper_exits").value))
        nominal = self.task().nominal_hole_pose.matrix()
        self.declare_parameter("hole_estimate", messages.pose_vector(nominal))
        self.declare_parameter("max_estimate_translation", Perturbation.max_translation)
        self.declare_parameter("max_estimate_rotation", Perturbation.max_rotation)
        # what the default preset's primitives read how high to approach and how wide to search from
        pose_error_parameters.declare(self, "the error of the hole pose the policy is given (nominal or estimate)")
        self.pub_estimate = self.create_publisher(PoseStamped, "~/hole_estimate",
                                                  QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_service(Trigger, "~/retract", self.on_retract, callback_group=MutuallyExclusiveCallbackGroup())
        self.estimate = nominal           # what the last episode used (the retraction pulls along its axis)
        self.add_on_set_parameters_callback(self._check_estimate_parameters)
        # a learned skill at work (issue 34)
        self.declare_parameter("skill", "")
        self.declare_parameter("hole_estimate_max_age", 0.0)   # s; 0: the hole_estimate parameter
        self.declare_parameter("base_frame", "base_link")
        self.declare_parameter("retract_after", False)
        self.declare_parameter("stats_window", 20)
        self.declare_parameter("warn_success_rate", 0.9)
        self.declare_parameter("error_success_rate", 0.7)
        self.skill_name = "parameters"
        self.stats: dict[str, SkillStats] = {}
        self._perceived = None            # (PoseStamped, monotonic receipt time) from hole_pose_estimate
        self._pending_skill = None        # the skill file the parameter check read, for the post-set callback
        self._loading = False             # _load is setting the parameters (not one by one by a user)
        self.create_subscription(PoseStamped, "hole_pose_estimate", self.on_perceived, QoSProfile(depth=1))
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", QoSProfile(depth=10))
        self.create_service(Trigger, "~/stats", self.on_stats)
        self.create_timer(1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(self._check_skill_parameter)
        self.add_post_set_parameters_callback(self._apply_skill_parameter)
        if self.get_parameter("skill").value:
            self._load(self._read_skill(self.get_parameter("skill").value))

    def _check_estimate_parameters(self, params) -> SetParametersResult:
        """``ros2 param set`` of a bad estimate (or bound) is refused, naming what is wrong."""
        changed = {p.name: p.value for p in params}
        told = pose_error_parameters.check(self, params)
        if not told.successful:
            return told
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

    # ------------------------------------------------------------------ skills
    def _check_skill_parameter(self, params) -> SetParametersResult:
        """``ros2 param set skill FILE``: refused (the node keeps its skill) unless the file fits."""
        for p in params:
            if p.name == "skill" and p.value:
                try:
                    self._pending_skill = self._read_skill(p.value)
                except SkillFileError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _read_skill(self, path):
        """The skill file, refused unless it fits this node's task, arm and exits."""
        skill = read_skill(path, self.get_parameter("task").value, self.robot.source)
        check_exits(skill, self.config)
        return skill

    def _apply_skill_parameter(self, params) -> None:
        names = {p.name for p in params}
        if "skill" in names and self.get_parameter("skill").value:
            self._load(self._pending_skill)          # as the check read it
        elif names & set(NAMES) and not self._loading:
            self.skill_name = "parameters"     # set one by one: no longer the file's skill

    def _load(self, skill) -> None:
        self._loading = True
        try:
            values = [Parameter(n, value=float(v)) for n, v in skill.params.items()]
            if skill.policy is not None:       # the pose-error bound it was learned for
                values += [Parameter("pose_error_translation", value=float(skill.policy.pose_error.translation)),
                           Parameter("pose_error_rotation", value=float(skill.policy.pose_error.rotation))]
            results = self.set_parameters(values)
        finally:
            self._loading = False
        bad = [r.reason for r in results if not r.successful]
        if bad:                                # read_skill checked the ranges: not expected
            self.get_logger().error(f"skill {skill.source} not fully applied: {'; '.join(bad)}")
        self.skill_name = skill.source
        self.get_logger().info(f"skill {skill.source} loaded")

    def current_stats(self) -> SkillStats:
        if self.skill_name not in self.stats:
            self.stats[self.skill_name] = SkillStats(self.skill_name, int(self.get_parameter("stats_window").value))
        return self.stats[self.skill_name]

    def on_stats(self, request, response):
        response.success = True
        response.message = json.dumps({"skill": self.skill_name, "task": self.get_parameter("task").value,
                                       "skills": [s.summary() for s in self.stats.values()]})
        return response

    def publish_diagnostics(self) -> None:
        warn, error = (float(self.get_parameter(n).value) for n in ("warn_success_rate", "error_success_rate"))
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        for stats in self.stats.values() or [self.current_stats()]:
            level = stats.level(warn, error)
            summary = stats.summary()
            rate = summary["recent_success_rate"]
            text = ("no insertions yet" if rate is None else
                    f"{LEVEL_NAMES[level]}: {100 * rate:.0f} % seated over the last {len(stats.recent)}")
            values = [KeyValue(key=k, value=json.dumps(v) if isinstance(v, dict) else str(v))
                      for k, v in summary.items()]
            msg.status.append(DiagnosticStatus(level=bytes([level]), name=f"{self.get_name()}: {stats.skill}",
                                               message=text, hardware_id=self.get_parameter("task").value,
                                               values=values))
        self.pub_diagnostics.publish(msg)

    def on_perceived(self, msg: PoseStamped) -> None:
        self._perceived = (msg, time.monotonic())

    def _perceived_estimate(self, max_age: float) -> np.ndarray:
        """The hole pose the cell's perception gave for this insertion; ValueError if there is
        none recent enough or it is in another frame."""
        if self._perceived is None:
            raise ValueError(f"no hole pose on hole_pose_estimate (hole_estimate_max_age {max_age:g} s)")
        msg, at = self._perceived
        age = time.monotonic() - at
        if age > max_age:
            raise ValueError(f"the latest hole_pose_estimate is {age:.1f} s old (hole_estimate_max_age {max_age:g} s)")
        frame = self.get_parameter("base_frame").value
        if msg.header.frame_id != frame:
            raise ValueError(f"hole_pose_estimate is in frame {msg.header.frame_id!r}; the policy works in {frame!r}")
        try:
            position, rotation = messages.pose_from_msg(msg)
            est = np.eye(4)
            est[:3, :3], est[:3, 3] = rotation, position
            return self._within(est, *self._bounds())
        except (ValueError, EstimateError) as exc:
            raise ValueError(f"hole_pose_estimate refused: {exc}") from None

    def _bounds(self) -> tuple[float, float]:
        return (float(self.get_parameter("max_estimate_translation").value),
                float(self.get_parameter("max_estimate_rotation").value))

    def hole_estimate(self) -> np.ndarray:
        """The estimate from ``hole_estimate``, checked against the error the policy was told."""
        return self._estimate_from(self.get_parameter("hole_estimate").value, *self._bounds())

    def _estimate_from(self, vector, max_translation: float, max_rotation: float) -> np.ndarray:
        return self._within(messages.pose_from_vector(vector, "hole_estimate"), max_translation, max_rotation)

    def _within(self, est: np.ndarray, max_translation: float, max_rotation: float) -> np.ndarray:
        """``est`` (4x4) if it is within the error the policy was told, else EstimateError naming the axis."""
        check_estimate(self.task().nominal_hole_pose.matrix(), est, Perturbation(max_translation, max_rotation))
        return est

    def make_skill(self) -> InsertionPolicy:
        params = PrimitiveParams({n: self.get_parameter(n).value for n in NAMES})
        task = self.task()
        max_age = float(self.get_parameter("hole_estimate_max_age").value)
        self.estimate = self._perceived_estimate(max_age) if max_age > 0 else self.hole_estimate()
        self.pub_estimate.publish(messages.pose_stamped(self.estimate[:3, 3], self.estimate[:3, :3], self.now()))
        config = dataclasses.replace(self.config, pose_error=pose_error_parameters.bound(self))
        return InsertionPolicy(params, task, config, hole_pose=self.estimate, sensor=sensor_mounting(
            task, self.robot))

    def start(self) -> np.ndarray:
        return start_pose(self.task().nominal_hole_pose.matrix(), START_OFFSET)

    def episode_extras(self, skill) -> dict:
        first = getattr(self, "first_pose", None)
        if first is None or self.t_start is None:
            return {}
        dist, angle = pose_distance(*first, self.start())
        return {"start_error_mm": round(dist * 1e3, 3), "start_error_deg": round(math.degrees(angle), 3)}

    async def on_run(self, request, response):
        """One insertion; counted for the skill; then the retraction with ``retract_after``."""
        response = await self.run_skill(self.make_skill, response)
        result = json.loads(response.message)
        if result.get("termination") == "not_started":
            return response
        self.current_stats().record(bool(response.success), result["termination"], result.get("duration_s"))
        self.publish_diagnostics()
        if self.get_parameter("retract_after").value:
            back = json.loads((await self.on_retract(request, Trigger.Response())).message)
            result["retraction"] = {k: back.get(k) for k in ("success", "termination", "duration_s", "error")}
            response.message = json.dumps(result)
        return response

    async def on_retract(self, request, response):
        return await self.run_skill(lambda: Retraction(self.estimate, self.start()), response)


def main(args=None) -> None:
    node_main.run(PrimitivePolicyNode, "primitive_policy", args)


if __name__ == "__main__":
    main()
