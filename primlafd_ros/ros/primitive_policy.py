"""``primitive_policy``: the insertion primitives of paper §3.2 at 10 Hz on sim time.

``~/execute`` (std_srvs/Trigger) runs one episode and answers when it ends: ``success`` is the
policy's own success condition, ``message`` is JSON {success, duration_s, termination,
primitives}. The 21 Table-1 parameters are declared parameters whose descriptors carry their
ranges, so ROS itself refuses an out-of-range ``ros2 param set``; each episode uses the values
at its start. Subscribes ``ee_pose`` and ``ft_sensor/wrench``; publishes
``impedance_controller/target_pose``, ``impedance_controller/target_stiffness`` and ``~/state``
(the active primitive). If the controller stops sending ``ee_pose`` for ``observation_timeout``
wall-clock seconds mid-episode, the episode ends with termination ``no_observations``.
"""
from __future__ import annotations

import json
import time

from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from ..core.params import NAMES, SPECS, ParameterError, PrimitiveParams
from ..core.primitives import InsertionPolicy, Observation, PolicyConfig
from ..core.tasks import TaskLibrary
from ..resources import config_path
from . import messages, node_main


def default_params(task: str) -> PrimitiveParams:
    """The task's hand-found expert set if there is one, else the Table-1 mid-range."""
    path = config_path("expert_params.yaml")
    try:
        return PrimitiveParams.load(path, key=task)
    except ParameterError:
        return PrimitiveParams.mid_range()


class PrimitivePolicyNode(Node):
    def __init__(self, **kwargs):
        super().__init__("primitive_policy", **kwargs)
        self.declare_parameter("task", "round")
        self.declare_parameter("tasks_file", "")
        self.declare_parameter("observation_timeout", 2.0)
        self.declare_parameter("time_limit", PolicyConfig.time_limit)
        self.library = TaskLibrary.load(self.get_parameter("tasks_file").value or None)
        defaults = default_params(self.get_parameter("task").value)
        for name in NAMES:
            s = SPECS[name]
            self.declare_parameter(name, defaults[name], ParameterDescriptor(
                description=f"{s.symbol} [{s.unit}]: {s.description} (Table 1)",
                floating_point_range=[FloatingPointRange(from_value=s.low, to_value=s.high, step=0.0)]))
        qos = QoSProfile(depth=10)
        self.pub_pose = self.create_publisher(PoseStamped, "impedance_controller/target_pose", qos)
        self.pub_k = self.create_publisher(Float64MultiArray, "impedance_controller/target_stiffness", qos)
        self.pub_state = self.create_publisher(String, "~/state", qos)
        self.create_subscription(PoseStamped, "ee_pose", self.on_pose, qos)
        self.create_subscription(WrenchStamped, "ft_sensor/wrench", self.on_wrench, qos)
        # its own callback group: the awaiting service must not block the timers and subscriptions
        self.create_service(Trigger, "~/execute", self.on_execute, callback_group=MutuallyExclusiveCallbackGroup())
        self.config = PolicyConfig(time_limit=float(self.get_parameter("time_limit").value))
        self.create_timer(1.0 / self.config.rate, self.on_tick)                      # sim time
        self.create_timer(0.25, self.on_watch, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.pose = self.wrench = None
        self.pose_wall = 0.0
        self.policy: InsertionPolicy | None = None
        self.done: Future | None = None

    def on_pose(self, msg: PoseStamped) -> None:
        try:
            self.pose = messages.pose_from_msg(msg)
            self.pose_wall = time.monotonic()
        except ValueError as exc:
            self.get_logger().error(f"ee_pose ignored: {exc}", throttle_duration_sec=1.0)

    def on_wrench(self, msg: WrenchStamped) -> None:
        self.wrench = messages.wrench_from_msg(msg)

    async def on_execute(self, request, response):
        problem = None
        if self.policy is not None:
            problem = "an episode is already running"
        elif self.pose is None or self.wrench is None or time.monotonic() - self.pose_wall > self.get_parameter("observation_timeout").value:
            problem = "no ee_pose / ft_sensor/wrench: are impedance_controller and the robot (mujoco_bridge) running?"
        if problem:
            response.success, response.message = False, json.dumps({"success": False, "termination": "not_started", "error": problem})
            return response
        try:
            task = self.library[self.get_parameter("task").value]
            params = PrimitiveParams({n: self.get_parameter(n).value for n in NAMES})
        except (ParameterError, ValueError) as exc:
            response.success, response.message = False, json.dumps({"success": False, "termination": "not_started", "error": str(exc)})
            return response
        self.policy = InsertionPolicy(params, task, self.config)
        self.done = Future(executor=self.executor)
        result = await self.done
        self.policy, self.done = None, None
        response.success, response.message = bool(result["success"]), json.dumps(result)
        return response

    def on_tick(self) -> None:
        if self.policy is None or self.done is None or self.done.done():
            return
        t = self.get_clock().now().nanoseconds * 1e-9
        p, r = self.pose
        cmd = self.policy.step(Observation(p, r, self.wrench), t)
        self.pub_state.publish(String(data=self.policy.active))
        if self.policy.done:
            self._finish(self.policy.termination, t)
            return
        self.pub_k.publish(Float64MultiArray(data=cmd.stiffness.tolist()))
        self.pub_pose.publish(messages.pose_stamped(cmd.position, cmd.rotation, t))

    def on_watch(self) -> None:
        if self.policy is not None and self.done is not None and not self.done.done():
            if time.monotonic() - self.pose_wall > self.get_parameter("observation_timeout").value:
                self.get_logger().error("no ee_pose from the controller: ending the episode")
                self._finish("no_observations", self.get_clock().now().nanoseconds * 1e-9)

    def _finish(self, termination: str, t: float) -> None:
        pol = self.policy
        self.done.set_result({"success": pol.succeeded and termination == "seated", "duration_s": pol.elapsed(t),
                              "termination": termination,
                              "primitives": [r.__dict__ for r in pol.records]})


def main(args=None) -> None:
    node_main.run(PrimitivePolicyNode, "primitive_policy", args)


if __name__ == "__main__":
    main()
