"""The cell's safety limits (issue 21): bad limits refused by name, the workspace box and the
speed limit on targets, the wrench limit's back-off in the controller, and in real physics a
parameter set that presses harder than the limit on a pose where the peg cannot enter."""
import math
import re

import numpy as np
import pytest

from primlafd_ros.core.control.impedance import ArmState, ImpedanceController, SupervisedController, Target
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.primitives import K_MAX
from primlafd_ros.core.control.safety import LimitError, SafetyLimits, TargetFilter, wrench_violation
from primlafd_ros.sim.episode import EpisodeRunner
from primlafd_ros.core.resources import config_path


@pytest.mark.parametrize("name,value", [("max_force", 0.0), ("max_torque", -1.0), ("max_speed", math.nan),
                                        ("workspace_xy", math.inf), ("backoff", "3 mm"), ("hold_time", True),
                                        ("transient_time", 0.0), ("transient_factor", 0.5)])
def test_a_limit_that_is_not_a_finite_positive_number_is_refused_by_name(name, value):
    with pytest.raises(LimitError, match=name):
        SafetyLimits(**{name: value})


def test_unknown_limits_are_refused_naming_them():
    with pytest.raises(LimitError, match="max_forse"):
        SafetyLimits.from_mapping({"max_forse": 10.0})


def test_wrench_violation_names_force_or_torque():
    lim = SafetyLimits(max_force=10.0, max_torque=1.0)
    assert wrench_violation(lim, [3.0, 4.0, 5.0, 0.1, 0.1, 0.1]) is None
    assert "force 10.7 N > 10 N" in wrench_violation(lim, [5.0, 5.0, 8.0, 0, 0, 0])
    assert "torque" in wrench_violation(lim, [0, 0, 1.0, 0.0, 0.9, 0.9])


def test_targets_are_clamped_into_the_box_and_to_the_speed_limit_and_others_pass_bit_for_bit():
    frame = np.eye(4)
    frame[:3, 3] = [0.5, 0.1, 0.2]
    f = TargetFilter(SafetyLimits(workspace_xy=0.05, workspace_below=0.04, workspace_above=0.1, max_speed=0.1), frame)
    inside = np.array([0.51, 0.12, 0.25])
    assert f(inside, 0.0) is inside                                   # untouched
    assert f.counts == {"workspace_clamped": 0, "speed_limited": 0}
    out = f(np.array([0.51, 0.12, 0.10]), 10.0)                       # 0.1 m below the top face: clamped to 0.04
    assert out[2] == pytest.approx(0.16) and f.counts["workspace_clamped"] == 1
    fast = f(out + np.array([0.02, 0.0, 0.0]), 10.1)                  # 20 mm in 0.1 s = 0.2 m/s > 0.1 m/s
    assert np.linalg.norm(fast - out) == pytest.approx(0.01) and f.counts["speed_limited"] == 1
    np.testing.assert_allclose(fast, out + [0.01, 0.0, 0.0], atol=1e-12)  # toward the target, not away
    # a target stamped before the last one (a clock step back): no time, no motion
    np.testing.assert_allclose(f(fast + [0.0, 0.01, 0.0], 10.05), fast, atol=1e-12)
    assert f.counts["speed_limited"] == 2
    # on the box's faces and at exactly the speed limit: untouched, not counted
    edge = TargetFilter(SafetyLimits(workspace_xy=0.05, workspace_below=0.04, workspace_above=0.1, max_speed=0.1),
                        np.eye(4))
    corner = np.array([0.05, -0.05, 0.1])
    assert edge(corner, 0.0) is corner and edge.counts["workspace_clamped"] == 0
    step = corner + np.array([0.0, 0.01, 0.0])                          # 10 mm in 0.1 s: the limit itself
    assert edge(step, 0.1) is step and edge.counts == {"workspace_clamped": 0, "speed_limited": 0}


def _state(position=(0.4, 0.0, 0.3)):
    return ArmState(q=np.zeros(6), qd=np.zeros(6), position=np.array(position, dtype=float), rotation=np.eye(3),
                    jacobian=np.eye(6), gravity=np.zeros(6), task_inertia=np.eye(6))


