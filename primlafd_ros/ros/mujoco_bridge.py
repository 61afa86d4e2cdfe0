"""``mujoco_bridge``: the simulated FANUC LR Mate 200iD + ATI Mini45, as a robot driver.

Publishes ``joint_states`` (sensor_msgs/JointState), ``ft_sensor/wrench``
(geometry_msgs/WrenchStamped) and ``/clock``; applies ``effort_controller/commands``
(std_msgs/Float64MultiArray, one torque per joint).

* lock-step (``lockstep:=true``): after publishing the state of step k it waits for a torque,
  then steps; if none arrives within ``step_timeout`` it steps with the last torque and counts a
  miss. A command labelled with the joint-state stamp it answers (``impedance_controller``'s
  are; ``messages.torque_command``) that answers an earlier state is dropped and counted as
  ``late``: stepping on it would put every later torque one step behind its state (a torque in
  flight across a reset did that, and the lag grew by a step per reset until the wrist
  oscillated). Unlabelled commands from other controllers are taken as they come. Until the
  first torque after a reset the brakes hold the arm and time stands still.
* the policy in lock-step too (issue 32; lock-step mode, ``policy_period`` > 0, default 0.1 s,
  and a skill node with ``lockstep:=true`` in the graph: a publisher on ``policy_tick``):
  simulated time does not pass a policy tick (a state whose time since the reset is a multiple
  of ``policy_period``) until the skill has answered it: the bridge holds that state until a
  torque computed from the tick's target has come (``target_stamp_ns``; in the loop: until the
  hosted controller holds the tick's target, then it asks it again), as the in-process episode
  sets the target before the torque of the same step. A skill that does not answer within
  ``policy_timeout`` wall-clock seconds: the step goes on with the last target, counted as a
  ``policy_miss``. Outside a skill's episode (after a reset, after an episode's end) time stands
  still at the tick; a skill's ``start`` (on ``policy_tick``) has the held state sent again, and
  its episode begins on it: a graph episode from a reset is the in-process one. ``policy_tick``
  (std_msgs/Header) carries the tick's stamp and what answered it: ``start``, ``target`` (the
  controller's targets), ``hand`` (the simulated person's hand, ``~/hand_target``), ``ended``.
* real-time (``lockstep:=false``, issue 36): steps at ``rate`` x wall-clock speed with the latest
  torque; ``/clock`` at 100 Hz by default; ``realtime_priority`` / ``cpu_affinity`` (off by
  default; ``realtime``) put the process at SCHED_FIFO; a torque over 5 ms late is logged.
* ``in_loop_controller:=true`` (ros2_control style): the process also hosts the
  ``impedance_controller`` node and calls its control law with every state it steps from, so the
  1 kHz loop makes no DDS round trip; ``effort_controller/commands`` is then not subscribed.
  Lock-step then steps as fast as the loop runs (the policy still follows ``/clock``); if the
  controller stops commanding (its ``~/fault``), the brakes hold until it commands again.
  ``joint_states``, ``ft_sensor/wrench`` and ``/clock`` are then published at 100 Hz by default
  (as ros2_control's broadcasters commonly are), not at the 1 kHz of the loop.
* ``joint_states_decimation``, ``wrench_decimation``, ``clock_decimation``: publish every N-th
  step; 0 (default) = every step (``/clock`` in real time: every 10th), every
  ``IN_LOOP_DECIMATION``-th with the controller in the loop (over the topic the controller
  answers each joint state: all are published).

The simulated person's hand (kinesthetic teaching, with the controller in teach mode): on the
teaching handle, above the F/T sensor (which therefore reads only the contact). ``~/hand_wrench``
(WrenchStamped, base frame, torque about the TCP) holds a fixed wrench; ``~/hand_target``
(PoseStamped) with ``~/hand_stiffness`` (Float64MultiArray, 6 values >= 0; all 0 lets go) pulls
the tool toward that aim as a spring with a hand's damping (``core.demonstrator.HandModel``),
recomputed every step; a reset lets go.

``~/reset`` (std_srvs/Trigger) starts a trial with the ``task`` and ``seed`` parameters (the
hole off its nominal pose by a seeded error inside ``pose_error_translation`` / ``_rotation``); an
unknown task is refused and the current trial goes on. ``hole_error:=false`` puts the hole at its
nominal pose (a real cell's fixture: the seeded error then goes to the policy's estimate). ``~/jam``
(Trigger) welds the peg to the plate until the next reset (fault injection for tests of a real
cell's recovery). ``~/stats`` (Trigger) answers JSON counters: steps, misses, resets, rejected commands,
sim time, the scheduling; in real-time mode also ``stale`` and ``overruns`` and, since the last
reset, ``trial`` (``realtime.LoopTiming``: stale, overruns, torque period p50 / p99 / max, gaps
over 2 and 5 ms). ``~/evaluate`` (Trigger) is the simulation's ground truth (``Simulator.ground_truth``;
a real cell has none): seated in the true hole, the tip in the true hole frame and the true hole
pose, which ``~/hole_pose`` (PoseStamped, latched) also publishes at every reset.
"""
from __future__ import annotations

