"""Whole episodes: in-process, over the node graph (three processes, or two with the controller in
the bridge's loop), and with bad input."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.primitives import PolicyConfig
from primlafd_ros.sim.episode import EpisodeRunner
from primlafd_ros.core.resources import config_path

EXPERT_FILE = config_path("expert_params.yaml")


@pytest.fixture(scope="module")
def runner():
    return EpisodeRunner()


def test_expert_parameters_insert_and_the_trajectory_is_recorded(runner):
    params = PrimitiveParams.load(EXPERT_FILE, key="round")
    results = [runner.run("round", params, seed) for seed in (0, 1, 2)]
    assert all(r.success for r in results), [r.summary() for r in results]
    r = results[0]
    assert r.termination == "seated"
    assert [p["name"] for p in r.primitives] == ["alignment", "contact", "search", "insertion"]
    assert [p["reason"] for p in r.primitives] == ["aligned", "contact", "hole_found", "seated"]
    traj = r.trajectory
    assert np.allclose(np.diff(traj.time), 0.1, atol=1e-9), "10 Hz"
    assert traj.primitive[0] == "alignment" and traj.primitive[-1] == "done"
    assert np.linalg.norm(np.array(traj.position[-1]) - [0, 0, -0.02]) < 0.002, "ends seated (hole frame)"
    assert len(traj.wrench[0]) == 6 and len(traj.quaternion[0]) == 4
    assert r.duration_s == pytest.approx(traj.time[-1])


# the parallelogram's demonstration start (COVERAGE 1.75, run-seed-12 demonstrations)
PARALLELOGRAM_START = {"contact_displacement": 0.05, "contact_force_threshold": 5.517896055175807, "insertion_depth": 0.03961854191138021, "insertion_stiffness_pitch": 0.34035741240285533, "insertion_stiffness_roll": 0.34035741240285533, "insertion_stiffness_x": 600.0, "insertion_stiffness_y": 600.0, "insertion_stiffness_yaw": 5.0, "insertion_stiffness_z": 400.0, "search_amplitude_x": 0.008090734151125406, "search_amplitude_y": 0.008090734151125406, "search_depth": 0.013438523934393029, "search_exit_depth": 0.0025770317633151576, "search_frequency": 0.06269592476489029, "search_stiffness_pitch": 5.0, "search_stiffness_roll": 5.0, "search_stiffness_x": 600.0, "search_stiffness_y": 600.0, "search_stiffness_yaw": 5.0, "search_stiffness_z": 400.0, "yaw_frequency": 0.6269592476489029}  # noqa: E501


def test_seated_is_read_from_the_plate_the_search_felt(runner):
    """Hole-pose seed 5005 tilts the plate 3.3 deg against the peg: read from the first touch, the
    policy called the peg seated while it stood 2.2 mm short of the seat (ground truth: failed). With
    the plate fitted to the centres of pressure its call matches the ground truth, and the reading
    is the true depth to 0.2 mm."""
    from primlafd_ros.core.skills import primitives
    depths = []
    exit_ = primitives.CompliantInsertion.exit

    def spy(self, obs):
        depths.append(self.plate.depth(obs.position))
        return exit_(self, obs)

    primitives.CompliantInsertion.exit = spy
    try:   # eq. 5 at the paper's 0.02 m/s, as the pose was measured (at 0.04 m/s this pose jams: 20 s)
        r = EpisodeRunner(runner.sim, PolicyConfig(contact_speed=0.02)).run(
            "parallelogram", PrimitiveParams(PARALLELOGRAM_START), 5005)
    finally:
        primitives.CompliantInsertion.exit = exit_
    assert r.termination == "seated" and r.success, r.summary()
    true_depth = -r.final_tip_in_hole[2]
    assert abs(depths[-1] - true_depth) < 2e-4, (depths[-1], true_depth)


@pytest.mark.slow
def test_mid_range_parameters_fail_where_experts_succeed(runner):
    """Learning must matter: the middle of Table 1 does not insert the rectangle."""
    mid = PrimitiveParams.mid_range()
    assert not any(runner.run("rectangle", mid, seed, record=False).success for seed in (0, 1, 2))
    expert = PrimitiveParams.load(EXPERT_FILE, key="rectangle")
    assert sum(runner.run("rectangle", expert, seed, record=False).success for seed in (0, 1, 2)) >= 2


def test_same_seed_same_episode(runner):
    params = PrimitiveParams.load(EXPERT_FILE, key="triangle")
    a, b = runner.run("triangle", params, 4), runner.run("triangle", params, 4)
    assert a.duration_s == b.duration_s and a.final_tip_in_hole == b.final_tip_in_hole


def test_evaluating_several_sets_in_worker_processes_keeps_sets_and_seeds_apart(runner):
    """``evaluate_sets`` (``primlafd evaluate``, benchmarks/ceiling.py): one pool for all sets;
    each set's results in seed order, the same episodes as this process runs."""
    from primlafd_ros.learning.evaluation import evaluate_sets
    expert = PrimitiveParams.load(EXPERT_FILE, key="round")
    short = expert.replace(contact_displacement=0.005)     # never reaches the plate
    seeds = [0, 1]
    pooled = evaluate_sets("round", [expert, short], seeds, workers=2)
    assert [[r["seed"] for r in rows] for rows in pooled] == [seeds, seeds]
    assert [r["success"] for r in pooled[0]] == [True, True]
    assert [r["termination"] for r in pooled[1]] == ["no_contact", "no_contact"]
    here = runner.run("round", expert, 1, record=False)
    assert pooled[0][1]["duration_s"] == here.duration_s, "a worker runs the same episode"
    assert pooled[0][1]["hole_perturbation"] == runner.sim.hole_perturbation().tolist()
    assert pooled[0][1]["primitives"] == here.primitives and pooled[0][1]["final_tip_in_hole"] == here.final_tip_in_hole