def test_the_wrench_limit_backs_off_along_the_tool_axis_holds_and_ignores_targets_for_hold_time():
    lim = SafetyLimits(max_force=20.0, backoff=0.003, hold_time=0.5)
    ctl = SupervisedController(ImpedanceController(K_MAX, [100] * 6), K_MAX, limits=lim, frame=np.eye(4))
    s = _state()
    ctl.set_target(Target(s.position - [0, 0, 0.01], np.eye(3)), K_MAX, 0.0)
    assert ctl.command(s, 0.001, wrench=np.array([0, 0, 15.0, 0, 0, 0])) is not None and ctl.limit is None
    # a transient (an impact) may exceed the quasi-static limit for transient_time (50 ms) ...
    for k in range(2, 51):
        ctl.command(s, k * 1e-3, wrench=np.array([0, 0, 30.0, 0, 0, 0]))
    assert ctl.limit is None
    ctl.command(s, 0.051, wrench=np.array([0, 0, 10.0, 0, 0, 0]))          # ... and then it is over
    for k in range(52, 103):                                                 # a press: 50 ms over the limit
        ctl.command(s, k * 1e-3, wrench=np.array([0, 0, 25.0, 0, 0, 0]))
        assert (ctl.limit is None) == (k < 102), k
    assert ctl.limit == "wrench_limit" and "25.0 N > 20 N for 50 ms" in ctl.limit_detail, ctl.limit_detail
    assert ctl.counts["wrench_limit"] == 1
    np.testing.assert_allclose(ctl.hold.position, s.position + [0, 0, 0.003])
    ctl.set_target(Target(s.position - [0, 0, 0.02], np.eye(3)), K_MAX, 0.4)    # the policy pushing on: ignored
    assert ctl.target is None and ctl.limit == "wrench_limit"
    ctl.set_target(Target(s.position, np.eye(3)), K_MAX, 0.65)                  # after hold_time: accepted
    assert ctl.limit is None and ctl.target is not None
    ctl.command(s, 0.651, wrench=np.array([0, 0, 37.0, 0, 0, 0]))            # over 1.8 x 20 N: at once
    assert ctl.limit == "wrench_limit" and "37.0 N > 36 N (transient limit)" in ctl.limit_detail
    assert ctl.counts["wrench_limit"] == 2


