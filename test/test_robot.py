"""The robot is configuration (issue 22): a DH YAML or a URDF in, the same nodes and runners out.
The UR5e's two descriptions give one arm model; the FANUC's is what it was; bad descriptions are
one clear line; the UR5e runs an episode over the graph in lock-step."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

from primlafd_ros.core.robot.description import RobotDescriptionError, load_robot
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.resources import asset_path
from primlafd_ros.sim.arm_model import MujocoArmModel
from primlafd_ros.sim.mjcf_compare import mjcf_differences
from primlafd_ros.sim.scene import build_scene

UR5E_YAML, UR5E_URDF = asset_path("ur5e.yaml"), asset_path("ur5e.urdf")
#: each task's scene MJCF for the FANUC as written before robot descriptions were an input (commit
#: 24af765), kept as files; their sha256 (first 16 hex) below says they are those bytes. The scene
#: built now is compared with them as a model (structure exact, numbers to their last written digit:
#: sim/mjcf_compare.py), not by its bytes: another CPU computes the same floats to the last bit only
#: most of the time (issue 30: round, triangle and ellipse hashed differently on another machine)
FANUC_SCENE_DIR = Path(__file__).resolve().parent / "data" / "fanuc_scenes"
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


def _fanuc_scene(name: str) -> str:
    path = FANUC_SCENE_DIR / f"{name}.xml"
    text = path.read_text()
    assert hashlib.sha256(text.encode()).hexdigest()[:16] == FANUC_SCENES[name], f"{path} is not the 24af765 scene"
    return text


def test_the_fanuc_arm_model_is_unchanged():
    lib = TaskLibrary.load()
    for name in FANUC_SCENES:
        assert mjcf_differences(_fanuc_scene(name), build_scene(lib[name]).xml) == [], name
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


def _reformat_numbers(xml: str, fmt) -> str:
    """The same MJCF with every number rewritten by ``fmt`` (a last-bit nudge, another precision)."""
    root = ET.fromstring(xml)
    for el in root.iter():
        for key, value in el.attrib.items():
            words = value.split()
            try:
                el.set(key, " ".join(fmt(float(w)) for w in words))
            except ValueError:              # not a list of numbers: a name, a flag
                pass
    return ET.tostring(root, encoding="unicode")


def test_the_arm_model_check_survives_last_bit_floats_and_catches_a_micrometre(tmp_path, monkeypatch):
    """What another CPU does to the scene (floats off in the last bit, so a 9th digit may round the
    other way) or a writer at another precision passes the check; a link 1 µm longer, or one geom
    missing, fails it, naming where."""
    lib = TaskLibrary.load()
    reference = _fanuc_scene("round")
    # the scene's own floats nudged by 1-2 ulp before it writes them (what another CPU computes):
    # the bytes differ, as they did on the machine of issue 30, the model does not
    from primlafd_ros.sim import scene
    for ulps in (1, -2):
        def nudged(v, ulps=ulps):
            out = []
            for x in np.ravel(v).astype(float):
                for _ in range(abs(ulps)):
                    x = np.nextafter(x, np.inf if ulps > 0 else -np.inf)
                out.append(f"{float(x):.9g}")
            return " ".join(out)
        monkeypatch.setattr(scene, "_fmt", nudged)
        other_cpu = build_scene(lib["round"]).xml
        assert other_cpu != reference
        assert mjcf_differences(reference, other_cpu) == []
    monkeypatch.undo()
    # what the machine of issue 30 differed in: round, triangle and ellipse (and only they) carry
    # a dozen numbers that are zero computed (sin(pi) of a tessellation: 9.18e-19 m), whose
    # rounding noise any libm may write otherwise
    for name in ("round", "triangle", "ellipse"):
        text = _fanuc_scene(name)
        for fmt in (lambda x: "0" if abs(x) < 1e-12 else repr(x), lambda x: repr(-3 * x if abs(x) < 1e-12 else x)):
            assert mjcf_differences(text, _reformat_numbers(text, fmt)) == [], name
    # written at another precision (by another writer, or this one changed)
    for fmt in (repr, lambda x: f"{x:.12g}", lambda x: f"{np.nextafter(x, np.inf):.17g}"):
        assert mjcf_differences(reference, _reformat_numbers(reference, fmt)) == []
    # a 9th digit rounded the other way (what a last-bit difference on a rounding boundary prints)
    assert mjcf_differences('<a v="0.0148153251"/>', '<a v="0.0148153252"/>') == []
    assert mjcf_differences('<a v="9.18485099e-19"/>', '<a v="0"/>') == []
    # a real change: joint 2's link (a = 0.330 m) 1 µm longer
    d = yaml.safe_load(asset_path("lrmate200id.yaml").read_text())
    d["robot"]["joints"][1]["a"] += 1e-6
    longer = tmp_path / "lrmate200id_longer.yaml"
    longer.write_text(yaml.safe_dump(d))
    diff = mjcf_differences(reference, build_scene(lib["round"], load_robot(longer)).xml)
    assert any("body[link3]" in line and "pos[1]: -0.330001, expected -0.33" in line for line in diff), diff
    # a real change: one geom gone
    root = ET.fromstring(build_scene(lib["round"]).xml)
    parent = next(el for el in root.iter() if el.find("geom") is not None)
    parent.remove(parent.find("geom"))
    diff = mjcf_differences(reference, ET.tostring(root, encoding="unicode"))
    assert diff and "children" in diff[0] and "geom" in diff[0], diff
    # and a number changed in its 8th digit is a change
    assert mjcf_differences('<a v="0.0148153251"/>', '<a v="0.0148153261"/>') != []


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
    from primlafd_ros.core.resources import config_path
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
    from primlafd_ros.core.skills.retraction import start_pose
    from primlafd_ros.core.tasks.library import START_OFFSET
    r = _cli("--robot", str(UR5E_URDF), "robot", "--task", "rj45", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    want = start_pose(TaskLibrary.load()["rj45"].nominal_hole_pose.matrix(), START_OFFSET)
    assert out["robot"] == "ur5e" and out["kind"] == "urdf" and len(out["joints"]) == 6
    assert np.allclose(out["tcp_position"], want[:3, 3], atol=1e-4)
    assert all(-180 < q <= 180 for q in out["start_q_deg"])
    assert 1 < out["jacobian_condition"] < 100 and max(out["gravity_share_of_limit"]) < 1


def test_a_shipped_arm_is_named_from_any_directory(tmp_path, monkeypatch):
    """`--robot ur5e` (or ur5e.urdf, sim_assets/ur5e.yaml) works outside the repository root; a
    path of one's own is still a path, and a name that is neither is refused naming it."""
    from primlafd_ros.core.robot.description import resolve_robot
    monkeypatch.chdir(tmp_path)
    for name, file in [("ur5e", "ur5e.yaml"), ("ur5e.urdf", "ur5e.urdf"), ("sim_assets/ur5e.yaml", "ur5e.yaml"),
                       ("lrmate200id", "lrmate200id.yaml")]:
        assert resolve_robot(name).source == str(asset_path(file).resolve()), name
    mine = tmp_path / "ur5e.yaml"                     # a file of that name here is the user's
    mine.write_text(asset_path("ur5e.yaml").read_text())
    assert resolve_robot("ur5e.yaml").source == str(mine.resolve())
    with pytest.raises(RobotDescriptionError, match="no_such_arm"):
        resolve_robot("no_such_arm")


