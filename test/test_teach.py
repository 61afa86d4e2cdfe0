"""Teach mode (issue 24): gravity compensation with light damping, so that a hand guides the arm.
Real physics: the simulated cell with a hand's wrench on the tool, the controller of a real cell."""
from __future__ import annotations

import numpy as np
import pytest

from primlafd_ros.control.compiled_law import make_controller
from primlafd_ros.core.control.impedance import Target
from primlafd_ros.core.control.safety import SafetyLimits
from primlafd_ros.sim.arm_model import MujocoArmModel
from primlafd_ros.sim.simulator import SimulationError, Simulator


@pytest.fixture(scope="module")
def cell():
    sim = Simulator()
    info = sim.reset("round", 0)
    arm = MujocoArmModel.for_task(info.task, sim.description)
    ctl = make_controller(sim.world.torque_limit, limits=SafetyLimits(), frame=info.task.nominal_hole_pose.matrix())
    return sim, arm, ctl


def _run(sim, arm, ctl, seconds: float, hand=(0.0, 0.0, 0.0)):
    """Step the cell for ``seconds`` with a hand's force on the tool; the TCP positions."""
    sim.apply_hand(hand)
    out = []
    for _ in range(int(round(seconds / sim.dt))):
        st = sim.state()
        a = arm.state(st.q, st.qd)
        tau = ctl.command(a, st.time, st.wrench)
        sim.step(tau)
        out.append(a.position)
    return np.array(out)


def _run_held(sim, arm, ctl, seconds: float) -> None:
    """Step the cell for ``seconds`` with whatever hand holds the tool (``Simulator.hold_hand``)."""
    for _ in range(int(round(seconds / sim.dt))):
        st = sim.state()
        sim.step(ctl.command(arm.state(st.q, st.qd), st.time, st.wrench))


def test_teach_mode_floats_follows_a_hand_comes_to_rest_and_holds_when_left(cell):
    sim, arm, ctl = cell
    sim.reset("round", 0)
    ctl.reset()
    _run(sim, arm, ctl, 0.3)                                    # holding the start pose
    ctl.teach(True)
    still = _run(sim, arm, ctl, 1.0)
    assert np.ptp(still, axis=0).max() < 1e-3, "gravity compensated: no hand, (almost) no drift"
    start = still[-1]
    ctl.set_target(Target(start + [0, 0, -0.05], np.eye(3)), ctl.hold_stiffness, sim.state().time)
    assert ctl.target is None, "a policy's target is ignored while a hand guides the arm"
    pushed = _run(sim, arm, ctl, 0.5, hand=(8.0, 0.0, 0.0))      # 8 N along +x for 0.5 s
    moved = pushed[-1] - start
    assert moved[0] > 0.02 and abs(moved[1]) < 0.3 * moved[0], moved
    rest = _run(sim, arm, ctl, 2.0)                             # let go
    speed = np.linalg.norm(np.diff(rest[-100:], axis=0), axis=1).max() / sim.dt
    assert speed < 1e-3, f"damped: the tool comes to rest once let go ({speed:.4f} m/s)"
    ctl.teach(False)
    held = _run(sim, arm, ctl, 1.0, hand=(3.0, 0.0, 0.0))       # out of teach mode: held at 600 N/m
    assert np.linalg.norm(held[-1] - rest[-1]) == pytest.approx(3.0 / 600.0, rel=0.25)
    assert np.linalg.norm(held[-1] - held[-2]) / sim.dt < 1e-3   # and it does not move on
    assert ctl.teaching is False and ctl.fault is None


def test_a_hand_pressing_past_the_wrench_limit_ends_teaching_and_the_arm_holds(cell):
    sim, arm, ctl = cell
    sim.reset("round", 0)
    ctl.reset()
    _run(sim, arm, ctl, 0.2)
    ctl.teach(True)
    # the handle is above the F/T sensor: a hand pushing in the air is no contact. A hand pulling
    # the peg 40 mm below the plate at 3000 N/m presses it onto the plate: the contact passes
    # 80 N for longer than 50 ms
    from primlafd_ros.core.skills.primitives import Command
    hole = sim.info.task.nominal_hole_pose.matrix()
    sim.hold_hand(Command(position=hole[:3, 3] - [0.0, 0.0, 0.04], rotation=hole[:3, :3],
                          stiffness=np.array([2000.0, 2000.0, 3000.0, 20.0, 20.0, 20.0])))
    _run_held(sim, arm, ctl, 0.5)
    assert ctl.limit == "wrench_limit" and not ctl.teaching, ctl.limit_detail
    assert "force" in ctl.limit_detail