def test_the_supervised_controller_filters_each_new_target_and_forgets_the_last_where_it_should():
    """With limits and a frame, each new target passes the workspace box and the speed limit
    (counted); the same target object set again (a stiffness change) is not filtered twice; after
    teach mode and after a back-off the next target is not speed-limited against one from before.
    Without limits, or without a frame, nothing filters and the counts stay 0."""
    frame = np.eye(4)
    frame[:3, 3] = [0.4, 0.0, 0.1]                     # the nominal hole
    lim = SafetyLimits()                                  # box 0.06 m, 0.25 m/s, hold 0.5 s
    ctl = SupervisedController(ImpedanceController(K_MAX, [100] * 6), K_MAX, limits=lim, frame=frame)
    assert ctl.counts == {"wrench_limit": 0, "workspace_clamped": 0, "speed_limited": 0}
    hole = frame[:3, 3]
    ctl.set_target(Target(hole + [0.2, 0.0, 0.05], np.eye(3)), K_MAX, 0.0)
    np.testing.assert_allclose(ctl.target.position, hole + [0.06, 0.0, 0.05], atol=1e-12)     # clamped
    ctl.set_target(Target(hole + [0.0, 0.0, 0.05], np.eye(3)), K_MAX, 0.1)                   # 60 mm in 0.1 s
    np.testing.assert_allclose(ctl.target.position, hole + [0.035, 0.0, 0.05], atol=1e-12)   # 25 mm of it
    assert ctl.counts == {"wrench_limit": 0, "workspace_clamped": 1, "speed_limited": 1}
    same = ctl.target
    ctl.set_target(same, K_MAX * 0.5, 0.1)                   # a stiffness change re-sets the same target
    assert ctl.target is same and ctl.counts["speed_limited"] == 1
    ctl.teach(True)
    ctl.teach(False)
    back = Target(hole + [-0.05, 0.0, 0.05], np.eye(3))     # 85 mm from the last: not limited after teaching
    ctl.set_target(back, K_MAX, 0.2)
    assert ctl.target is back and ctl.counts["speed_limited"] == 1
    low = Target(hole + [-0.05, -0.05, -0.05], np.eye(3))
    ctl.set_target(low, K_MAX, 0.99)                          # 0.1 m in 0.79 s: within the speed limit
    assert ctl.target is low and ctl.counts["speed_limited"] == 1
    ctl.command(_state(low.position), 1.0, wrench=np.array([200.0, 0, 0, 0, 0, 0]))
    assert ctl.limit == "wrench_limit"
    # 0.21 m from the last target, exactly hold_time after the back-off (0.51 s: 0.13 m allowed)
    after = Target(hole + [0.05, 0.05, 0.1], np.eye(3))
    ctl.set_target(after, K_MAX, 1.0 + lim.hold_time)
    assert ctl.limit is None and ctl.target is after, "accepted at hold_time, not speed-limited across the back-off"
    for bare in (SupervisedController(ImpedanceController(K_MAX, [100] * 6), K_MAX),
                 SupervisedController(ImpedanceController(K_MAX, [100] * 6), K_MAX, limits=lim),
                 SupervisedController(ImpedanceController(K_MAX, [100] * 6), K_MAX, frame=frame)):
        far = Target(hole + [0.5, 0.0, -0.5], np.eye(3))
        bare.set_target(far, K_MAX, 0.0)
        bare.teach(True)
        bare.teach(False)
        if bare.limits is not None:                          # a back-off with limits but no frame
            bare.command(_state(), 0.0005, wrench=np.array([200.0, 0, 0, 0, 0, 0]))
            assert bare.limit == "wrench_limit"
        bare.reset()
        bare.set_target(far, K_MAX, 0.001)
        backed_off = int(bare.limits is not None)
        assert bare.target is far and bare.counts == {"wrench_limit": backed_off, "workspace_clamped": 0,
                                                      "speed_limited": 0}


def test_a_press_held_longer_says_for_how_long():
    lim = SafetyLimits(max_force=20.0, transient_time=2.0)
    ctl = SupervisedController(ImpedanceController(K_MAX, [100] * 6), K_MAX, limits=lim, frame=np.eye(4))
    s = _state()
    for k in range(0, 2001):
        ctl.command(s, k * 1e-3, wrench=np.array([0, 0, 25.0, 0, 0, 0]))
    assert ctl.limit_detail == "force 25.0 N > 20 N for 2000 ms", ctl.limit_detail


# ---------------------------------------------------------------------- real physics
HOLE_OFF_SEED = 9021          # round: the hole 3.5 mm off in x (asserted below)


def test_pressing_harder_than_the_limit_ends_the_trial_backs_off_and_the_next_trial_runs():
    expert = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")
    # no sweep (the peg stays where it touched, off the hole), the search ends at once (zeta = 0)
    # and the insertion presses with up to 600 N/m x 50 mm = 30 N; the contact's impact is ~20 N
    press = expert.replace(search_amplitude_x=0.0, search_amplitude_y=0.0, search_exit_depth=0.0,
                           insertion_stiffness_z=600.0, insertion_depth=0.05)
    runner = EpisodeRunner(limits=SafetyLimits(max_force=25.0))
    rows = []
    r = runner.run("round", press, HOLE_OFF_SEED, record=False,
                   on_step=lambda st, arm, cmd, active: rows.append((st.time, arm.position[2], np.linalg.norm(st.wrench[:3]))))
    assert max(abs(v) for v in runner.sim.hole_perturbation()[:2]) > 0.003      # the peg cannot enter there
    assert r.termination == "fault: wrench_limit" and not r.success
    assert r.safety["wrench_limit"] == 1 and "N > 25 N" in r.safety["detail"]
    assert [p["name"] for p in r.primitives][-1] == "insertion" and r.primitives[-1]["reason"] == "fault: wrench_limit"
    t_fault = r.duration_s + rows[0][0]
    at_fault = [z for t, z, _ in rows if t <= t_fault][-1]
    z_end, f_end = rows[-1][1], rows[-1][2]
    assert z_end > at_fault + 0.001            # backed off along the tool axis (3 mm commanded)
    assert f_end < 1.0                         # and no longer pressing
    # the next trial on the same runner: normal parameters, a normal pose
    nxt = runner.run("round", expert, 9022, record=False)
    assert nxt.success and not nxt.termination.startswith("fault") and nxt.safety["wrench_limit"] == 0


