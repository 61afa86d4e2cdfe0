"""Training over the node graph: bridge (the controller in its loop), policy, recorder and optimizer
as processes; a separate client process starts the training; kills and restarts; bad input. (The
controller as a process of its own trains in test_graph_command's README graph example.)"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)

from primlafd_ros.core.learning.seeds import training_seed  # noqa: E402

TASK = "rectangle"
TIME_LIMIT = 4.0


def _start_graph(start_node, out, iterations=3, **optimizer):
    common = {"task": TASK}
    start_node("mujoco_bridge", seed=0, in_loop_controller=True, **common)
    start_node("primitive_policy", use_sim_time=True, time_limit=TIME_LIMIT, **common)
    start_node("bag_recorder", output_dir=str(out), use_sim_time=True)
    params = {"objective": "time", "iterations": iterations, "trials_per_iteration": 2, "evaluation_trials": 0,
              "initial_points": 2, "initial_design": "random", "output_dir": str(out), "recovery_timeout": 30.0,
              **common, **optimizer}
    return start_node("optimizer", **params), params


def _wait(condition, timeout, what):
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.2)


def _history(out):
    try:
        return json.loads((out / "history.json").read_text())
    except (OSError, json.JSONDecodeError):
        return {"iterations": []}


def test_training_started_by_a_separate_client_process_writes_bags_and_history(start_node, tmp_path):
    from rosbags.highlevel import AnyReader
    out = tmp_path / "run"
    _start_graph(start_node, out, iterations=2)
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "training", "start", "--follow", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    events = [json.loads(line) for line in r.stdout.strip().splitlines()]
    training = [e for e in events if e.get("state") == "training"]
    assert [e["iteration"] for e in training] == [1, 2], "a progress message per iteration"
    assert all({"best_objective", "first_success_iteration", "eta_s"} <= set(e) for e in training)
    assert events[-1]["state"] == "finished"
    h = _history(out)
    assert len(h["iterations"]) == 2 and h["provenance"]["mode"] == "ros"
    bags = sorted((out / "bags").glob("iter_*.mcap"))
    assert [b.name for b in bags] == [f"iter_{i:03d}_trial_{t}.mcap" for i in (1, 2) for t in (1, 2)]
    for bag in bags:
        with AnyReader([bag]) as reader:
            topics = {c.topic for c in reader.connections}
            n = sum(c.topic == "/joint_states" for c, _, _ in reader.messages())
        assert {"/joint_states", "/ee_pose", "/mujoco_bridge/hole_pose", "/primitive_policy/state"} <= topics
        assert n >= 100                     # >= ~1 s of joint states at the in-loop controller's 100 Hz
    seeds = [t["seed"] for it in h["iterations"] for t in it["trials"]]
    assert seeds == [training_seed(0, i, t, 2) for i in (1, 2) for t in (0, 1)]
    assert all(t["termination"] and t["duration_s"] <= TIME_LIMIT + 0.2 for it in h["iterations"] for t in it["trials"])


def test_killed_optimizer_resumes_and_a_policy_that_stops_is_waited_for(start_node, ros_client, tmp_path):
    from std_srvs.srv import Trigger
    out = tmp_path / "run"
    # 4 iterations: whenever the kills below land (a loaded machine delays this test's polling
    # by seconds), trials that need the policy remain after them
    optimizer, params = _start_graph(start_node, out, iterations=4)
    assert ros_client.call(Trigger, "/optimizer/start_training", timeout=30).success
    _wait(lambda: len(_history(out)["iterations"]) >= 1, 120, "the first iteration")
    os.kill(optimizer.pid, signal.SIGKILL)            # the optimizer dies mid-run
    optimizer.proc.wait(10)
    done_before = len(_history(out)["iterations"])
    start_node("optimizer", **params)
    # the killed node's service lingers in DDS discovery until its lease ends; a request that
    # went to it is never answered, so ask again (what `primlafd training start` does)
    answer = ros_client.call_retrying(Trigger, "/optimizer/start_training", timeout=3, attempts=12)
    assert answer.success and json.loads(answer.message)["resumed"] is True
    # once the resumed optimizer has finished an iteration of its own, the policy stops (mid-trial
    # or between trials: down 12 s, longer than a trial) and comes back a little later. (Not
    # keyed to a bag appearing: the killed optimizer may have left a recording running into the
    # next trial's bag.)
    _wait(lambda: len(_history(out)["iterations"]) > done_before, 120, "an iteration after the resume")
    assert len(_history(out)["iterations"]) < 4, "the training ended before the policy could be stopped"
    policy = next(n for n in start_node.__self__.nodes if n.name == "primitive_policy" and n.alive())
    policy.proc.send_signal(signal.SIGTERM)
    policy.proc.wait(10)
    time.sleep(12)      # down for longer than a call waits for a service (10 s), whenever it hit
    start_node("primitive_policy", use_sim_time=True, time_limit=TIME_LIMIT, task=TASK)
    _wait(lambda: _history(out).get("status") == "finished", 240, "the training to finish")
    h = _history(out)
    seeds = [t["seed"] for it in h["iterations"] for t in it["trials"]]
    assert [it["iteration"] for it in h["iterations"]] == [1, 2, 3, 4]
    assert seeds == [training_seed(0, i, t, 2) for i in (1, 2, 3, 4) for t in (0, 1)], "each trial exactly once"
    # the outage (12 s + the restart) was waited for by the trial it hit: a call in flight to the
    # policy failed and the trial ran again (the failure kept with it), or, stopped between two
    # trials, the next trial's parameter set waited for the policy to come back (set_parameters
    # tries twice for 10 s): that trial then took longer than the outage
    retried = [t for it in h["iterations"] for t in it["trials"] if t["failed_attempts"]]
    trials = [t for it in h["iterations"] for t in it["trials"]]
    if retried:
        assert len(retried) == 1 and "primitive_policy" in retried[0]["failed_attempts"][0]["reason"]
    else:
        assert max(t["wall_s"] for t in trials) > 12.0, [t["wall_s"] for t in trials]


def test_bad_training_requests_are_refused_and_the_optimizer_lives_on(start_node, ros_client, tmp_path):
    from std_srvs.srv import Trigger
    out = tmp_path / "run"
    (tmp_path / "box.yaml").write_text("search_depth: [0.02, 0.01]\n")
    (tmp_path / "unknown.yaml").write_text("search_wobble: [0, 1]\n")
    (tmp_path / "a_file").write_text("")
    optimizer = start_node("optimizer", task=TASK, objective="time", output_dir=str(out))
    for change, words in [({"iterations": 0}, "iterations must be a positive integer"),
                          ({"task": "hexagon"}, "unknown task"),
                          ({"objective": "speed"}, "unknown objective"),
                          ({"search_space": str(tmp_path / "box.yaml")}, "min 0.02 > max 0.01"),
                          ({"search_space": str(tmp_path / "unknown.yaml")}, "unknown parameter(s) search_wobble"),
                          ({"output_dir": str(tmp_path / "a_file" / "run")}, "not writable"),
                          ({"cell": "lab"}, "cell must be one of sim, real"),
                          ({"operator_timeout": -1.0}, "operator_timeout must be")]:
        good = {"iterations": 3, "task": TASK, "objective": "time", "search_space": "", "output_dir": str(out),
                "cell": "sim", "operator_timeout": 0.0}
        assert all(r.successful for r in ros_client.set_parameters("optimizer", **{**good, **change}))
        answer = ros_client.call(Trigger, "/optimizer/start_training", timeout=30)
        assert not answer.success and words in answer.message, answer.message
        assert optimizer.alive()
    assert not (out / "history.json").exists()


@pytest.mark.slow
def test_real_cell_training_resets_once_starts_each_trial_at_the_start_and_bags_carry_the_estimate(tmp_path):
    """`train --ros --cell real --in-loop-controller` (issue 21): the bridge is reset once for the
    whole run, each trial starts from the start pose (after the retraction of the one before), the
    policy is given the seeded estimate and its own call is the success; the bags carry the
    estimate, and the state topics at 100 Hz; three processes (the controller inside the bridge's)."""
    from primlafd_ros.core.robot.pose_error import Perturbation, estimate_from_error
    from primlafd_ros.core.tasks.library import TaskLibrary
    from primlafd_ros.core.transforms import matrix_from_quaternion
    from primlafd_ros.recording.bags import BagReader
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "train", "--task", "round", "--objective", "time",
                        "--iterations", "2", "--trials", "2", "--eval-trials", "1", "--time-limit", "8",
                        "--initial-design", "random", "--ros", "--cell", "real", "--in-loop-controller",
                        "--out", str(out), "--quiet", "--json"], capture_output=True, text=True, timeout=500)
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["mode"] == "ros" and summary["state"] == "finished" and summary["iterations"] == 2
    # --in-loop-controller: three processes, the controller inside the bridge's (no node log of its own)
    logs = {p.name for p in out.glob("logs/train_*/*.log")}
    assert "mujoco_bridge.log" in logs and "impedance_controller.log" not in logs, logs
    bags = sorted((out / "bags").glob("iter_*.mcap"))
    assert len(bags) == 4
    stamps = [m.decode().header.stamp for m in BagReader(bags[0]).messages(["/joint_states"])]
    ms = np.array([s.sec * 1000 + round(s.nanosec / 1e6) for s in stamps])
    assert len(ms) > 100 and np.all(ms % 10 == 0) and np.median(np.diff(ms)) == 10, "100 Hz joint states"
    assert any(True for _ in BagReader(bags[0]).messages(["/ee_pose"]))
    h = _history(out)
    assert len(h["iterations"]) == 2 and all(len(it["trials"]) == 2 for it in h["iterations"])
    trials = [t for it in h["iterations"] for t in it["trials"]]
    trials += json.loads((out / "evaluation.json").read_text())["trials"]
    assert len(trials) == 5
    nominal = TaskLibrary.load()["round"].nominal_hole_pose.matrix()
    for t in trials:
        a = t["audit"]
        assert a["cell"] == "real" and a["resets"] == 1, a                # never reset after the first
        assert a["start_error_mm"] < 2.0 and a["start_error_deg"] < 1.0, a  # stated tolerance: 2 mm, 1 deg
        assert t["success"] == a["policy_success"] and a["judge"] == "policy" and isinstance(a["truth_success"], bool)
        assert a["retraction"]["termination"] == "returned"
        delta = Perturbation().sample(t["seed"])
        np.testing.assert_allclose(a["estimate_error"], delta, atol=1e-6)
        msgs = [m.decode() for m in BagReader(out / t["bag"]).messages(["/primitive_policy/hole_estimate"])]
        assert msgs, f"{t['bag']} has no hole estimate"
        pose = msgs[-1].pose
        est = estimate_from_error(nominal, delta)
        np.testing.assert_allclose([pose.position.x, pose.position.y, pose.position.z], est[:3, 3], atol=1e-9)
        q = pose.orientation
        np.testing.assert_allclose(matrix_from_quaternion([q.w, q.x, q.y, q.z]), est[:3, :3], atol=1e-9)


