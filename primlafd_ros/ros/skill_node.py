"""What the policy and the demonstrator nodes share: a skill object with
``step(observation, t) -> Command``, ``done``, ``termination``, ``succeeded`` and ``active``,
run at 10 Hz on the node's clock (sim time with ``use_sim_time``) from the latest ``ee_pose`` and
``ft_sensor/wrench``, streaming targets to ``impedance_controller``. Those two arrive at 100 Hz and
1 kHz: they are taken on a side node in a thread of its own (``side_node``), so that a 1 kHz
sensor costs the policy's process a fraction of a core, not most of one (issue 36: on a 2-core
machine that core is the real-time controller's). One service runs one
episode and answers when it ends; if ``ee_pose`` stops for ``observation_timeout`` wall-clock
seconds the episode ends with termination ``no_observations``.

``lockstep:=true`` (a lock-stepped simulation, issue 32): the skill ticks not on a timer but on
each observation stamped at a tick (an ``ee_pose`` and a ``ft_sensor/wrench`` of the same
stamp, a multiple of 0.1 s), with that stamp as its time, and says on ``policy_tick``
(std_msgs/Header) that it answered (``target``), that its episode ``ended``, or, at the start of
one, ``start`` (the bridge, holding time between episodes, sends its state again and the
episode begins on it). The bridge does not step past a tick until it has the answer, so an
episode from a reset is the in-process one. The stiffness carries the tick's stamp
(``messages.stiffness_command``) so the controller knows when both halves have come."""
from __future__ import annotations

import json
import time

from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray, Header, String
from std_srvs.srv import Trigger

from primlafd_ros.core.skills.primitives import Observation
from primlafd_ros.core.robot.description import resolve_robot
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.recording import messages
from primlafd_ros.ros.side_node import SideNode

RATE_HZ = 10.0
TICK_NS = int(round(1e9 / RATE_HZ))
TICK_TOLERANCE_NS = 1000      # a stamp within 1 us of a multiple of the tick is that tick