# ---------------------------------------------------------------------- over ROS
def test_the_controller_node_refuses_a_bad_limit_by_name_and_lives_on(start_node, ros_client):
    import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)
    from std_srvs.srv import Trigger
    ctl = start_node("impedance_controller", task="round")
    for name, value in (("max_force", -1.0), ("max_torque", 0.0), ("max_speed", math.nan)):
        [res] = ros_client.set_parameters("impedance_controller", **{name: value})
        assert not res.successful and name in res.reason, res.reason
    [res] = ros_client.set_parameters("impedance_controller", max_force=60.0)
    assert res.successful
    import json
    stats = json.loads(ros_client.call(Trigger, "/impedance_controller/stats", timeout=10).message)
    assert stats["limits"]["max_force"] == 60.0 and stats["wrench_limit"] == 0 and ctl.alive()


def test_over_the_graph_the_wrench_limit_ends_the_episode_and_the_next_one_runs(start_node, ros_client):
    """The controller (in the bridge's loop) hits the limit, says so on ``~/safety``; the policy
    ends its episode with ``fault: wrench_limit``; the next episode on a new pose runs normally."""
    import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)
    from std_srvs.srv import Trigger
    from primlafd_ros.ros.episode_client import run_episode_graph
    expert = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")
    press = expert.replace(search_amplitude_x=0.0, search_amplitude_y=0.0, search_exit_depth=0.0,
                           insertion_stiffness_z=600.0, insertion_depth=0.05)
    start_node("mujoco_bridge", task="round", seed=0, in_loop_controller=True)
    policy = start_node("primitive_policy", task="round", use_sim_time=True)
    ros_client.wait_for_services(["/primitive_policy/execute", "/mujoco_bridge/reset"], 30)
    import json
    from std_msgs.msg import String
    said = []          # what a cell's monitor hears on ~/safety (the policy's own subscription aside)
    ros_client.node.create_subscription(String, "/impedance_controller/safety", lambda m: said.append(json.loads(m.data)), 10)
    [res] = ros_client.set_parameters("impedance_controller", max_force=25.0)
    assert res.successful
    r = run_episode_graph(ros_client, press, HOLE_OFF_SEED, timeout=120)
    assert r["termination"] == "fault: wrench_limit" and not r["policy_success"], r
    ros_client.spin_until(lambda: said, 10, "a message on /impedance_controller/safety")
    assert said[0]["limit"] == "wrench_limit" and said[0]["t"] > 0, said
    # held over the quasi-static limit (not a transient over 25 x transient_factor): "... for 50 ms"
    m = re.fullmatch(r"force ([\d.]+) N > 25 N for (\d+) ms", said[0]["detail"])
    assert m and float(m.group(1)) > 25.0 and int(m.group(2)) > 0, said
    stats = json.loads(ros_client.call(Trigger, "/impedance_controller/stats", timeout=10).message)
    assert stats["wrench_limit"] == 1
    # the default limit again (25 N is below the seat's ~20-27 N impact: it would end this one too)
    [res] = ros_client.set_parameters("impedance_controller", max_force=80.0)
    assert res.successful
    nxt = run_episode_graph(ros_client, expert, 9022, timeout=120)
    assert not nxt["termination"].startswith("fault") and nxt["success"] and policy.alive(), nxt