def test_a_hole_estimate_outside_the_told_error_is_refused_naming_the_axis(start_node, ros_client):
    from primlafd_ros.core.tasks.library import TaskLibrary
    from primlafd_ros.recording.messages import pose_vector
    policy = start_node("primitive_policy", task="round")
    nominal = TaskLibrary.load()["round"].nominal_hole_pose.matrix()
    far = nominal.copy()
    far[:3, 3] += far[:3, :3] @ np.array([0.0, 0.008, 0.0])              # 8 mm off in y
    [res] = ros_client.set_parameters("primitive_policy", hole_estimate=pose_vector(far))
    assert not res.successful and "in y" in res.reason and "8.00 mm" in res.reason, res.reason
    [res] = ros_client.set_parameters("primitive_policy", hole_estimate=[float("nan")] * 7)
    assert not res.successful and "hole_estimate" in res.reason
    [res] = ros_client.set_parameters("primitive_policy", max_estimate_translation=0.0)
    assert not res.successful and "max_estimate_translation" in res.reason
    near = nominal.copy()
    near[:3, 3] += near[:3, :3] @ np.array([0.0, -0.004, 0.0])
    [res] = ros_client.set_parameters("primitive_policy", hole_estimate=pose_vector(near))
    assert res.successful and policy.alive()