import json
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import Trigger

from primlafd_ros.core.skills.primitives import Command
from primlafd_ros.core.robot.description import resolve_robot
from primlafd_ros.core.tasks.library import TaskError, TaskLibrary
from primlafd_ros.recording import messages
from primlafd_ros.ros import node_main, pose_error_parameters, realtime
from primlafd_ros.ros.impedance_controller import ImpedanceControllerNode
from primlafd_ros.sim.simulator import SimulationError, Simulator

IN_LOOP_DECIMATION = 10     # 100 Hz topics when the 1 kHz loop is closed inside the process


class MujocoBridge(Node):
    EVENTS_EXECUTOR = True   # no timers; one message in, one out, 1000 times a second

    def __init__(self, **kwargs):
        super().__init__("mujoco_bridge", **kwargs)
        self.declare_parameter("task", "round")
        self.declare_parameter("seed", 0)
        self.declare_parameter("lockstep", True)
        self.declare_parameter("rate", 1.0)
        self.declare_parameter("step_timeout", 1.0)
        self.declare_parameter("policy_period", 0.1)     # s; 0: the policy follows /clock on its own
        self.declare_parameter("policy_timeout", 2.0)    # wall-clock s a tick waits for its answer
        self.declare_parameter("tasks_file", "")
        self.declare_parameter("ft_frame_id", "ft_sensor")
        self.declare_parameter("in_loop_controller", False)
        self.declare_parameter("hole_error", True)
        pose_error_parameters.declare(self, "the simulated hole's pose error (uniform inside it, per seed)")
        self.declare_parameter("robot", "")           # robot description file (DH YAML or URDF); "": the FANUC
        for topic in ("joint_states", "wrench", "clock"):
            self.declare_parameter(f"{topic}_decimation", 0)
        tasks_file = self.get_parameter("tasks_file").value or None
        self.sim = Simulator(TaskLibrary.load(tasks_file),
                             description=resolve_robot(self.get_parameter("robot").value))
        qos = QoSProfile(depth=10)
        self.pub_joints = self.create_publisher(JointState, "joint_states", qos)
        self.pub_wrench = self.create_publisher(WrenchStamped, "ft_sensor/wrench", qos)
        self.pub_clock = self.create_publisher(Clock, "/clock", qos)
        self._out = {"joints": JointState(), "wrench": WrenchStamped(), "clock": Clock()}
        self.pub_hole = self.create_publisher(PoseStamped, "~/hole_pose",
                                              QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.in_loop = None
        if self.get_parameter("in_loop_controller").value:
            self.in_loop = ImpedanceControllerNode(in_loop=True)
        else:
            self.create_subscription(Float64MultiArray, "effort_controller/commands", self.on_command, qos)
        self.create_subscription(Header, "policy_tick", self.on_policy_tick, qos)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.create_service(Trigger, "~/stats", self.on_stats)
        self.create_service(Trigger, "~/evaluate", self.on_evaluate)
        self.create_service(Trigger, "~/jam", self.on_jam)
        self.create_subscription(WrenchStamped, "~/hand_wrench", self.on_hand, qos)
        self.create_subscription(PoseStamped, "~/hand_target", self.on_hand_target, qos)
        self.create_subscription(Float64MultiArray, "~/hand_stiffness", self.on_hand_stiffness, qos)
        self.hand_stiffness = None
        self._hand_stamps = (None, None)    # stamps of the latest hand target and hand stiffness
        self.skill_running = False         # a lock-step skill's episode is on (policy_tick)
        self._tick_answer = (None, None)   # (stamp ns, kind) of the latest tick answered
        self._at_tick = False              # the published state is a policy tick the gate holds
        self.policy_misses = 0
        self._skill_lost = False           # it missed a tick: not waited for until it answers again
        self._torque_target = None         # target_stamp_ns of the latest torque (topic path)
        self.steps = self.misses = self.rejected = self.late = self.resets = 0
        self.timing = realtime.LoopTiming()    # real time: stale steps, overruns, the torques' arrival
        self._published_stamp = None
        self._fresh = False
        self.command = None            # last accepted torque; None = brakes on
        self._cache_parameters()
        self.add_on_set_parameters_callback(lambda params: pose_error_parameters.check(self, params))
        self.add_post_set_parameters_callback(lambda _params: self._cache_parameters())
        realtime.configure(self, enabled=not self.lockstep)    # real-time mode only, off by default
        self._reset_trial(self.get_parameter("task").value, self.get_parameter("seed").value)

    def _cache_parameters(self) -> None:
        """Read the loop's parameters once per change, not once per 1 ms step."""
        self.lockstep = bool(self.get_parameter("lockstep").value)
        self.rate = max(1e-3, float(self.get_parameter("rate").value))
        self.step_timeout = float(self.get_parameter("step_timeout").value)
        period = float(self.get_parameter("policy_period").value)
        self.policy_every = int(round(period / self.sim.dt)) if period > 0 else 0
        self.policy_timeout = float(self.get_parameter("policy_timeout").value)
        self.ft_frame_id = self.get_parameter("ft_frame_id").value
        in_loop = self.in_loop is not None         # fixed at start-up (the hosted node exists or not)
        for topic in ("joint_states", "wrench", "clock"):
            n = int(self.get_parameter(f"{topic}_decimation").value)
            # real time: /clock at 100 Hz (the 10 Hz policy's timer needs no more; each /clock costs
            # every use_sim_time node a callback in its Python executor)
            default = IN_LOOP_DECIMATION if in_loop or (topic == "clock" and not self.lockstep) else 1
            n = n if n > 0 else default
            if topic == "joint_states" and n > 1 and not in_loop:
                self.get_logger().warning("joint_states_decimation applies with in_loop_controller only: a "
                                          "controller over the topic answers every state; publishing all of them")
                n = 1
            setattr(self, f"{topic}_decimation", n)

    # ------------------------------------------------------------------ trial and stepping
    def _reset_trial(self, task: str, seed: int) -> str:
        self.sim.perturbation = pose_error_parameters.perturbation(self)
        info = self.sim.reset(task, int(seed), hole_error=bool(self.get_parameter("hole_error").value))
        self.command = None
        self.timing.reset(self.steps)
        self.hand_stiffness = None             # the reset let go of the hand
        self.skill_running, self._tick_answer, self._skill_lost = False, (None, None), False
        hole = self.sim.true_hole_pose()      # ground truth, latched: recorded with trials for evaluation
        self.pub_hole.publish(messages.pose_stamped(hole[:3, 3], hole[:3, :3], self.sim.time, "base_link"))
        self.publish_state()
        return f"trial started: task '{info.task.name}', seed {info.seed}"

    def publish_state(self) -> None:
        """The state after a step (or a reset): joint states first (a controller over the topic
        waits for them), then the wrench and ``/clock``, each every ``*_decimation`` steps."""
        st = self.sim.state()
        k = int(round(st.time / self.sim.dt))        # steps since the reset
        out = self._out                               # one message per topic, filled each step
        if k % self.joint_states_decimation == 0:
            joints = messages.joint_state(st, self.sim.joint_names, out=out["joints"])
            self.pub_joints.publish(joints)
            self._published_stamp = messages.stamp_ns(joints.header.stamp)
        if k % self.wrench_decimation == 0:
            self.pub_wrench.publish(messages.wrench(st, self.ft_frame_id, out=out["wrench"]))
        if k % self.clock_decimation == 0:
            messages.stamp(st.time, out["clock"].clock)
            self.pub_clock.publish(out["clock"])
        self._published_at = time.monotonic()
        self._at_tick = self._policy_gated(k)
        if self.in_loop is not None:
            self._control_in_loop(st)

    def _policy_lockstep(self) -> bool:
        """Lock-step with a lock-step skill in the graph (a publisher on ``policy_tick``)."""
        return self.lockstep and self.policy_every > 0 and self.count_publishers("policy_tick") > 0

    def _policy_gated(self, k: int) -> bool:
        """Is step k a policy tick that time may not pass until the skill answers it?"""
        return self.policy_every > 0 and k % self.policy_every == 0 and self._policy_lockstep()

    def _tick_answered(self) -> bool | None:
        """At a gated tick: True = its answer is in (step on), False = wait for it, None = no
        episode is on (hold: time stands still between episodes)."""
        if not self.skill_running:
            return None
        if self._skill_lost:
            return True              # it missed a tick: time runs on until it answers again
        stamp, kind = self._tick_answer
        if stamp != self._published_stamp:      # a tick's joint state is always published
            return False
        if kind == "hand":
            return self._hand_stamps == (stamp, stamp)
        if self.in_loop is not None:
            return self.in_loop.target_stamp_ns == stamp
        return self._torque_target == stamp

    def on_policy_tick(self, msg: Header) -> None:
        kind, stamp = msg.frame_id, messages.stamp_ns(msg.stamp)
        self._skill_lost = False
        if kind == "start":
            if self._at_tick and not self.skill_running:
                self.publish_state()             # the held state again: the episode starts on it
            return
        if kind in ("target", "hand"):
            self.skill_running, self._tick_answer = True, (stamp, kind)
        elif kind == "ended":
            self.skill_running, self._tick_answer = False, (stamp, kind)
        else:
            self.get_logger().error(f"policy_tick {kind!r} not understood (start | target | hand | ended)",
                                    throttle_duration_sec=5.0)
            return
        if self.lockstep and self.in_loop is None and self._fresh and self._gate():
            self.advance()

    def _gate(self) -> bool:
        """Lock-step: may the bridge step from the state it published? Outside a policy tick,
        yes; at one, once the skill answered it, or after ``policy_timeout`` of an episode (a
        ``policy_miss``: on with the last target); between episodes never (time stands still;
        a skill's ``start`` has the state sent again)."""
        if not self._at_tick:
            return True
        answered = self._tick_answered()
        if answered:
            if self.in_loop is not None and self._tick_answer[1] == "target":
                self._control_in_loop(self.sim.state(), again=True)   # with the tick's target
            return True
        if answered is None:
            return False
        if time.monotonic() - self._published_at > self.policy_timeout:
            self.policy_misses += 1
            self._skill_lost = True
            self.get_logger().warning(f"the skill did not answer the policy tick at {self.sim.time:.3f} s "
                                      f"within {self.policy_timeout:g} s: stepping on with its last target",
                                      throttle_duration_sec=5.0)
            return True
        return False

    def _control_in_loop(self, st, again: bool = False) -> None:
        """The hosted controller's torque for the state just published; None (it stopped
        commanding: its ``~/fault`` says why) puts the brakes on."""
        self.command = self.in_loop.control(st.q, st.qd, st.time, wrench=st.wrench, again=again)
        if self.command is not None:
            self._fresh = True
            self.timing.command(time.monotonic())

    def advance(self) -> None:
        if not self.lockstep and self.command is not None:
            self.timing.stale += 0 if self._fresh else 1     # real-time: stepped with no new torque
        self._fresh = False
        try:
            self.sim.step(self.command)
        except SimulationError as exc:
            self.get_logger().error(f"{exc}; brakes on until the next reset or command")
            self.command = None
            self._reset_trial(self.sim.info.task.name, self.sim.info.seed)
            return
        self.steps += 1
        self.publish_state()

    def on_command(self, msg: Float64MultiArray) -> None:
        answers = messages.answered_stamp_ns(msg)
        self._torque_target = messages.target_stamp_ns(msg)
        if self.lockstep and answers is not None and answers != self._published_stamp:
            # a late answer to an earlier state (in flight across a reset, or after a miss):
            # stepping on it would leave every later torque one step behind the state
            self.late += 1
            return
        try:
            self.command = messages.torques(msg, len(self.sim.joint_names))
            self._fresh = True
            gap = self.timing.command(time.monotonic())
            if gap is not None and not self.lockstep:
                self.get_logger().warning(f"no torque for {1e3 * gap:.1f} ms (sim {self.sim.time:.3f} s): the arm "
                                          f"was held on a stale one", throttle_duration_sec=1.0)
        except ValueError as exc:
            self.rejected += 1
            self.get_logger().error(f"{exc}; holding the last torque", throttle_duration_sec=1.0)
            if self.command is None:
                return
        if self.lockstep and self._gate():
            self.advance()

    def on_timeout(self) -> None:
        """Lock-step: no torque in time. Brakes on: re-publish; otherwise hold the last torque."""
        if self.command is None:
            self.publish_state()
            return
        if self._at_tick and not self.skill_running:
            self._published_at = time.monotonic()     # between episodes: time stands still
            return
        self.misses += 1
        self.advance()

    # ------------------------------------------------------------------ services
    def on_reset(self, request, response):
        task, seed = self.get_parameter("task").value, self.get_parameter("seed").value
        try:
            response.message = self._reset_trial(task, seed)
            response.success = True
            self.resets += 1
        except (TaskError, SimulationError, ValueError) as exc:
            response.success, response.message = False, f"reset refused: {exc}"
            self.get_logger().error(response.message)
        return response

    def on_stats(self, request, response):
        response.success = True
        stats = {"steps": self.steps, "misses": self.misses, "policy_misses": self.policy_misses,
                 "policy_lockstep": bool(self._policy_lockstep()),
                 "skill_running": self.skill_running, "rejected": self.rejected, "stale": self.timing.stale,
                 "overruns": self.timing.overruns,
                 "late": self.late, "controller": "in_loop" if self.in_loop is not None else "topic",
                 "time": self.sim.time, "task": self.sim.info.task.name, "seed": self.sim.info.seed,
                 "brakes": self.command is None, "resets": self.resets, "scheduling": realtime.scheduling()}
        stats["trial"] = self.timing.trial(self.steps)
        response.message = json.dumps(stats)
        return response

    def on_hand(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        try:
            self.sim.apply_hand((f.x, f.y, f.z), (t.x, t.y, t.z))
        except SimulationError as exc:            # no trial yet, or not finite: refused, the cell goes on
            self.get_logger().error(f"hand_wrench refused: {exc}", throttle_duration_sec=5.0)

    def on_hand_stiffness(self, msg: Float64MultiArray) -> None:
        """The person's grip for the next ``~/hand_target``s: 6 values >= 0; all 0 lets go."""
        k = np.asarray(msg.data, dtype=float)
        if k.shape != (6,) or not np.all(np.isfinite(k)) or np.any(k < 0):
            self.get_logger().error(f"hand_stiffness refused: needs 6 finite values >= 0, got {list(msg.data)}",
                                    throttle_duration_sec=5.0)
            return
        self.hand_stiffness = k
        self._hand_stamps = (self._hand_stamps[0], messages.target_stamp_ns(msg))
        if not k.any():
            self.sim.release_hand()

    def on_hand_target(self, msg: PoseStamped) -> None:
        """Where the person pulls the tool (the simulated person's hand: ``HandModel``)."""
        if self.hand_stiffness is None or not self.hand_stiffness.any():
            return
        try:
            position, rotation = messages.pose_from_msg(msg)
            self.sim.hold_hand(Command(position=position, rotation=rotation, stiffness=self.hand_stiffness))
            self._hand_stamps = (messages.stamp_ns(msg.header.stamp), self._hand_stamps[1])
        except (ValueError, SimulationError) as exc:
            self.get_logger().error(f"hand_target refused: {exc}", throttle_duration_sec=5.0)

    def on_jam(self, request, response):
        self.sim.jam()
        response.success, response.message = True, "peg welded to the plate until the next reset (fault injection)"
        self.get_logger().warning(response.message)
        return response

    def on_evaluate(self, request, response):
        truth = self.sim.ground_truth()
        response.success, response.message = truth["success"], json.dumps(truth)
        return response

    # ------------------------------------------------------------------ loop
    def spin(self, executor: SingleThreadedExecutor) -> None:
        """Lock-step: wait for torques, time out after ``step_timeout`` (with the controller in
        the loop: step as fast as it runs). Real-time: pace steps."""
        if self.in_loop is None:
            self._spin(executor)
            return
        executor.add_node(self.in_loop)
        try:
            self._spin(executor)
        finally:
            executor.remove_node(self.in_loop)
            self.in_loop.destroy_node()

    def _spin(self, executor) -> None:
        next_tick = time.monotonic()
        while rclpy.ok():
            now = time.monotonic()
            if self.in_loop is not None and self.command is None:
                executor.spin_once(timeout_sec=0.05)          # brakes on: ask the controller again
                self._control_in_loop(self.sim.state())
                next_tick = time.monotonic()
                continue
            if self.lockstep and self.in_loop is not None:
                executor.spin_once(timeout_sec=0.0)           # targets, services; then one step
                if self._gate():
                    self.advance()
                else:                                         # a policy tick: its answer, or a start
                    executor.spin_once(timeout_sec=0.01)
                continue
            if self.lockstep and self._fresh:                 # the torque is in; a policy tick holds it
                if self._gate():
                    self.advance()
                else:
                    executor.spin_once(timeout_sec=0.01)
                continue
            if self.lockstep:
                deadline = self._published_at + self.step_timeout
                if now >= deadline:
                    self.on_timeout()
                    continue
                executor.spin_once(timeout_sec=deadline - now)
            else:
                period = self.sim.dt / self.rate
                if now >= next_tick:
                    self.timing.overruns += now - next_tick > period
                    self.advance()
                    next_tick = max(next_tick + period, now - 10 * period)
                    continue
                executor.spin_once(timeout_sec=next_tick - now)


def main(args=None) -> None:
    node_main.run(MujocoBridge, "mujoco_bridge", args)


if __name__ == "__main__":
    main()