def test_the_defaults_are_the_documented_ones_and_keep_transients_inside_the_sensors_range():
    """The node's parameter table (docs/nodes.md) states each default; the module's derivation:
    a transient (transient_factor x the quasi-static limit) stays inside the ATI Mini45's SI-145-5
    calibration (145 N in x/y, 5 N m) and the target speed within ISO 10218-1's reduced 0.25 m/s;
    the workspace holds the start pose (0.08 m above the plate) and the deepest seat (0.02 m)."""
    import dataclasses
    import re
    from pathlib import Path
    row = next(line for line in (Path(__file__).parents[1] / "docs" / "nodes.md").read_text().splitlines()
               if line.startswith("| `impedance_controller`"))
    limits = SafetyLimits()
    for f in dataclasses.fields(SafetyLimits):
        m = re.search(rf"`{f.name}` \(([\d.]+)", row)
        assert m, f"docs/nodes.md does not state the default of {f.name}"
        assert getattr(limits, f.name) == float(m.group(1)), f.name
    assert limits.max_force * limits.transient_factor <= 145.0
    assert limits.max_torque * limits.transient_factor <= 5.0
    assert limits.max_speed <= 0.25 and limits.transient_factor >= 1.0
    assert limits.workspace_above > 0.08 and limits.workspace_below > 0.02
    assert dataclasses.is_dataclass(limits) and limits.__dataclass_params__.frozen     # a cell's limits never change under it