def test_a_bad_hand_is_refused_by_name(cell):
    sim, _, _ = cell
    from primlafd_ros.core.skills.primitives import Command
    with pytest.raises(SimulationError, match="hand"):
        sim.apply_hand((1.0, float("nan"), 0.0))
    with pytest.raises(SimulationError, match="hand's aim"):
        sim.hold_hand(Command(position=np.zeros(3), rotation=np.eye(3), stiffness=np.r_[-1.0, np.ones(5)]))


def test_teach_mode_over_the_graph_a_hand_on_the_bridge_moves_the_arm(start_node, ros_client):
    """Bridge and controller as separate processes in lock-step: ``~/teach`` on, the simulated
    person's wrench on ``~/hand_wrench``, the arm follows; ``~/teach`` off, it holds."""
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from std_srvs.srv import SetBool, Trigger
    start_node("mujoco_bridge", task="round", seed=0, lockstep=True)
    controller = start_node("impedance_controller", task="round")
    poses = []
    ros_client.node.create_subscription(PoseStamped, "ee_pose", lambda m: poses.append(
        (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.pose.position.x, m.pose.position.y)), 10)
    assert ros_client.call(Trigger, "/mujoco_bridge/reset", timeout=30).success
    ros_client.spin_until(lambda: poses and poses[-1][0] > 0.2, 60, "the arm held for 0.2 s")
    answer = ros_client.call(SetBool, "/impedance_controller/teach", SetBool.Request(data=True))
    assert answer.success and "teach mode" in answer.message
    x0, t0 = poses[-1][1], poses[-1][0]
    hand = ros_client.node.create_publisher(WrenchStamped, "/mujoco_bridge/hand_wrench", 10)
    ros_client.spin_until(lambda: hand.get_subscription_count() > 0, 30, "the bridge's hand_wrench subscription")
    msg = WrenchStamped()
    msg.wrench.force.x = 8.0
    hand.publish(msg)
    ros_client.spin_until(lambda: poses[-1][0] > t0 + 0.6, 60, "0.6 s of teaching")
    assert poses[-1][1] - x0 > 0.02, (x0, poses[-1])
    hand.publish(WrenchStamped())                                 # let go
    assert ros_client.call(SetBool, "/impedance_controller/teach", SetBool.Request(data=False)).success
    assert controller.alive(), controller.log()


@pytest.mark.slow
def test_the_simulated_person_as_a_hand_in_teach_mode_demonstrates_round():
    """Kinesthetic teaching in simulation: the demonstrator's aims become a hand's pull on the tool
    (HandModel) on the handle above the F/T sensor, the controller only compensates gravity. Every
    demonstration seats, as the direct ones do, and the sensor feels the contact."""
    from primlafd_ros.core.skills.demonstrator import Demonstrator, HandModel
    from primlafd_ros.core.learning.seeds import DEMONSTRATION_BASE
    from primlafd_ros.sim.episode import EpisodeRunner
    runner = EpisodeRunner()
    peaks = []
    for k in range(3):
        def skill(info, hole, k=k):
            return Demonstrator(info.task, hole, k)
        forces = []
        r = runner.run("round", None, DEMONSTRATION_BASE + k, skill=skill, hand=HandModel(), record=False,
                       on_step=lambda st, arm, cmd, active: forces.append(np.linalg.norm(st.wrench[:3])))
        direct = runner.run("round", None, DEMONSTRATION_BASE + k, skill=skill, record=False)
        assert r.success and r.termination == "inserted", r.termination
        assert direct.success and r.duration_s == pytest.approx(direct.duration_s, rel=0.3)
        peaks.append(max(forces))
    assert min(peaks) > 2.0, f"the sensor feels the contact: {peaks}"