@pytest.fixture
def cpu_hog():
    """A busy process pinned to CPU 0 beside the graph (issue 32: repeats under any load);
    stopped by PID at teardown, pass or fail."""
    hog = subprocess.Popen(["taskset", "-c", "0", sys.executable, "-c", "while True:\n    pass\n"])
    try:
        yield hog
    finally:
        hog.terminate()
        hog.wait(timeout=10)


GUIDED = {"search_lead_depth": 0.0005, "search_dip_depth": 0.0004, "search_dwell_time": 2.0, "alignment_gain": 0.5}


def _graph_case_params(task: str, variant: str) -> PrimitiveParams:
    if variant == "recovery":      # the task's demonstration start with the recovery on (test_recovery.py)
        from test_recovery import start
        return start(task)
    params = PrimitiveParams.load(EXPERT_FILE, key=task)
    return params.replace(**GUIDED) if variant == "guided" else params


@pytest.mark.parametrize("task,in_loop,variant,seed", [
    ("round", False, "paper", 0), ("round", True, "paper", 0), ("rj45", True, "guided", 0),
    ("triangle", True, "recovery", 6034)], ids=["controller_node", "controller_in_loop", "rj45_guided_search",
                                                "triangle_recovery"])
@pytest.mark.slow
def test_ros_graph_episode_repeats_the_in_process_one_under_load(runner, tmp_path, task, in_loop, variant, seed,
                                                                 cpu_hog):
    """Over the node graph, lock-stepped (issue 32), with a CPU hog beside it: the in-process
    episode's termination and success, its duration within a tick and its TCP within 0.1 mm at
    every 10 Hz tick (learning.repeatability); also with the default preset's guided search and
    aligning insertion on rj45 (its start: the Table-1 expert values + the extension's; this case
    was flaky before the policy was lock-stepped), and with the recovery (issue 33: a stall, the
    back-off, the search again) on the triangle's start at a pose where it stalls."""
    import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)
    from primlafd_ros.learning.repeatability import compare, tick_positions
    from primlafd_ros.ros.episode_client import run_episode_ros
    from primlafd_ros.ros.graph import ros_environment
    params = _graph_case_params(task, variant)
    guided = variant != "paper"
    local = runner.run(task, params, seed)
    ros_environment()
    ros = run_episode_ros(task, params, seed, log_dir=str(tmp_path), bag=str(tmp_path / "episode.mcap"),
                          in_loop_controller=in_loop)
    same = compare(local, ros, tick_positions(ros["bag"]["path"]))
    print(f"  {task}: {same}")
    assert same["repeats"], same
    assert same["ticks_compared"] == same["ticks"]
    assert local.success and ros["success"] and ros["policy_success"], ros
    assert ros["termination"] == local.termination == "seated"
    assert ros["policy_misses"] == 0 and ros["misses"] == 0, ros
    if guided:                                     # the guided search ran on both paths
        assert [p["name"] for p in ros["primitives"]] == [p["name"] for p in local.primitives]
        assert "engagements" in (next(p for p in ros["primitives"] if p["name"] == "search")["detail"] or {})
    if variant == "recovery":                      # the recovery ran on both paths, with the same exits
        assert [(p["name"], p["reason"]) for p in ros["primitives"]] == \
            [(p["name"], p["reason"]) for p in local.primitives]
        assert ("insertion", "stalled") in [(p["name"], p["reason"]) for p in local.primitives]
        assert ("recovery", "search_again") in [(p["name"], p["reason"]) for p in local.primitives]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "primlafd_ros.cli", *args], capture_output=True, text=True, timeout=120)


