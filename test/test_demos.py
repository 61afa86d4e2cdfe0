"""Demonstrations: the simulated person, recorded over the node graph, ingested, fitted, scored."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from primlafd_ros.core.skills.demonstrator import Demonstrator, minimum_jerk
from primlafd_ros.core.tasks.library import TaskLibrary

LIB = TaskLibrary.load()


def test_minimum_jerk_profile():
    assert minimum_jerk(0) == 0 and minimum_jerk(1) == 1 and minimum_jerk(0.5) == pytest.approx(0.5)
    s = np.linspace(0, 1, 101)
    v = np.gradient([minimum_jerk(x) for x in s], s)
    assert v[0] < 0.01 and v[-1] < 0.01 and v.max() == pytest.approx(1.875, abs=0.01)


def test_each_demonstration_differs_and_misjudges_the_hole_by_a_few_mm():
    hole = LIB["round"].nominal_hole_pose.matrix()
    demos = [Demonstrator(LIB["round"], hole, seed=s) for s in range(50)]
    errors = np.array([np.linalg.norm(d.felt_center[:2]) for d in demos])
    assert 0.0005 < np.median(errors) < 0.005
    assert len({round(d.reach_time, 6) for d in demos}) == 50


def test_the_person_takes_the_arm_as_it_is_and_turns_it_to_the_hole_s_yaw_on_the_way():
    """The first command holds the arm's own orientation (yawed 0.3 rad off the hole, whatever
    the person's own misjudged yaw); at the end of the reach the yaw is the hole's as they judge it."""
    from primlafd_ros.core.skills.primitives import Observation, rot_z
    hole = LIB["round"].nominal_hole_pose.matrix()
    d = Demonstrator(LIB["round"], hole, seed=3)
    start = hole[:3, :3] @ rot_z(0.3)
    at = hole[:3, :3] @ [0.02, -0.01, 0.08] + hole[:3, 3]
    first = d.step(Observation(position=at, rotation=start, wrench=np.zeros(6)), 0.0)
    np.testing.assert_allclose(first.rotation, start, atol=1e-12)
    last = d.step(Observation(position=at, rotation=start, wrench=np.zeros(6)), d.reach_time + 1e-3)
    np.testing.assert_allclose(last.rotation, d.hole[:3, :3], atol=1e-9)


@pytest.mark.slow
def test_demonstrations_record_ingest_and_fit(tmp_path):
    import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)
    from rosbags.highlevel import AnyReader
    out = tmp_path / "demos"
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "demos", "record", "--task", "rectangle",
                        "-n", "2", "--out", str(out), "--json"], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["demonstrations"] == 2 and 30 <= summary["mean_steps"] <= 80
    bags = sorted(out.glob("*.mcap"))
    assert len(bags) == 2
    with AnyReader([bags[0]]) as reader:
        topics = {c.topic for c in reader.connections}
    assert {"/joint_states", "/ee_pose", "/mujoco_bridge/hole_pose", "/demonstrator/state"} <= topics
    from primlafd_ros.recording.ingestion import load_trajectory
    traj = load_trajectory(bags[0])
    s = traj.states()
    assert s.shape[1] == 4 and np.allclose(np.diff(traj.time), 0.1)
    assert s[0, 2] > 30, "starts well above the plate (mm, hole frame)"
    assert abs(s[-1, 2] + 20) < 2.5 and np.hypot(*s[-1, :2]) < 1.0, "ends seated in the true hole"
    model = tmp_path / "m.json"
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "demos", "fit", "--demos", str(out), "--out",
                        str(model), "--components", "4", "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "score", "--model", str(model), "--bag",
                        str(bags[1]), "--task", "rectangle", "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    scored = json.loads(r.stdout)
    assert scored["success"] is True and np.isfinite(scored["objective"])


@pytest.mark.slow
def test_a_recording_killed_half_way_leaves_only_complete_bags_and_records_the_same_again(tmp_path):
    import signal
    import time
    from primlafd_ros.recording.bags import BagReader
    from primlafd_ros.recording.demonstrations import record_demonstrations_in_process
    from primlafd_ros.recording.ingestion import load_trajectory
    cut = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-c", "from primlafd_ros.recording.demonstrations import "
                             f"record_demonstrations_in_process as r; r('round', 10, {str(cut)!r})"])
    try:
        # killed as soon as a bag after the first complete one has begun: mid-bag, every time (a
        # bag is hundreds of ms of recording; the poll is 10 ms)
        deadline = time.monotonic() + 120
        while not (list(cut.glob("*.mcap")) and list(cut.glob("*.mcap.part"))) and time.monotonic() < deadline:
            assert proc.poll() is None, "the recording ended before it could be killed"
            time.sleep(0.01)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    bags, parts = sorted(cut.glob("*.mcap")), sorted(cut.glob("*.mcap.part"))
    assert 1 <= len(bags) < 10
    assert len(parts) == 1, f"the kill did not land in a bag: {parts}"
    for b in bags:                                   # every .mcap is complete (readable with its summary)
        BagReader(b).topics()
    rows = record_demonstrations_in_process("round", 2, cut)
    assert not list(cut.glob("*.part")) and len(rows) == 2
    ref = tmp_path / "ref"
    record_demonstrations_in_process("round", 2, ref)
    for a, b in zip(sorted(cut.glob("*.mcap"))[:2], sorted(ref.glob("*.mcap"))):
        np.testing.assert_array_equal(load_trajectory(a).states(), load_trajectory(b).states())