def test_a_retraction_that_cannot_free_the_peg_stops_real_cell_training_naming_it(start_node, ros_client, tmp_path):
    """A jam constructed by fault injection (``/mujoco_bridge/jam`` welds the peg to the plate)
    during the second iteration: the retraction after that trial fails (``stuck``, or the wrench
    limit when it pulls against the weld), training stops with a message naming the retraction,
    and history.json keeps the finished iteration."""
    from std_srvs.srv import Trigger
    out = tmp_path / "run"
    start_node("mujoco_bridge", task="round", seed=0, in_loop_controller=True)
    start_node("primitive_policy", use_sim_time=True, time_limit=6.0, task="round")
    start_node("bag_recorder", output_dir=str(out), use_sim_time=True)
    optimizer = start_node("optimizer", task="round", objective="time", iterations=3, trials_per_iteration=2,
                           evaluation_trials=0, initial_points=2, initial_design="random", output_dir=str(out),
                           recovery_timeout=20.0, cell="real")
    follow = subprocess.Popen([sys.executable, "-m", "primlafd_ros.cli", "training", "start", "--follow", "--json"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait(lambda: len(_history(out)["iterations"]) >= 1, 300, "the first iteration")
        assert ros_client.call(Trigger, "/mujoco_bridge/jam", timeout=10).success
        stdout, stderr = follow.communicate(timeout=300)
    finally:
        if follow.poll() is None:
            follow.kill()
            follow.wait()
    assert follow.returncode != 0
    said = stdout + stderr
    # welded in the hole, the extraction ends "stuck"; welded above it (the jam came mid-approach),
    # the way home ends at the wrench limit or its time-out, depending on the pose. Either way the
    # retraction is named, and which of its primitives failed how.
    assert "RetractionFailed: retraction" in said and "free the peg" in said, said
    assert any(w in said for w in ("extract: stuck", "return: fault: wrench_limit", "return: return_timeout")), said
    h = _history(out)
    assert len(h["iterations"]) == 1 and len(h["iterations"][0]["trials"]) == 2
    assert all((out / t["bag"]).exists() for t in h["iterations"][0]["trials"])
    assert optimizer.alive()


def test_an_operator_judges_real_cell_trials_over_judge_and_the_policys_call_is_kept(start_node, ros_client, tmp_path):
    """``operator_timeout``: each real-cell trial waits for ``/optimizer/judge``; the operator's
    verdict is the trial's success, the policy's call and the ground truth stay in its audit."""
    from std_srvs.srv import SetBool, Trigger
    out = tmp_path / "run"
    start_node("mujoco_bridge", task="round", seed=0, in_loop_controller=True)
    start_node("primitive_policy", use_sim_time=True, time_limit=6.0, task="round")
    start_node("bag_recorder", output_dir=str(out), use_sim_time=True)
    start_node("optimizer", task="round", objective="time", iterations=1, trials_per_iteration=2, evaluation_trials=0,
               initial_points=1, initial_design="random", output_dir=str(out), cell="real", operator_timeout=60.0)
    assert ros_client.call(Trigger, "/optimizer/start_training", timeout=30).success
    assert not ros_client.call(SetBool, "/optimizer/judge", SetBool.Request(data=True), timeout=10).success
    judged, end = 0, time.monotonic() + 240
    while judged < 2 and time.monotonic() < end:
        if ros_client.call(SetBool, "/optimizer/judge", SetBool.Request(data=judged == 0), timeout=10).success:
            judged += 1            # the first trial: "seated", the second: "not seated"
        time.sleep(0.5)
    assert judged == 2
    _wait(lambda: len(_history(out)["iterations"]) == 1, 120, "the iteration")
    trials = _history(out)["iterations"][0]["trials"]
    assert [t["success"] for t in trials] == [True, False]
    assert all(t["audit"]["judge"] == "operator" and isinstance(t["audit"]["policy_success"], bool) for t in trials)