def test_cli_episode_json():
    r = _cli("episode", "--task", "round", "--params", "expert", "--seed", "1", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["success"] is True and out["termination"] == "seated"
    assert out["duration_s"] > 0 and out["rtf"] > 1


@pytest.mark.parametrize("edit,needle", [
    ({"search_amplitude_x": 0.5}, "search_amplitude_x = 0.5 m is outside its Table-1 range"),
    ({"insertion_depth": None}, "missing parameter(s): insertion_depth"),
])
def test_cli_rejects_bad_parameter_files_clearly(tmp_path, edit, needle):
    d = PrimitiveParams.load(EXPERT_FILE, key="round").as_dict()
    for k, v in edit.items():
        if v is None:
            del d[k]
        else:
            d[k] = v
    f = tmp_path / "p.yaml"
    f.write_text("\n".join(f"{k}: {v}" for k, v in d.items()))
    r = _cli("episode", "--task", "round", "--params", str(f))
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_cli_rejects_unknown_task():
    r = _cli("episode", "--task", "octagon")
    assert r.returncode == 2 and "unknown task 'octagon'" in r.stderr and "Traceback" not in r.stderr


def test_policy_node_refuses_out_of_range_parameters_and_keeps_running(start_node, ros_client):
    import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)
    from std_srvs.srv import Trigger
    policy = start_node("primitive_policy", task="round", use_sim_time=True)
    res = ros_client.set_parameters("primitive_policy", search_amplitude_x=0.5)
    assert not res[0].successful and "0.02" in res[0].reason       # ROS checks the descriptor range
    res = ros_client.set_parameters("primitive_policy", search_amplitude_x=0.01)
    assert res[0].successful
    res = ros_client.set_parameters("primitive_policy", search_dwell_time=9.0)       # the extension too
    assert not res[0].successful and "4" in res[0].reason
    assert ros_client.set_parameters("primitive_policy", search_dwell_time=2.0)[0].successful
    # nothing else runs: execute refuses with a clear message instead of hanging
    ans = ros_client.call(Trigger, "/primitive_policy/execute")
    assert not ans.success and "impedance_controller" in json.loads(ans.message)["error"]
    assert policy.alive()


@pytest.mark.slow
def test_cli_episode_bag_is_readable_by_rosbags(tmp_path):
    import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)
    from rosbags.highlevel import AnyReader
    bag = tmp_path / "ep.mcap"
    r = _cli("episode", "--task", "rectangle", "--seed", "2", "--bag", str(bag), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    with AnyReader([bag]) as reader:
        counts = {}
        for c, t, raw in reader.messages():
            reader.deserialize(raw, c.msgtype)
            counts[c.topic] = counts.get(c.topic, 0) + 1
    steps = round(out["duration_s"] / 0.001)
    assert abs(counts["/joint_states"] - steps) <= 1 and counts["/primitive_policy/state"] == pytest.approx(steps / 100, abs=1)
    assert sum(counts.values()) == out["bag"]["messages"]
    bad = _cli("episode", "--task", "round", "--bag", str(tmp_path / "no_dir" / "x.mcap"))
    assert bad.returncode == 2 and "not a writable directory" in bad.stderr