@pytest.mark.parametrize("name", [f.name for f in __import__("dataclasses").fields(SafetyLimits)])
@pytest.mark.parametrize("value", [None, 0.0, -0.5, math.nan, "1", True])
def test_every_limit_must_be_a_finite_positive_number(name, value):
    with pytest.raises(LimitError, match=rf"safety limit {name} must be a finite number > 0, got {value!r}"
                       .replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
        SafetyLimits(**{name: value})
    assert getattr(SafetyLimits(**{name: 0.9 if name != "transient_factor" else 1.0}), name) > 0    # small but valid


def test_a_transient_factor_below_one_is_refused_and_one_is_allowed():
    with pytest.raises(LimitError, match=r"transient_factor must be >= 1 \(a transient may exceed the quasi-static "
                                         r"limits, not stay below them\), got 0\.99"):
        SafetyLimits(transient_factor=0.99)
    assert SafetyLimits(transient_factor=1.0).transient_factor == 1.0
    with pytest.raises(LimitError, match=r"unknown safety limit\(s\) \['max_forse'\]; known: \['max_force'"):
        SafetyLimits.from_mapping({"max_forse": 10.0})
    assert SafetyLimits.from_mapping({"max_force": 12}).max_force == 12.0


def test_a_wrench_violates_exactly_where_its_norm_exceeds_the_limit_times_the_factor():
    """From the definition (ISO/TS 15066's quasi-static limit on the norm), over readings whose
    components all differ: force first, then torque; at the limit itself, no violation."""
    lim = SafetyLimits(max_force=10.0, max_torque=1.0)
    rng = np.random.default_rng(3)
    for _ in range(300):
        w = rng.normal(0.0, [6.0, 6.0, 6.0, 0.6, 0.6, 0.6])
        factor = float(rng.choice([1.0, 1.8]))
        f, t = float(np.linalg.norm(w[:3])), float(np.linalg.norm(w[3:]))
        got = wrench_violation(lim, w, factor)
        if f > 10.0 * factor:
            assert got == f"force {f:.1f} N > {10.0 * factor:g} N"
        elif t > 1.0 * factor:
            assert got == f"torque {t:.2f} N m > {1.0 * factor:g} N m"
        else:
            assert got is None
    assert wrench_violation(lim, [6.0, 8.0, 0.0, 0.0, 0.0, 0.0]) is None          # |f| = 10 N: at, not over
    assert wrench_violation(lim, [0.0, 0.0, 0.0, 0.6, 0.0, 0.8]) is None          # |t| = 1 N m
    assert wrench_violation(lim, [0.0, 0.0, 0.0]) is None                         # a force-only reading:
    assert wrench_violation(SafetyLimits(max_torque=0.1), [1.0, 2.0, 3.0], 1.0) is None   # no torque to exceed
    assert wrench_violation(lim, np.array([0.0, 0.0, 10.5])) == "force 10.5 N > 10 N"


def test_the_controller_node_clamps_and_speed_limits_targets_and_holds_when_they_stop(start_node, ros_client):
    """Node level (the controller as its own process, the bridge's arm over the topics): a target
    outside the workspace box is clamped into it, one too far from the last for ``max_speed`` is
    brought closer (both counted in ``~/stats``); when targets stop, after ``watchdog_timeout``
    the arm holds where it is instead of going on to the last target (a slow 20 N/m spring that
    would carry it 6 cm is cut short after 0.2 s)."""
    import json
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import Trigger
    from primlafd_ros.core.tasks.library import TaskLibrary
    from primlafd_ros.recording.messages import pose_from_msg, pose_stamped
    start_node("mujoco_bridge", task="round", seed=0)
    start_node("impedance_controller", task="round", watchdog_timeout=0.2)
    hole = TaskLibrary.load()["round"].nominal_hole_pose.matrix()
    node = ros_client.node
    poses = []
    node.create_subscription(PoseStamped, "ee_pose", lambda m: poses.append(pose_from_msg(m)), 10)
    pub_pose = node.create_publisher(PoseStamped, "impedance_controller/target_pose", 10)
    pub_k = node.create_publisher(Float64MultiArray, "impedance_controller/target_stiffness", 10)
    ros_client.spin_until(lambda: len(poses) > 20 and pub_pose.get_subscription_count() > 0
                          and pub_k.get_subscription_count() > 0, 30, "the arm's pose and the controller")

    def local(p):
        return hole[:3, :3].T @ (p - hole[:3, 3])

    def stats():
        return json.loads(ros_client.call(Trigger, "/impedance_controller/stats", timeout=10).message)

    def bridge_time():
        return json.loads(ros_client.call(Trigger, "/mujoco_bridge/stats", timeout=10).message)["time"]

    p0, r0 = poses[-1]
    start = local(p0)
    pub_k.publish(Float64MultiArray(data=[20.0, 20.0, 20.0, 40.0, 40.0, 40.0]))
    ros_client.spin_for(0.3)                    # the stiffness first (another topic: no order between them)
    # (the start pose is off the hole: x -0.04, y 0.03, 0.08 m up)
    far = hole[:3, :3] @ np.array([0.2, start[1], start[2]]) + hole[:3, 3]    # x 0.2 m: outside the 0.06 m box
    pub_pose.publish(pose_stamped(far, r0, 0.0))
    sideways = hole[:3, :3] @ np.array([start[0], 0.0, start[2]]) + hole[:3, 3]   # inside, 0.1 m away in a few ms
    pub_pose.publish(pose_stamped(sideways, r0, 0.0))
    ros_client.spin_until(lambda: stats()["speed_limited"] >= 1, 10, "the speed limit acting")
    s = stats()
    assert s["workspace_clamped"] == 1 and s["speed_limited"] == 1, s
    t0 = bridge_time()
    ros_client.spin_until(lambda: bridge_time() > t0 + 2.0, 60, "2 s of simulated time")
    moved = local(poses[-1][0]) - start
    # the last target is ~0.1 m along x from the start (x clamped to 0.06, then a few mm back): a
    # 20 N/m spring gets the arm most of the way there in 2 s; held after 0.2 s it moved a few mm
    assert np.linalg.norm(moved[:2]) < 0.03, f"moved {moved * 1e3} mm: the watchdog did not hold"
    assert local(poses[-1][0])[0] < 0.06 + 1e-3
    held = poses[-1][0]
    t1 = bridge_time()
    ros_client.spin_until(lambda: bridge_time() > t1 + 0.5, 60, "0.5 s more")
    assert np.linalg.norm(poses[-1][0] - held) < 1e-3, "held: the arm stays where it was"
