"""The robot is configuration (issue 22): a DH YAML or a URDF in, the same nodes and runners out.
The UR5e's two descriptions give one arm model; the FANUC's is what it was; bad descriptions are
one clear line; the UR5e runs an episode over the graph in lock-step."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from primlafd_ros.core.robot_description import RobotDescriptionError, load_robot
from primlafd_ros.core.tasks import TaskLibrary
from primlafd_ros.resources import asset_path
from primlafd_ros.sim.arm_model import MujocoArmModel
from primlafd_ros.sim.scene import build_scene

UR5E_YAML, UR5E_URDF = asset_path("ur5e.yaml"), asset_path("ur5e.urdf")
#: sha256 (first 16 hex) of each task's scene MJCF for the FANUC as written before robot
#: descriptions were an input (commit 24af765): the same file, so the same model and numbers
FANUC_SCENES = {"round": "8dc1b4f355a7571b", "triangle": "1725a4395b299c30", "parallelogram": "73b961daae6824e5",
                "rectangle": "cff4c63e003965fd", "hexadecagon": "931f3301fc84c371", "ellipse": "2ce66989d2ae3a39",
                "rj45": "c5e0382640ce90bc", "waterproof": "6866c6fd9aed30f5"}
REPO = Path(__file__).resolve().parent.parent


def _states(arm, qs):
    return [arm.state(q, np.zeros(len(q))) for q in qs]


def test_the_ur5e_as_dh_yaml_and_as_urdf_is_one_arm_model():
    dh, urdf = load_robot(UR5E_YAML), load_robot(UR5E_URDF)
    assert (dh.kind, urdf.kind) == ("dh", "urdf")
    assert dh.joint_names == urdf.joint_names and np.array_equal(dh.torque_limits, urdf.torque_limits)
    task = TaskLibrary.load()["round"]
    a, b = MujocoArmModel.for_task(task, dh), MujocoArmModel.for_task(task, urdf)
    qs = np.random.default_rng(22).uniform(-np.pi, np.pi, (12, 6))
    for sa, sb in zip(_states(a, qs), _states(b, qs)):
        assert np.allclose(sa.position, sb.position, rtol=0, atol=1e-12)            # m
        assert np.allclose(sa.rotation, sb.rotation, rtol=0, atol=1e-12)
        assert np.allclose(sa.jacobian, sb.jacobian, rtol=0, atol=1e-12)
        assert np.allclose(sa.gravity, sb.gravity, rtol=0, atol=1e-10)              # N m
        lam = np.linalg.norm(sa.task_inertia - sb.task_inertia) / np.linalg.norm(sa.task_inertia)
        assert lam < 1e-8, lam
    # and it is the UR5e: the flange at q = 0 where UR's DH parameters put it
    t = np.eye(4)
    for link in dh.links:
        t = t @ link.origin
    t = t @ dh.flange
    assert np.allclose(t[:3, 3], [-0.8172, -0.2329, 0.0628], atol=1e-9)


def test_the_fanuc_arm_model_is_unchanged():
    lib = TaskLibrary.load()
    for name, sha in FANUC_SCENES.items():
        assert hashlib.sha256(build_scene(lib[name]).xml.encode()).hexdigest()[:16] == sha, name
    # the controller's model, now built from the description and the tool alone, is the scene's
    # arm to the last bit
    import mujoco
    for name in ("round", "rj45"):
        scene = MujocoArmModel(mujoco.MjModel.from_xml_string(build_scene(lib[name]).xml))
        own = MujocoArmModel.for_task(lib[name])
        qs = np.radians([0, 20, 20, 0, 60, 0]) + np.random.default_rng(3).normal(0, 0.3, (8, 6))
        for sa, sb in zip(_states(scene, qs), _states(own, qs)):
            for f in ("position", "rotation", "jacobian", "gravity", "task_inertia"):
                assert np.array_equal(getattr(sa, f), getattr(sb, f)), (name, f)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "primlafd_ros.cli", *args], capture_output=True, text=True,
                          timeout=120, cwd=REPO)


def test_bad_robot_descriptions_are_one_clear_line(tmp_path):
    no_inertial = tmp_path / "no_inertial.urdf"
    text = UR5E_URDF.read_text()
    start = text.index("<inertial>", text.index('<link name="forearm_link">'))
    no_inertial.write_text(text[:start] + text[text.index("</inertial>", start) + len("</inertial>"):])
    names = tmp_path / "names.yaml"
    d = yaml.safe_load(UR5E_YAML.read_text())
    d["robot"]["joint_names"] = d["robot"]["joint_names"][:5]
    names.write_text(yaml.safe_dump(d))
    cases = {tmp_path / "missing.urdf": "no such file", no_inertial: "link 'forearm_link' has no <inertial>",
             names: "joint_names must name each of the 6 joints"}
    for path, needle in cases.items():
        with pytest.raises(RobotDescriptionError, match=needle.replace("(", r"\(")):
            load_robot(path)
        r = _cli("--robot", str(path), "episode", "--task", "round")
        err = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(err) == 1 and needle in err[0] and str(path) in err[0], r.stderr
    # joint states that do not fit the description: named, not guessed
    with pytest.raises(RobotDescriptionError, match="joint states name 6 joint"):
        load_robot(UR5E_URDF).check_joint_names([f"joint_{i}" for i in range(1, 7)])


def test_an_unreachable_hole_names_the_robot_and_the_pose(tmp_path):
    from primlafd_ros.sim.simulator import SimulationError, Simulator
    lib = yaml.safe_load((REPO / "config" / "tasks.yaml").read_text())
    lib["defaults"]["nominal_hole_pose"]["xyz"] = [1.5, 0.0, 0.1]            # 1.5 m out: beyond the UR5e's 0.85
    path = tmp_path / "far.yaml"
    path.write_text(yaml.safe_dump(lib))
    sim = Simulator(TaskLibrary.load(path), description=load_robot(UR5E_YAML))
    with pytest.raises(SimulationError, match=r"round: the start pose .* out of reach of the robot ur5e"):
        sim.reset("round", 0)
    r = _cli("--tasks-file", str(path), "--robot", str(UR5E_YAML), "episode", "--task", "round")
    assert r.returncode == 2 and "out of reach of the robot ur5e" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_the_ur5e_runs_an_episode_over_the_graph_in_lock_step(start_node, ros_client):
    """Bridge (the UR5e from its DH YAML) + controller (from the URDF text, as robot_state_publisher
    takes it) + policy, separate processes: the expert round skill seats, every simulated step on
    a torque that answered its state."""
    from std_srvs.srv import Trigger
    from primlafd_ros.core.params import PrimitiveParams
    from primlafd_ros.resources import config_path
    from primlafd_ros.ros.episode_client import run_episode_graph
    bridge = start_node("mujoco_bridge", task="round", seed=0, lockstep=True, robot=str(UR5E_YAML))
    controller = start_node("impedance_controller", task="round", robot_description=UR5E_URDF.read_text())
    start_node("primitive_policy", use_sim_time=True, task="round", robot=str(UR5E_YAML))
    params = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")
    out = run_episode_graph(ros_client, params, seed=0, timeout=180)
    assert out["success"] and out["termination"] == "seated", out
    stats = json.loads(ros_client.call(Trigger, "/mujoco_bridge/stats").message)
    assert stats["misses"] == 0 and stats["steps"] >= 1000 * out["duration_s"] - 1, stats
    assert bridge.alive() and controller.alive()


def test_the_controller_names_joint_states_that_do_not_fit_its_robot(start_node, ros_client):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    controller = start_node("impedance_controller", task="round", robot=str(UR5E_URDF))
    from rclpy.qos import DurabilityPolicy, QoSProfile
    faults = []
    # the controller reports a fault once (and keeps the last one latched): subscribe as latched
    sub = ros_client.node.create_subscription(String, "/impedance_controller/fault", lambda m: faults.append(m.data),
                                              QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    pub = ros_client.node.create_publisher(JointState, "joint_states", 10)
    ros_client.spin_until(lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0, 30,
                          "the controller's joint_states subscription and fault publisher")
    for names in ([f"joint_{i}" for i in range(1, 7)], [f"j{i}" for i in range(7)]):
        n = len(names)
        msg = JointState(name=names, position=[0.0] * n, velocity=[0.0] * n, effort=[0.0] * n)
        before = len(faults)
        ros_client.spin_until(lambda: (pub.publish(msg), len(faults) > before)[1], 30, f"a fault for {n} joints")
    assert "joint states name 6 joint(s)" in faults[0] and "shoulder_pan_joint" in faults[0], faults
    assert "7 positions" in faults[-1] and "6 joints" in faults[-1], faults
    assert controller.alive(), controller.log()


def test_primlafd_robot_prints_the_arm_model_at_the_start_pose():
    from primlafd_ros.core.retraction import start_pose
    from primlafd_ros.core.tasks import START_OFFSET
    r = _cli("--robot", str(UR5E_URDF), "robot", "--task", "rj45", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    want = start_pose(TaskLibrary.load()["rj45"].nominal_hole_pose.matrix(), START_OFFSET)
    assert out["robot"] == "ur5e" and out["kind"] == "urdf" and len(out["joints"]) == 6
    assert np.allclose(out["tcp_position"], want[:3, 3], atol=1e-4)
    assert all(-180 < q <= 180 for q in out["start_q_deg"])
    assert 1 < out["jacobian_condition"] < 100 and max(out["gravity_share_of_limit"]) < 1
