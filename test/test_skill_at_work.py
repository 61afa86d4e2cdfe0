"""A learned skill at work on a live cell (issue 34): the policy loads a training's skill file,
takes each insertion's hole pose from the cell's perception, counts what it does per skill
(``~/stats``, ``/diagnostics``), and inserts again and again with no reset."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.production import ERROR, OK, WARN, SkillStats
from primlafd_ros.core.learning.skill_file import SkillFileError, read_skill, write_ros_parameters

TASK = "round"


def _skill(tmp_path: Path, **changes) -> Path:
    params = PrimitiveParams.load(Path(__file__).resolve().parents[1] / "config" / "expert_params.yaml", key=TASK)
    doc = {"task": TASK, "hole": [[0.0, 0.0]], "params": params.as_dict(), "objective": "time",
           "provenance": {"robot": "/somewhere/lrmate200id.yaml"}}
    doc.update(changes)
    path = tmp_path / f"skill_{len(list(tmp_path.glob('skill_*')))}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_skill_files_are_read_in_each_form_and_bad_ones_are_refused_by_name(tmp_path):
    good = read_skill(_skill(tmp_path), TASK, "lrmate200id.yaml")
    assert good.task == TASK and good.params["insertion_depth"] > 0
    ros = write_ros_parameters(tmp_path / "skill_params.yaml", good.params, TASK)
    doc = yaml.safe_load(ros.read_text())
    assert doc["primitive_policy"]["ros__parameters"]["task"] == TASK
    assert read_skill(ros, TASK).params == good.params
    flat = tmp_path / "best_params.yaml"
    good.params.save(flat)
    assert read_skill(flat, TASK).params == good.params
    with pytest.raises(SkillFileError, match="task 'triangle'"):
        read_skill(_skill(tmp_path, task="triangle"), TASK)
    with pytest.raises(SkillFileError, match="arm 'ur5e.yaml'"):
        read_skill(_skill(tmp_path, provenance={"robot": "ur5e.yaml"}), TASK, "lrmate200id.yaml")
    bad = dict(good.params.as_dict(), insertion_depth=5.0)
    with pytest.raises(SkillFileError, match="insertion_depth"):
        read_skill(_skill(tmp_path, params=bad), TASK)
    with pytest.raises(SkillFileError, match="does not exist"):
        read_skill(tmp_path / "nothing.yaml", TASK)


def test_production_statistics_and_the_health_level():
    s = SkillStats("skill.yaml", window=4)
    assert s.level(0.9, 0.7) == OK and s.summary()["insertions"] == 0
    for ok, why, t in [(True, "seated", 8.0), (True, "seated", 10.0), (False, "time_limit", 20.0),
                       (False, "fault: wrench_limit", 3.0)]:
        s.record(ok, why, t)
    d = s.summary()
    assert (d["insertions"], d["seated"], d["wrench_faults"]) == (4, 2, 1)
    assert d["terminations"] == {"seated": 2, "time_limit": 1, "fault: wrench_limit": 1}
    assert d["seat_time_median_s"] == 9.0 and s.level(0.9, 0.7) == ERROR and s.level(0.9, 0.4) == WARN
    for _ in range(4):
        s.record(True, "seated", 9.0)
    assert s.recent_success_rate == 1.0 and s.level(0.9, 0.7) == OK and s.summary()["seated"] == 6


@pytest.mark.slow
def test_a_trained_skill_inserts_ten_times_on_one_cell_without_a_reset(tmp_path, start_node, ros_client):
    """Train 2 iterations; a cell (bridge with hole_error:=false, controller, policy with skill:=
    the result) takes 10 seeded hole estimates on hole_pose_estimate, inserting and retracting
    with no reset: every insertion answers, the policy's successes equal the ground truth,
    ~/stats and /diagnostics carry the counts; a stale or wrong-frame estimate, a skill file of
    another task, out of range or missing are refused by name, and the next insertion works."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from std_srvs.srv import Trigger

    from primlafd_ros.core.robot.pose_error import estimate_from_error
    from primlafd_ros.core.tasks.library import TaskLibrary
    from primlafd_ros.recording.messages import pose_stamped
    from primlafd_ros.ros.insertion_client import load_skill, run_insertions
    run = tmp_path / "run"
    demos = tmp_path / "demos"
    from primlafd_ros.recording.demonstrations import record_demonstrations_in_process
    record_demonstrations_in_process(TASK, 2, demos)
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "train", "--task", TASK, "--objective", "time",
                        "--iterations", "2", "--trials", "2", "--eval-trials", "0", "--time-limit", "12",
                        "--demos", str(demos), "--seed", "9", "--out", str(run), "--quiet", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    skill = run / "skill.yaml"
    assert (run / "skill_params.yaml").is_file()
    learned = read_skill(skill, TASK)

    start_node("mujoco_bridge", task=TASK, hole_error=False, in_loop_controller=True)
    start_node("primitive_policy", task=TASK, use_sim_time=True, lockstep=True, skill=str(skill),
               hole_estimate_max_age=30.0, time_limit=12.0)
    c = ros_client
    c.wait_for_services(["/mujoco_bridge/reset", "/primitive_policy/execute"], 60)
    got = c.get_parameters("primitive_policy", list(learned.params))
    assert got == pytest.approx(dict(learned.params.items())), "skill:= set the parameters"
    diagnostics = []
    c.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
    estimates = c.node.create_publisher(PoseStamped, "/hole_pose_estimate", 1)
    assert c.call(Trigger, "/mujoco_bridge/reset").success

    def publish(pose, frame="base_link"):
        estimates.publish(pose_stamped(pose[:3, 3], pose[:3, :3], 0.0, frame))
        c.spin_for(0.5)

    def insert():
        return json.loads(c.call(Trigger, "/primitive_policy/execute", timeout=120).message)

    nominal = TaskLibrary.load()[TASK].nominal_hole_pose.matrix()
    load_skill(c, str(skill))
    rows = run_insertions(c, nominal, range(20_000, 20_010), "seeded")["insertions"]
    for row in rows:
        print(f"  {row}")
        assert row["retraction"] == "returned", row
        assert row["truth_success"] or not row["success"], f"the policy called a seat that is not one: {row}"
    seated, truth = sum(r["success"] for r in rows), sum(r["truth_success"] for r in rows)
    # the policy's own call never claims a seat the ground truth denies; it can miss one (a peg
    # seated as the time ran out: measured 5 called of 6 seated here, 7 of 9 with 15 s episodes)
    assert len(rows) == 10 and 1 <= seated <= truth, (seated, truth)
    stats = json.loads(c.call(Trigger, "/primitive_policy/stats").message)
    assert stats["skill"] == str(skill)
    mine = next(s for s in stats["skills"] if s["skill"] == str(skill))
    assert (mine["insertions"], mine["seated"]) == (10, seated)
    assert json.loads(c.call(Trigger, "/mujoco_bridge/stats").message)["resets"] == 1
    c.spin_until(lambda: diagnostics, 5, "/diagnostics")
    status = next(s for s in diagnostics[-1].status if s.name.endswith(str(skill)))
    values = {kv.key: kv.value for kv in status.values}
    assert values["insertions"] == "10" and values["seated"] == str(seated)
    # the level a cell's monitor alarms on: the rate over the last stats_window against the two bars
    rate = seated / 10
    for warn, error, level in [(0.0, 0.0, 0), (rate + 0.01, 0.0, 1), (1.01, rate + 0.01, 2)]:
        assert all(r.successful for r in c.set_parameters("primitive_policy", warn_success_rate=warn,
                                                          error_success_rate=error))
        diagnostics.clear()
        c.spin_until(lambda: diagnostics, 5, "/diagnostics")      # published every second
        status = next(s for s in diagnostics[-1].status if s.name.endswith(str(skill)))
        assert status.level == bytes([level]), (warn, error, status)
        assert status.message.startswith(["OK", "WARN", "ERROR"][level] + f": {100 * rate:.0f} % seated over the last 10")

    # bad input: refused by name, the cell goes on
    publish(nominal, frame="camera")
    assert "frame 'camera'" in insert()["error"]
    c.set_parameters("primitive_policy", hole_estimate_max_age=0.2)
    c.spin_for(0.5)                                                # the estimate grows older than 0.2 s
    assert "old" in insert()["error"]
    c.set_parameters("primitive_policy", hole_estimate_max_age=30.0)
    other = _skill(tmp_path, task="triangle")
    out_of_range = _skill(tmp_path, params=dict(learned.params.as_dict(), insertion_depth=5.0))
    for bad, needle in [(other, "task 'triangle'"), (out_of_range, "insertion_depth"),
                        (tmp_path / "missing.yaml", "does not exist")]:
        result = c.set_parameters("primitive_policy", skill=str(bad))
        assert not result[0].successful and needle in result[0].reason, result[0].reason
    assert c.get_parameters("primitive_policy", ["skill"])["skill"] == str(skill), "it keeps its skill"
    c.set_parameters("primitive_policy", retract_after=True)      # the retraction comes with the answer
    publish(estimate_from_error(nominal, np.zeros(6)))
    out = insert()
    assert out["termination"] != "not_started" and not out.get("error"), out
    assert out["retraction"]["termination"] == "returned", out
    c.set_parameters("primitive_policy", retract_after=False)
    # the command-line face: a bad skill is one clear line; a good one inserts and prints the statistics
    cli = [sys.executable, "-m", "primlafd_ros.cli", "insert", "--n", "1", "--json"]
    refused = subprocess.run(cli + ["--skill", str(other)], capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "task 'triangle'" in refused.stderr, refused.stdout + refused.stderr
    done = subprocess.run(cli + ["--skill", str(skill)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1])["insertions"] == 12
    # --hole nominal: this cell's hole is where the robot believes (hole_error:=false): every seat
    # is called, from the depth against the nominal pose (printed: one JSON line per insertion)
    nominal_run = subprocess.run(cli + ["--skill", str(skill), "--hole", "nominal", "--n", "3"],
                                 capture_output=True, text=True, timeout=300)
    assert nominal_run.returncode == 0, nominal_run.stdout + nominal_run.stderr
    *rows, mine = [json.loads(line) for line in nominal_run.stdout.strip().splitlines()]
    assert [(r["success"], r["truth_success"]) for r in rows] == [(True, True)] * 3, rows
    assert mine["insertions"] == 15 and mine["seated"] == stats_seated(c, skill), mine
    # --hole topic: the estimate is someone else's (here this test's, 1 mm off the nominal pose)
    off = nominal.copy()
    off[:3, 3] += nominal[:3, :3] @ [0.001, 0.0, 0.0]
    publish(off)
    topic_run = subprocess.run(cli + ["--skill", str(skill), "--hole", "topic"], capture_output=True, text=True,
                               timeout=300)
    assert topic_run.returncode == 0, topic_run.stdout + topic_run.stderr
    *rows, mine = [json.loads(line) for line in topic_run.stdout.strip().splitlines()]
    assert len(rows) == 1 and (rows[0]["truth_success"] or not rows[0]["success"]), rows
    assert mine["insertions"] == 16, mine


def stats_seated(client, skill) -> int:
    """The policy's own count of seats with ``skill`` (its ~/stats)."""
    from std_srvs.srv import Trigger
    stats = json.loads(client.call(Trigger, "/primitive_policy/stats").message)
    return next(s for s in stats["skills"] if s["skill"] == str(skill))["seated"]
