"""``impedance_controller``: Cartesian impedance control (paper eq. 2), one torque per joint state.

Subscribes ``joint_states``, ``~/target_pose`` (geometry_msgs/PoseStamped, base frame) and
``~/target_stiffness`` (std_msgs/Float64MultiArray: K_x, K_y, K_z, K_roll, K_pitch, K_yaw in the
target's frame); publishes ``effort_controller/commands`` for every joint state it receives and
``ee_pose`` (the TCP = peg tip, for every ``ee_pose_decimation``-th state since the robot's
reset, the first included: so a state whose step count is a multiple of it, e.g. each 10 Hz
policy tick of a lock-stepped simulation, always has its ``ee_pose``; a state sent again, same
stamp, gets its ``ee_pose`` again).

Lock-step with the policy (issue 32): a target's two halves (pose and stiffness) travel on two
topics; a stiffness labelled with the target's stamp (``messages.stiffness_command``) pairs them.
Once both halves of a tick's target are in, the controller answers its latest joint state again
with it, and every torque carries the stamp of the target it used (``target_stamp_ns``), so a
lock-stepped simulator steps past a policy tick only on a torque computed from that tick's
target, as the in-process episode does. With no target for
``watchdog_timeout`` seconds of the joint states' time it holds the current pose; a non-finite
state or torque stops it commanding (``~/fault`` says why) until ``~/reset``.

Safety limits (:mod:`..core.safety`; parameters ``max_force``, ``max_torque``, ``workspace_xy``,
``workspace_below``, ``workspace_above``, ``max_speed``, ``backoff``, ``hold_time``; a value that
is not a finite number > 0 is refused naming it): every target is clamped into the workspace box
around the task's nominal hole and to the speed limit; an F/T reading (``ft_sensor/wrench``, or
the bridge's own with the controller in its loop) over the wrench limit backs the tool off and
holds, and ``~/safety`` (std_msgs/String, JSON {limit, detail, t}) says so once per event: the
policy ends its episode on it. ``~/stats`` (Trigger) answers JSON counts of each limit acting.

In the loop (``in_loop=True``, ros2_control style): hosted by ``mujoco_bridge`` with
``in_loop_controller:=true`` in the bridge's process, the bridge calls :meth:`control` with each
state it steps from; no ``joint_states`` subscription and no torque topic, the same targets,
``ee_pose``, ``~/fault`` and ``~/reset``. The 1 kHz loop then makes no DDS round trip.
"""
from __future__ import annotations

import json
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

from primlafd_ros.control.compiled_law import make_controller
from primlafd_ros.core.control.impedance import TEACH_DAMPING, Target
from primlafd_ros.core.robot.description import robot_from_parameters
from primlafd_ros.core.control.safety import LimitError, SafetyLimits
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.recording import messages
from primlafd_ros.ros import node_main, realtime
from primlafd_ros.sim.arm_model import MujocoArmModel