def test_a_joint_missing_a_dh_key_is_refused_naming_the_joint_and_the_key(tmp_path):
    for key in ("a", "alpha", "d", "theta_offset", "mass", "torque_limit", "range"):
        d = yaml.safe_load(asset_path("lrmate200id.yaml").read_text())
        del d["robot"]["joints"][2][key]
        path = tmp_path / f"no_{key}.yaml"
        path.write_text(yaml.safe_dump(d))
        with pytest.raises(RobotDescriptionError, match=rf"joint 3 .*'{key}' missing"):
            load_robot(path)


def test_a_urdf_joint_s_damping_is_read_and_none_given_is_none(tmp_path):
    """<dynamics damping="2.5"/> on the first joint and a <dynamics> with friction only on the second:
    2.5 and 0 (the third keeps its damping="0")."""
    text = UR5E_URDF.read_text()
    first = text.index('<dynamics damping="0" friction="0"/>')
    second = text.index('<dynamics damping="0" friction="0"/>', first + 1)
    text = (text[:first] + '<dynamics damping="2.5" friction="0"/>' + text[first + 36:second] + '<dynamics friction="0"/>'
            + text[second + 36:])
    path = tmp_path / "damped.urdf"
    path.write_text(text)
    assert [link.damping for link in load_robot(path).links[:3]] == [2.5, 0.0, 0.0]
