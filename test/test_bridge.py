"""mujoco_bridge as its own process, driven from this one over DDS."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest

import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)

from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from primlafd_ros.recording.messages import stamp_to_seconds  # noqa: E402

N_STEPS = 300


def test_bridge_lockstep_reset_and_unknown_task(start_node, ros_client):
    bridge = start_node("mujoco_bridge", task="round", seed=3, lockstep=True, step_timeout=0.5)
    node = ros_client.node
    states: list[JointState] = []
    clocks: list[float] = []
    sent: list[np.ndarray] = []
    pub = node.create_publisher(Float64MultiArray, "effort_controller/commands", 10)

    def on_state(msg: JointState):
        states.append(msg)
        # one torque per state received, each distinct so we can see which one was applied;
        # start only once the bridge hears us, so no command is lost to discovery
        if len(sent) < N_STEPS and pub.get_subscription_count() > 0:
            tau = np.zeros(6)
            tau[5] = 0.001 * (len(sent) + 1)
            sent.append(tau)
            pub.publish(Float64MultiArray(data=tau.tolist()))

    node.create_subscription(JointState, "joint_states", on_state, 10)
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(stamp_to_seconds(m.clock)), 10)
    ros_client.spin_until(lambda: len(sent) >= N_STEPS and stamp_to_seconds(states[-1].header.stamp) >= N_STEPS * 1e-3 - 1e-9
                          and clocks and max(clocks) >= N_STEPS * 1e-3 - 1e-9,   # /clock is its own subscription
                          60, "lock-step states and clock")
    assert bridge.alive(), bridge.log()

    # every command advanced the simulation by exactly one 1 ms step, in order: the state
    # stamped k ms carries the k-th torque; before the first torque the brakes hold (t = 0)
    ks = {}
    for s in states:
        ks[round(stamp_to_seconds(s.header.stamp) / 1e-3)] = s
    # (once we stop sending, the bridge times out after step_timeout and steps on held torque)
    assert set(range(0, N_STEPS + 1)) <= set(ks), "stamps must advance 1 ms per torque, none skipped"
    for k in range(1, N_STEPS + 1):
        assert ks[k].effort[5] == pytest.approx(sent[k - 1][5], abs=1e-12), f"state {k} must carry torque {k}"
    assert states[0].name == [f"joint_{i}" for i in range(1, 7)]
    q = np.array([ks[k].position for k in sorted(ks)])
    assert np.ptp(q[:, 1]) > 1e-4, "the arm must move under the torques (gravity, no compensation)"
    assert clocks and max(clocks) >= N_STEPS * 1e-3 - 1e-9
    assert set(np.round(np.array(clocks) / 1e-3).astype(int)) >= set(range(1, N_STEPS + 1)), "/clock in lock-step too"
    stats = json.loads(ros_client.call(Trigger, "/mujoco_bridge/stats").message)
    # every torque made exactly one step; steps beyond them are time-outs after we stopped
    assert stats["steps"] - stats["misses"] == N_STEPS, stats

    # a NaN torque and one of the wrong length are refused by name and counted; the arm goes on
    # with the last good torque, and the node lives
    pub.publish(Float64MultiArray(data=[0.0] * 5 + [float("nan")]))
    pub.publish(Float64MultiArray(data=[0.0] * 5))
    now = {}

    def both_refused():
        now.update(json.loads(ros_client.call(Trigger, "/mujoco_bridge/stats").message))
        return now["rejected"] >= stats["rejected"] + 2
    ros_client.spin_until(both_refused, 10, "the bridge's count of the two refused torques")
    assert now["rejected"] == stats["rejected"] + 2 and now["brakes"] is False, now
    n_states = len(states)
    ros_client.spin_until(lambda: len(states) > n_states, 10, "a state after the refused torques")
    assert states[-1].effort[5] == pytest.approx(sent[-1][5], abs=1e-12), "the last good torque is held"
    assert "effort command is not finite: [0.0, 0.0, 0.0, 0.0, 0.0, nan]" in bridge.log(), bridge.log()
    assert bridge.alive()

    # an unknown task is refused with a clear message, and the node keeps going
    results = ros_client.set_parameters("mujoco_bridge", task="no_such_task")
    assert results[0].successful
    ans = ros_client.call(Trigger, "/mujoco_bridge/reset")
    assert not ans.success
    assert "no_such_task" in ans.message and "unknown task" in ans.message
    assert bridge.alive(), bridge.log()

    # a known task resets: brakes on, time back to zero, and it still answers
    ros_client.set_parameters("mujoco_bridge", task="triangle", seed=7)
    ans = ros_client.call(Trigger, "/mujoco_bridge/reset")
    assert ans.success and "triangle" in ans.message, ans.message
    stats = json.loads(ros_client.call(Trigger, "/mujoco_bridge/stats").message)
    assert stats["task"] == "triangle" and stats["seed"] == 7 and stats["brakes"] is True
    assert stats["time"] == pytest.approx(0.0)
    assert bridge.alive()
    assert bridge.stop() == 0, bridge.log()


def test_lockstep_steps_on_the_answer_to_its_latest_state_across_resets(start_node, ros_client):
    """Each step applies the torque computed from the state just before it, also after resets
    with a torque in flight (that once left every later torque a step behind, growing per reset)."""
    from primlafd_ros.recording.messages import answered_stamp_ns, stamp_ns
    start_node("mujoco_bridge", task="rectangle", seed=1)
    start_node("impedance_controller", task="rectangle")
    node = ros_client.node
    efforts, commands, order = {}, {}, []

    def on_joints(msg):
        s = stamp_ns(msg.header.stamp)
        efforts[s] = np.array(msg.effort)
        order.append(s)

    def on_command(msg):
        s = answered_stamp_ns(msg)
        if s is not None:
            commands[s] = np.array(msg.data)
    from geometry_msgs.msg import PoseStamped
    pose = []
    node.create_subscription(JointState, "joint_states", on_joints, 1000)
    node.create_subscription(Float64MultiArray, "effort_controller/commands", on_command, 1000)
    node.create_subscription(PoseStamped, "ee_pose", lambda m: pose.append(m), 10)
    target = node.create_publisher(PoseStamped, "impedance_controller/target_pose", 10)
    ros_client.spin_until(lambda: len(order) > 200 and pose, 30, "lock-step stepping")
    goal = pose[0]
    goal.pose.position.x += 0.03

    def move():       # keep the arm moving, so that every step's torque differs from the last
        goal.pose.position.y = 0.02 * np.sin(time.monotonic() * 6.0) + pose[0].pose.position.y
        target.publish(goal)
    node.create_timer(0.02, move)
    for _ in range(4):
        assert ros_client.call(Trigger, "/mujoco_bridge/reset").success
        ros_client.spin_for(0.3)
    efforts.clear(), commands.clear(), order.clear()
    ros_client.spin_until(lambda: len(order) > 400, 30, "joint states after the resets")
    pairs = [(a, b) for a, b in zip(order, order[1:]) if a in commands and b > a]
    assert len(pairs) > 200
    assert np.ptp([commands[a][0] for a, _ in pairs]) > 0.05, "the arm should be moving"
    lagging = [b for a, b in pairs if not np.allclose(efforts[b], commands[a], atol=1e-9)]
    assert not lagging, f"{len(lagging)} of {len(pairs)} steps applied another state's torque"
    stats = json.loads(ros_client.call(Trigger, "/mujoco_bridge/stats").message)
    assert stats["misses"] == 0 and "late" in stats


def test_in_loop_controller_holds_tracks_and_keeps_its_interface(start_node, ros_client):
    """With the controller in the bridge's loop (one process, ros2_control style) the arm is held
    against gravity with no torque topic, a target moves it, the controller's services and
    ``ee_pose`` are there, and the state topics come at 100 Hz of sim time."""
    from geometry_msgs.msg import PoseStamped
    bridge = start_node("mujoco_bridge", task="round", seed=2, in_loop_controller=True)
    node = ros_client.node
    stamps, q, clocks, pose = [], [], [], []
    node.create_subscription(JointState, "joint_states",
                             lambda m: (stamps.append(stamp_to_seconds(m.header.stamp)), q.append(np.array(m.position))), 1000)
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(stamp_to_seconds(m.clock)), 1000)
    node.create_subscription(PoseStamped, "ee_pose", lambda m: pose.append(m), 1000)
    ros_client.spin_until(lambda: len(stamps) > 150 and pose, 60, "joint states and ee_pose from the in-loop bridge")
    assert bridge.alive(), bridge.log()
    assert node.count_subscribers("effort_controller/commands") == 0, "no torque topic with the controller in the loop"

    ticks = np.round(np.array(stamps) / 1e-3).astype(int)
    assert np.all(ticks % 10 == 0), "joint_states every 10th step (100 Hz)"
    # none skipped by the bridge: every interval one publication period; the transport may drop one
    # now and then (reliable keep-last 10: a subscriber 100 ms behind loses the oldest; measured
    # in 2 of the full-suite logs kept on this machine), so a rare gap of whole periods is not the bridge's
    gaps = np.diff(ticks)
    assert np.all(gaps % 10 == 0) and np.all(gaps > 0), "on the 10-step grid, none twice"
    assert np.mean(gaps == 10) >= 0.97, f"skipped publications: {sorted(set(gaps.tolist()))}"
    assert set(np.round(np.array(clocks) / 1e-3).astype(int) % 10) == {0}
    held = np.array(q[-100:])                         # a second of sim time with no target
    assert np.ptp(held, axis=0).max() < 1e-3, "the hosted controller must hold the arm against gravity"

    assert ros_client.call(Trigger, "/impedance_controller/reset").success
    goal = pose[-1]
    x0 = goal.pose.position.x
    goal.pose.position.x = x0 + 0.02
    target = node.create_publisher(PoseStamped, "impedance_controller/target_pose", 10)
    for _ in range(200):                              # at 10 Hz of wall time until the arm is there
        target.publish(goal)
        ros_client.spin_for(0.1)
        if abs(pose[-1].pose.position.x - (x0 + 0.02)) < 0.002:
            break
    assert abs(pose[-1].pose.position.x - (x0 + 0.02)) < 0.002, "the target must move the arm 2 cm in x"

    t_before = stamps[-1]
    assert ros_client.call(Trigger, "/mujoco_bridge/reset").success
    ros_client.spin_until(lambda: any(t < t_before for t in stamps[-50:]) and stamps[-1] > 0.2, 30,
                          "stepping again after the reset")
    stats = json.loads(ros_client.call(Trigger, "/mujoco_bridge/stats").message)
    assert stats["controller"] == "in_loop" and stats["misses"] == 0 and not stats["brakes"], stats


def test_a_skill_that_stops_answering_its_policy_ticks_is_stepped_past_and_counted(start_node, ros_client):
    """Lock-step with a lock-step skill in the graph (a publisher on ``policy_tick``): time stands
    still at a tick between episodes; inside one, a tick the skill does not answer within
    ``policy_timeout`` is a ``policy_miss`` and time runs on with the last target; after the
    skill says ``ended``, time stands still again."""
    from std_msgs.msg import Header
    bridge = start_node("mujoco_bridge", task="round", seed=3, in_loop_controller=True, policy_timeout=0.3)
    tick = ros_client.node.create_publisher(Header, "policy_tick", 10)

    def stats():
        return json.loads(ros_client.call(Trigger, "/mujoco_bridge/stats").message)

    ros_client.spin_until(lambda: ros_client.has_service("/mujoco_bridge/stats") and stats()["policy_lockstep"], 20,
                          "the bridge seeing a lock-step skill")
    assert ros_client.call(Trigger, "/mujoco_bridge/reset").success
    ros_client.spin_for(1.0)
    held = stats()
    assert held["policy_lockstep"] and held["time"] == 0.0 and held["policy_misses"] == 0, held
    tick.publish(Header(frame_id="target"))          # an episode on; its answer names no state it was sent
    ros_client.spin_until(lambda: stats()["policy_misses"] >= 1, 20, "a policy miss")
    ros_client.spin_for(1.0)
    on = stats()
    assert on["skill_running"] and on["time"] > 0.1, on
    assert "did not answer the policy tick at 0.000 s within 0.3 s" in bridge.log(), bridge.log()
    tick.publish(Header(frame_id="ended"))
    ros_client.spin_until(lambda: not stats()["skill_running"], 10, "the episode's end")
    ros_client.spin_for(0.5)
    a = stats()["time"]
    ros_client.spin_for(1.0)
    assert stats()["time"] == a, "between episodes time stands still at a policy tick"
    assert a == pytest.approx(round(a / 0.1) * 0.1, abs=1e-9), f"held at {a} s, not at a 0.1 s tick"
    assert bridge.alive()