class SkillNode(Node):
    SERVICE = "~/execute"

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        self.declare_parameter("task", "round")
        self.declare_parameter("tasks_file", "")
        self.declare_parameter("robot", "")      # robot description file: the tool the skill works through
        self.declare_parameter("observation_timeout", 2.0)
        self.declare_parameter("lockstep", False)       # tick on tick-stamped observations (a lock-stepped sim)
        self.lockstep = bool(self.get_parameter("lockstep").value)
        self.library = TaskLibrary.load(self.get_parameter("tasks_file").value or None)
        self.robot = resolve_robot(self.get_parameter("robot").value)        # resolved once, at start
        qos = QoSProfile(depth=10)
        self.pub_pose = self.create_publisher(PoseStamped, "impedance_controller/target_pose", qos)
        self.pub_k = self.create_publisher(Float64MultiArray, "impedance_controller/target_stiffness", qos)
        self.pub_state = self.create_publisher(String, "~/state", qos)
        if self.lockstep:            # each tick-stamped observation drives a tick: on this node's executor
            self.sensors = None
            self.create_subscription(PoseStamped, "ee_pose", self.on_pose, qos)
            self.create_subscription(WrenchStamped, "ft_sensor/wrench", self.on_wrench, qos)
        else:                        # the latest of each is all the 10 Hz tick reads: kept off this executor
            self.sensors = SideNode(self, "_sensors")
            self.sensors.node.create_subscription(PoseStamped, self.sensors.resolve("ee_pose"), self.on_pose, qos)
            self.sensors.node.create_subscription(WrenchStamped, self.sensors.resolve("ft_sensor/wrench"),
                                                  self.on_wrench, qos)
            # the sensors' thread wakes an episode waiting for observations through this executor
            self._observations_in = self.create_guard_condition(self._wake_waiter)
        self.create_subscription(String, "impedance_controller/safety", self.on_safety, qos)
        # its own callback group: the awaiting service must not block the timers and subscriptions
        self.create_service(Trigger, self.SERVICE, self.on_run, callback_group=MutuallyExclusiveCallbackGroup())
        self.tick_kind = "target"           # what answers a tick: the controller's targets (or "hand")
        if self.lockstep:
            self.pub_tick = self.create_publisher(Header, "policy_tick", qos)
        else:
            self.create_timer(1.0 / RATE_HZ, self.on_tick)                             # node clock
        self.create_timer(0.25, self.on_watch, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.pose = self.wrench = None
        self.pose_wall = 0.0
        self.pose_ns = self.wrench_ns = None    # stamps of the latest pose and wrench
        self._armed = False                     # lock-step: observations since this episode's start
        self._ticked_ns = None                  # the last tick answered
        self._observation_waiter: Future | None = None
        self.skill = None
        self.done: Future | None = None
        self.t_start = None
        if self.sensors is not None:
            self.sensors.start()

    def destroy_node(self):
        if self.sensors is not None:
            self.sensors.destroy()
        super().destroy_node()

    def task(self):
        return self.library[self.get_parameter("task").value]

    def make_skill(self):
        """The skill for one episode, from the current parameters (ValueError if they are bad);
        subclasses override it."""
        raise ValueError(f"{self.get_name()} has no skill to run")

    def on_pose(self, msg: PoseStamped) -> None:
        try:
            self.pose = messages.pose_from_msg(msg)
            self.pose_wall = time.monotonic()
            self.pose_ns = messages.stamp_ns(msg.header.stamp)
        except ValueError as exc:
            self.get_logger().error(f"ee_pose ignored: {exc}", throttle_duration_sec=1.0)
            return
        self._observed()

    def on_wrench(self, msg: WrenchStamped) -> None:
        self.wrench = msg              # converted at the 10 Hz tick, not for each message
        self.wrench_ns = messages.stamp_ns(msg.header.stamp)
        self._observed()

    def _observed(self) -> None:
        if self.lockstep:
            self._wake_waiter()
            self._tick_on_observation()
        elif self._observation_waiter is not None:      # the sensors' thread: wake this node's executor
            self._observations_in.trigger()

    def _tick_on_observation(self) -> None:
        """Lock-step: tick once the pose and the wrench of one tick-stamped state are in."""
        if not (self.lockstep and self._armed) or self.pose_ns is None or self.pose_ns != self.wrench_ns:
            return
        offset = self.pose_ns % TICK_NS
        if min(offset, TICK_NS - offset) > TICK_TOLERANCE_NS or self.pose_ns == self._ticked_ns:
            return
        self._ticked_ns = self.pose_ns
        self.on_tick(self.pose_ns * 1e-9)

    def _observing(self) -> bool:
        return self.pose is not None and self.wrench is not None and \
            time.monotonic() - self.pose_wall <= self.get_parameter("observation_timeout").value

    def _wake_waiter(self) -> None:
        w = self._observation_waiter
        if w is not None and not w.done() and self._observing():
            w.set_result(True)

    async def _wait_for_observations(self) -> bool:
        """Up to ``observation_timeout`` for a fresh pose and wrench: a node just (re)started has
        not yet matched its publishers (seen: a policy restarted mid-training refused the next
        episode for want of an ee_pose that arrived a moment later)."""
        if self._observing():
            return True
        waiter = Future(executor=self.executor)
        self._observation_waiter = waiter
        timer = self.create_timer(self.get_parameter("observation_timeout").value,
                                  lambda: waiter.done() or waiter.set_result(False),
                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
        try:
            await waiter
        finally:
            self._observation_waiter = None
            self.destroy_timer(timer)
        return self._observing()

    def _refuse(self, response, problem: str):
        response.success = False
        response.message = json.dumps({"success": False, "termination": "not_started", "error": problem})
        return response

    async def on_run(self, request, response):
        return await self.run_skill(self.make_skill, response)

    async def run_skill(self, make, response):
        """Run the skill ``make()`` returns until it ends; answer JSON {success, duration_s,
        termination, primitives, ...} (or refuse: termination ``not_started`` with the error)."""
        if self.skill is not None:
            return self._refuse(response, "an episode is already running")
        if self.lockstep:                 # the held state, sent again: the episode starts on it
            self._armed, self._ticked_ns = False, None
            self.pose_wall = 0.0          # observations count from here on
            self.pub_tick.publish(Header(frame_id="start"))
        if not await self._wait_for_observations():
            return self._refuse(response, "no ee_pose / ft_sensor/wrench: are impedance_controller "
                                          "and the robot (mujoco_bridge) running?")
        try:
            self.skill = make()
        except ValueError as exc:
            return self._refuse(response, str(exc))
        self.t_start = None
        self.done = Future(executor=self.executor)
        if self.lockstep:
            self._armed = True
            self._tick_on_observation()   # the held state may be in already
        result = await self.done
        self.skill, self.done, self._armed = None, None, False
        response.success, response.message = bool(result["success"]), json.dumps(result)
        return response

    def episode_extras(self, skill) -> dict:
        """What a subclass adds to an episode's answer (at its end)."""
        return {}

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_tick(self, t: float | None = None) -> None:
        """One 10 Hz step of the skill at time ``t`` (the node clock's if None)."""
        if self.skill is None or self.done is None or self.done.done():
            return
        t = self.now() if t is None else t
        if self.t_start is None:
            self.t_start, self.first_pose = t, self.pose
        p, r = self.pose
        cmd = self.skill.step(Observation(p, r, messages.wrench_from_msg(self.wrench)), t)
        self.pub_state.publish(String(data=self.skill.active))
        if self.skill.done:
            self._finish(self.skill.termination, t)
            return
        stamp = messages.stamp(t)
        self.pub_k.publish(messages.stiffness_command(cmd.stiffness, messages.stamp_ns(stamp)))
        pose = messages.pose_stamped(cmd.position, cmd.rotation, t)
        self.pub_pose.publish(pose)
        if self.lockstep:
            self.pub_tick.publish(Header(stamp=stamp, frame_id=self.tick_kind))

    def on_safety(self, msg: String) -> None:
        """The controller hit a safety limit (it backs off and holds): the episode ends with the fault."""
        try:
            event = json.loads(msg.data)
            reason, t = f"fault: {event['limit']}", float(event["t"])
        except (ValueError, KeyError, TypeError):
            self.get_logger().error(f"impedance_controller/safety not understood: {msg.data!r}")
            return
        if self.skill is None or self.done is None or self.done.done() or self.t_start is None or t < self.t_start:
            return
        self.get_logger().warning(f"{reason} ({event.get('detail')}): ending the episode")
        now = t if self.lockstep else self.now()     # lock-step: the step the limit acted at
        if hasattr(self.skill, "abort"):
            self.skill.abort(reason, now)
        self._finish(reason, now)

    def on_watch(self) -> None:
        if self.skill is not None and self.done is not None and not self.done.done():
            if time.monotonic() - self.pose_wall > self.get_parameter("observation_timeout").value:
                self.get_logger().error("no ee_pose from the controller: ending the episode")
                self._finish("no_observations", self.now())

    def _finish(self, termination: str, t: float) -> None:
        s = self.skill
        if self.lockstep:
            self.pub_tick.publish(Header(stamp=messages.stamp(t), frame_id="ended"))
        self.done.set_result({"success": bool(s.succeeded) and termination == s.termination,
                              "duration_s": t - (self.t_start if self.t_start is not None else t),
                              "termination": termination,
                              "primitives": [r.__dict__ for r in getattr(s, "records", [])],
                              **self.episode_extras(s)})