class ImpedanceControllerNode(Node):
    EVENTS_EXECUTOR = True   # no timers; one message in, one out, 1000 times a second

    def __init__(self, in_loop: bool = False, **kwargs):
        super().__init__("impedance_controller", **kwargs)
        self.declare_parameter("task", "round")
        self.declare_parameter("tasks_file", "")
        self.declare_parameter("watchdog_timeout", 0.5)
        self.declare_parameter("ee_pose_decimation", 10)
        self.declare_parameter("base_frame", "base_link")
        # the arm: a robot description file (DH YAML or URDF), or the URDF itself as
        # robot_state_publisher takes it (robot_description wins); default the FANUC
        self.declare_parameter("robot", "")
        self.declare_parameter("robot_description", "")
        for name, default in SafetyLimits().__dict__.items():
            self.declare_parameter(name, default)
        # teach mode (~/teach): stiffness about the pose teaching began at (0: gravity compensation
        # alone) and the damping a hand works against, base frame [x y z roll pitch yaw]
        self.declare_parameter("teach_stiffness", [0.0] * 6)
        self.declare_parameter("teach_damping", list(TEACH_DAMPING))
        task = TaskLibrary.load(self.get_parameter("tasks_file").value or None)[self.get_parameter("task").value]
        self.robot = robot_from_parameters(self.get_parameter("robot").value,
                                           self.get_parameter("robot_description").value)
        self.arm = MujocoArmModel.for_task(task, self.robot)
        self._order = {}                  # joint_states' name order -> the description's order
        limits = self.robot.torque_limits
        self.controller = make_controller(limits, self.get_parameter("watchdog_timeout").value,
                                          limits=self._limits({}), frame=task.nominal_hole_pose.matrix())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.decimation = max(1, int(self.get_parameter("ee_pose_decimation").value))
        self.frame = self.get_parameter("base_frame").value
        qos = QoSProfile(depth=10)
        self.pub_pose = self.create_publisher(PoseStamped, "ee_pose", qos)
        self.pub_fault = self.create_publisher(String, "~/fault", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        if not in_loop:
            self.pub_tau = self.create_publisher(Float64MultiArray, "effort_controller/commands", qos)
            self.create_subscription(JointState, "joint_states", self.on_joint_state, qos)
            self.create_subscription(WrenchStamped, "ft_sensor/wrench", self.on_wrench, qos)
        self.pub_safety = self.create_publisher(String, "~/safety", qos)
        self.create_service(Trigger, "~/stats", self.on_stats)
        self.create_subscription(PoseStamped, "~/target_pose", self.on_target_pose, qos)
        self.create_subscription(Float64MultiArray, "~/target_stiffness", self.on_target_stiffness, qos)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.create_service(SetBool, "~/teach", self.on_teach)
        self.stiffness = self.controller.hold_stiffness.copy()
        self.now = 0.0
        self._index, self._index_time = -1, None   # distinct states since the robot's reset
        self._pose_stamp = self._stiffness_stamp = None   # the halves of the latest target
        self.target_stamp_ns = None     # the stamp of the latest target whose halves both arrived
        self._latest = None             # (q, qd, t, stamp) of the latest joint state (topic path)
        self._reported = None
        self.wrench = None              # the latest F/T reading (over the topic)
        self._tau_msg = Float64MultiArray()
        self.cycle_times = realtime.Durations()   # from a joint state's callback to its torque published
        # realtime_priority, cpu_affinity (off by default); hosted in the bridge, the bridge's own decide
        realtime.configure(self, enabled=not in_loop)
        self._limit_seen = None

    def _limits(self, changed: dict) -> SafetyLimits:
        """The safety limits from the parameters (with ``changed`` applied); LimitError names a bad one."""
        values = {n: self.get_parameter(n).value for n in SafetyLimits().__dict__}
        values.update(changed)
        return SafetyLimits.from_mapping(values)

    def _on_set_parameters(self, params) -> SetParametersResult:
        changed = {p.name: p.value for p in params if p.name in SafetyLimits().__dict__}
        if not changed:
            return SetParametersResult(successful=True)
        try:
            limits = self._limits(changed)
        except LimitError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.controller.limits = limits
        if self.controller.filter is not None:
            self.controller.filter.limits = limits
        return SetParametersResult(successful=True)

    def on_wrench(self, msg: WrenchStamped) -> None:
        w = msg.wrench
        self.wrench = np.array([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z])

    def on_joint_state(self, msg: JointState) -> None:
        started = time.perf_counter()
        q, qd = np.array(msg.position, dtype=float), np.array(msg.velocity, dtype=float)
        if q.shape != (self.arm.model.nq,) or qd.shape != q.shape:
            self._report(f"joint_states has {q.size} positions / {qd.size} velocities, the robot description "
                         f"{self.robot.source} has {self.arm.model.nq} joints {list(self.robot.joint_names)}")
            return
        if msg.name:                     # a driver may list the joints in any order: map them by name
            names = tuple(msg.name)
            order = self._order.get(names, False)
            if order is False:
                try:
                    self.robot.check_joint_names(names)
                except ValueError as exc:
                    self._report(str(exc))
                    return
                order = np.array([names.index(n) for n in self.robot.joint_names])
                # the description's own order (every driver of ours): nothing to do at 1 kHz
                order = self._order[names] = None if np.array_equal(order, np.arange(len(names))) else order
            if order is not None:
                q, qd = q[order], qd[order]
        t = messages.stamp_to_seconds(msg.header.stamp)
        self._latest = (q, qd, t, msg.header.stamp)
        self.control(q, qd, t, answers=msg.header.stamp)
        self.cycle_times.add(time.perf_counter() - started)

    def control(self, q: np.ndarray, qd: np.ndarray, t: float, answers=None, wrench=None,
                again: bool = False) -> np.ndarray | None:
        """One cycle of eq. 2 for the joint state (q, qd) at time t: the torques, or None once
        the controller has stopped commanding. With ``answers`` (the state's stamp) the torques
        are also published, labelled with it (the topic path); ``ee_pose`` every
        ``ee_pose_decimation`` cycles. ``wrench`` is the F/T reading for the wrench limit (the
        latest from ``ft_sensor/wrench`` if not given). ``again``: the same state answered again
        with a target that arrived since (no ``ee_pose``)."""
        if t < self.now:                       # the robot was reset: forget the old trial's target
            self.controller.reset()
            self._index, self._index_time = -1, None
            self._pose_stamp = self._stiffness_stamp = self.target_stamp_ns = None
        self.now = t
        if t != self._index_time:
            self._index, self._index_time = self._index + 1, t
        state = self.arm.state(q, qd)
        wrench = self.wrench if wrench is None else wrench
        if wrench is None and self.controller.target is not None:
            # a controller on a cell that publishes no F/T reading cannot keep the wrench limit
            self.get_logger().warning("no reading on ft_sensor/wrench: the wrench limit is not enforced",
                                      throttle_duration_sec=10.0)
        tau = self.controller.command(state, t, wrench)
        if self.controller.limit is not None and self._limit_seen != self.controller.limit_detail:
            self._limit_seen = self.controller.limit_detail
            self.get_logger().warning(f"safety limit: {self.controller.limit_detail}; backing off and holding")
            self.pub_safety.publish(String(data=json.dumps({"limit": self.controller.limit, "t": t,
                                                            "detail": self.controller.limit_detail})))
        elif self.controller.limit is None:
            self._limit_seen = None
        if tau is None:
            self._report(f"stopped commanding: {self.controller.fault}")
            return None
        if answers is not None:             # one message, filled each cycle (no allocation at 1 kHz)
            self.pub_tau.publish(messages.torque_command(tau, answers, self.target_stamp_ns, out=self._tau_msg))
        if not again and self._index % self.decimation == 0:
            self.pub_pose.publish(messages.pose_stamped(state.position, state.rotation, t, self.frame))
        return tau

    def _target_half(self, pose_stamp=None, stiffness_stamp=None) -> None:
        """One half of a target arrived; once both halves of one stamp are in, answer the latest
        joint state again with it (topic path; in the bridge's loop the bridge asks again)."""
        if pose_stamp is not None:
            self._pose_stamp = pose_stamp
        if stiffness_stamp is not None:
            self._stiffness_stamp = stiffness_stamp
        if self._pose_stamp is None or self._pose_stamp != self._stiffness_stamp \
                or self._pose_stamp == self.target_stamp_ns:
            return
        self.target_stamp_ns = self._pose_stamp
        if self._latest is not None:                 # set on the topic path only
            q, qd, t, stamp = self._latest
            self.control(q, qd, t, answers=stamp, again=True)

    def on_target_pose(self, msg: PoseStamped) -> None:
        try:
            p, r = messages.pose_from_msg(msg)
        except ValueError as exc:
            self.get_logger().error(f"target pose rejected: {exc}", throttle_duration_sec=1.0)
            return
        self.controller.set_target(Target(p, r), self.stiffness, self.now)
        self._target_half(pose_stamp=messages.stamp_ns(msg.header.stamp))

    def on_target_stiffness(self, msg: Float64MultiArray) -> None:
        try:
            self.stiffness = messages.vector(msg, 6, "target stiffness")
        except ValueError as exc:
            self.get_logger().error(f"{exc}; keeping {self.stiffness.tolist()}", throttle_duration_sec=1.0)
            return
        if self.controller.target is not None:
            self.controller.set_target(self.controller.target, self.stiffness, self.controller.target_time)
        label = messages.target_stamp_ns(msg)
        if label is not None:
            self._target_half(stiffness_stamp=label)

    def on_stats(self, request, response):
        response.success = True
        response.message = json.dumps({**self.controller.counts, "limit": self.controller.limit,
                                       "limits": self.controller.limits.__dict__,
                                       "scheduling": realtime.scheduling(), "cycle": self._cycle_stats()})
        return response

    def _cycle_stats(self) -> dict:
        """The controller's own share of the 1 ms: its callback's time per joint state since it
        started, p50 / p99 / max in ms."""
        return {"cycles": self.cycle_times.count, **self.cycle_times.summary_ms("cycle")}

    def on_teach(self, request, response):
        """Enter (data: true) or leave teach mode: a hand guides the arm; leaving holds the pose."""
        try:
            k = self._teach_gains("teach_stiffness")
            d = self._teach_gains("teach_damping")
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            return response
        self.controller.teach_stiffness, self.controller.teach_damping = k, d
        self.controller.teach(request.data)
        response.success = True
        response.message = ("teach mode: gravity compensation, a hand guides the arm" if request.data else
                            "teach mode left: holding the pose the arm is at")
        self.get_logger().info(response.message)
        return response

    def _teach_gains(self, name: str) -> np.ndarray:
        v = np.asarray(self.get_parameter(name).value, dtype=float)
        if v.shape != (6,) or not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ValueError(f"{name} must be 6 finite numbers >= 0 [x y z roll pitch yaw], got {v.tolist()}")
        return v

    def on_reset(self, request, response):
        self.controller.reset()
        self._reported = None
        response.success, response.message = True, "controller reset: holding the current pose"
        return response

    def _report(self, text: str) -> None:
        if text != self._reported:
            self.get_logger().error(text)
            self.pub_fault.publish(String(data=text))
            self._reported = text


def main(args=None) -> None:
    node_main.run(ImpedanceControllerNode, "impedance_controller", args)


if __name__ == "__main__":
    main()
