"""Kinesthetic demonstrations captured from stock recordings (issue 24): the simulated person
pulls the teaching handle with the controller in teach mode, a recorder keeps only
/joint_states, /ft_sensor/wrench and /clock, and ``demos capture`` turns that into
demonstration bags that ingestion, ``demos fit`` and the demonstration start read unchanged.
Real physics, real bags, the real GMM."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from primlafd_ros.recording.bags import BagReader, BagWriter
from primlafd_ros.recording.capture import CaptureError, capture
from primlafd_ros.core.skills.demonstrator import Demonstrator, HandModel
from primlafd_ros.core.learning.objectives import LfdObjective
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.learning.seeds import DEMONSTRATION_BASE
from primlafd_ros.sim.episode import EpisodeRunner
from primlafd_ros.recording.episode_bag import EpisodeBag
from primlafd_ros.recording.ingestion import load_demonstrations, load_trajectory
from primlafd_ros.core.resources import config_path

REPO = Path(__file__).resolve().parent.parent
STOCK = {"/joint_states", "/ft_sensor/wrench", "/clock"}
# relative: held-out log p(xi) of the GMM fitted from the captured demonstrations vs the GMM of
# the same demonstrations recorded the direct way, each averaged over EM_STARTS fits (EM's
# random_state 0..EM_STARTS-1). One fit is no measure: on the same 5 demonstrations single fits
# range -383..-695 with EM's start alone (sd 50-86; 25 components on ~275 transitions), which
# is what failed CI with one fit. Measured over the graph, 40 starts (s.e. ~10 each): captured
# -496 / -501, direct -480 / -542 in two runs (-3 %, +8 %); captured with the nominal hole
# instead (the fixture off within its tolerance) -1021 / -1002; two groups of 5 people, both
# direct, differ by 11 %. (Before bag_recorder kept its subscriptions, the direct recorder lost
# the first 0.3-0.5 s of the first demonstration, and captured and direct differed by 12-45 %.)
TOLERANCE = 0.20
EM_STARTS = 40


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "primlafd_ros.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, cwd=REPO, env=os.environ.copy())


class _Both:
    """One episode written twice: as a stock recorder would (raw) and the direct way."""

    def __init__(self, raw: EpisodeBag, direct: EpisodeBag):
        self.bags = (raw, direct)

    def begin(self, hole):
        for b in self.bags:
            b.begin(hole)

    def __call__(self, *step):
        for b in self.bags:
            b(*step)


@pytest.fixture(scope="module")
def taught(tmp_path_factory):
    """4 round demonstrations by hand in teach mode, in-process, each recorded raw and direct."""
    out = tmp_path_factory.mktemp("taught")
    runner = EpisodeRunner()
    raw, direct = [], []
    (out / "raw").mkdir(), (out / "direct").mkdir()
    for k in range(4):
        bags = (EpisodeBag(out / "raw" / f"round_teach_{k}.mcap", runner.sim.joint_names, stock=True),
                EpisodeBag(out / "direct" / f"round_demo_{k:02d}.mcap", runner.sim.joint_names, full_rate=False))
        r = runner.run("round", None, DEMONSTRATION_BASE + k, skill=lambda info, hole, k=k:
                       Demonstrator(info.task, hole, k), hand=HandModel(), record=False, on_step=_Both(*bags))
        for b in bags:
            b.close()
        assert r.success, r.termination
        raw.append(bags[0].writer.path)
        direct.append(bags[1].writer.path)
    return out, raw, direct, runner


@pytest.mark.slow
def test_captured_demonstrations_match_the_direct_recording_of_the_same_teaching(taught, tmp_path):
    out, raw, direct, _ = taught
    assert set(BagReader(raw[0]).topics()) == STOCK
    result = capture(raw, "round", tmp_path / "demos")
    assert len(result.demonstrations) == 4 and not result.warnings
    for d, c in zip(direct, sorted((tmp_path / "demos").glob("*.mcap"))):
        a, b = load_trajectory(d, signals=True), load_trajectory(c, signals=True)
        assert abs(len(a) - len(b)) <= 2, (len(a), len(b))
        # the hole from the seated peg: within the clearance of the true one
        assert np.linalg.norm(a.hole_pose[:3, 3] - b.hole_pose[:3, 3]) < 5e-4
        assert np.linalg.norm(a.position[-1] - b.position[-1]) < 5e-4
        assert np.linalg.norm(a.position[0] - b.position[0]) < 1e-3
        assert b.force[:, 2].max() == pytest.approx(a.force[:, 2].max(), abs=0.5)
    # the demonstration start reads them unchanged; the equivalent targets give what the hand's aims gave
    from primlafd_ros.learning.training import TrainingConfig, demonstration_params
    p_direct = demonstration_params(TrainingConfig(task="round"), out / "direct", tmp_path)
    p_captured = demonstration_params(TrainingConfig(task="round"), tmp_path / "demos", tmp_path)
    for name in ("contact_force_threshold", "search_amplitude_x", "search_depth", "insertion_stiffness_z"):
        assert getattr(p_captured, name) == pytest.approx(getattr(p_direct, name), rel=0.1), name
    assert load_demonstrations(tmp_path / "demos")[0].shape[1] == 4


@pytest.mark.slow
def test_one_recording_holding_two_demonstrations_gives_two(taught, tmp_path):
    """A recording across a reset (the TCP jumps): each demonstration cut from its first motion."""
    _, raw, _, _ = taught
    joined = tmp_path / "two.mcap"
    with BagWriter(joined) as w:
        shift = 0
        for path in raw[:2]:
            r = BagReader(path)
            types = r.topics()
            last = 0
            for m in r.messages():
                w.write(m.topic, m.data, m.log_time_ns + shift, type_name=types[m.topic])
                last = m.log_time_ns
            shift += last + 1_000_000_000         # and a second of nothing
    result = capture([joined], "round", tmp_path / "demos")
    single = capture(raw[:2], "round", tmp_path / "single")
    assert [d["steps"] for d in result.demonstrations] == [d["steps"] for d in single.demonstrations]
    assert result.demonstrations[1]["from_s"] > 5.0


@pytest.mark.slow
def test_bad_recordings_get_one_line_naming_them(taught, tmp_path):
    _, raw, direct, runner = taught
    r = _cli("demos", "capture", "--bag", direct[0], "--out", tmp_path / "x")
    assert r.returncode != 0 and "has no /joint_states" in r.stderr and str(direct[0]) in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = _cli("--robot", REPO / "sim_assets" / "ur5e.yaml", "demos", "capture", "--bag", raw[0], "--out", tmp_path / "x")
    assert r.returncode != 0 and "joint_1" in r.stderr and "shoulder_pan_joint" in r.stderr, r.stderr
    # a person who never gets the peg in: they give up before the hole (2.5 s)
    never = tmp_path / "never.mcap"
    bag = EpisodeBag(never, runner.sim.joint_names, stock=True)
    runner.run("round", None, DEMONSTRATION_BASE + 30, skill=lambda info, hole: Demonstrator(info.task, hole, 30,
               time_limit=2.5), hand=HandModel(), record=False, on_step=bag)
    bag.close()
    r = _cli("demos", "capture", "--bag", never, "--out", tmp_path / "x")
    assert r.returncode != 0 and "never comes to rest in the hole" in r.stderr and "never.mcap" in r.stderr, r.stderr
    assert not (tmp_path / "x").exists(), "nothing written"


@pytest.mark.slow
def test_a_truncated_recording_gives_what_it_holds_and_says_what_was_lost(taught, tmp_path):
    _, raw, _, _ = taught
    data = Path(raw[1]).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(len(data) * 0.8)])               # the recorder killed near the end
    r = _cli("demos", "capture", "--bag", raw[0], cut, "--out", tmp_path / "demos", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["demonstrations"] == 1 and len(out["warnings"]) == 1
    assert "cut.mcap is truncated" in r.stderr and "is lost" in r.stderr and "bytes could not be read" in r.stderr
    r = _cli("demos", "capture", "--bag", cut, "--out", tmp_path / "none")
    assert r.returncode != 0 and "no complete demonstration" in r.stderr and "truncated" in r.stderr


def _tf_bag(source: Path, out: Path, transforms) -> Path:
    """``source`` copied with one /tf_static message holding ``transforms`` [(parent, child, 4x4)],
    encoded from tf2_msgs' schema text (tf2_msgs is not installed here, as on a bare cell PC)."""
    from mcap_ros2._dynamic import serialize_dynamic
    from primlafd_ros.recording.bags import ros2msg_schema
    from primlafd_ros.core.transforms import quaternion_from_matrix
    schema = ("geometry_msgs/TransformStamped[] transforms\n" + "=" * 80 + "\nMSG: geometry_msgs/TransformStamped\n"
              + ros2msg_schema("geometry_msgs/msg/TransformStamped"))
    encode = serialize_dynamic("tf2_msgs/msg/TFMessage", schema)["tf2_msgs/msg/TFMessage"]

    def stamped(parent, child, m):
        w, x, y, z = quaternion_from_matrix(m[:3, :3])
        return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": parent}, "child_frame_id": child,
                "transform": {"translation": dict(zip("xyz", map(float, m[:3, 3]))),
                              "rotation": {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}}}
    data = encode({"transforms": [stamped(*t) for t in transforms]})
    reader = BagReader(source)
    types = reader.topics()
    with BagWriter(out) as w:
        for i, m in enumerate(reader.messages()):
            if i == 0:
                w.write("/tf_static", data, m.log_time_ns, type_name="tf2_msgs/msg/TFMessage", schema_text=schema)
            w.write(m.topic, m.data, m.log_time_ns, type_name=types[m.topic])
    return out


@pytest.mark.slow
def test_the_hole_from_the_bags_tf_static(taught, tmp_path):
    """A cell that publishes the fixture's frame: ``--hole tf`` composes base_link -> table -> hole
    from the bag's /tf_static, decoded from the bag's own schema; the captured demonstration is
    then the direct one in the true hole's frame, to the arm model's precision."""
    from primlafd_ros.core.transforms import rpy_to_matrix
    _, raw, direct, _ = taught
    truth = load_trajectory(direct[0], signals=True)
    table = np.eye(4)
    table[:3, :3], table[:3, 3] = rpy_to_matrix([0.0, 0.0, 0.5]), [0.35, -0.12, 0.04]
    bag = _tf_bag(raw[0], tmp_path / "with_tf.mcap",
                  [("base_link", "table", table), ("table", "hole", np.linalg.inv(table) @ truth.hole_pose)])
    # the bytes are a real TFMessage: rosbags' own Jazzy definitions read them alike
    from rosbags.typesys import Stores, get_typestore
    m = next(BagReader(bag).messages(["/tf_static"]))
    theirs = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(m.data, "tf2_msgs/msg/TFMessage")
    ours = m.decode()
    assert [t.child_frame_id for t in theirs.transforms] == [t.child_frame_id for t in ours.transforms] == ["table", "hole"]
    assert theirs.transforms[1].transform.translation.z == ours.transforms[1].transform.translation.z
    r = _cli("demos", "capture", "--bag", bag, "--hole", "tf", "--out", tmp_path / "demos", "--json")
    assert r.returncode == 0, r.stderr
    got = load_trajectory(sorted((tmp_path / "demos").glob("*.mcap"))[0], signals=True)
    assert np.abs(got.hole_pose - truth.hole_pose).max() < 1e-9
    n = min(len(got), len(truth))
    assert np.abs(got.position[-n:] - truth.position[-n:]).max() < 1e-5, "the direct trajectory, by FK"
    # a frame that is not there, and a bag with no transforms: one line naming what was missing
    r = _cli("demos", "capture", "--bag", bag, "--hole", "tf", "--hole-frame", "socket", "--out", tmp_path / "x")
    assert r.returncode != 0 and "no frame 'socket'" in r.stderr and "hole, table" in r.stderr, r.stderr
    r = _cli("demos", "capture", "--bag", raw[0], "--hole", "tf", "--out", tmp_path / "x")
    assert r.returncode != 0 and "has no /tf or /tf_static" in r.stderr and str(raw[0]) in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "x").exists()


def _stuck_failures():
    """Failed round trials by construction (a search that can never exit, eq. 6 with zeta > gamma)."""
    expert = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")
    stuck = expert.replace(search_depth=0.004, search_exit_depth=0.008,
                           search_amplitude_x=0.0005, search_amplitude_y=0.0005)
    runner = EpisodeRunner()
    return [runner.run("round", stuck, s) for s in (3, 4)]


@pytest.mark.slow
def test_teaching_over_the_graph_captured_fits_the_gmm_the_direct_recording_fits(tmp_path, capsys):
    """Separate processes: bridge, controller (teach mode), demonstrator (hand mode), a stock
    recorder and a direct one. The GMM fitted from the captured demonstrations scores held-out
    demonstrations within ``TOLERANCE`` (mean log p(xi), relative, averaged over ``EM_STARTS`` fits)
    of the GMM fitted from the same demonstrations recorded the direct way, and failed trials below
    both."""
    raw, direct = tmp_path / "raw", tmp_path / "direct"
    r = _cli("demos", "record", "--hand", "-n", 5, "--out", raw, "--direct-out", direct, "--json", timeout=400)
    assert r.returncode == 0, r.stdout + r.stderr
    bags = sorted(raw.glob("*.mcap"))
    assert len(bags) == 5 and all(set(BagReader(b).topics()) == STOCK for b in bags)
    r = _cli("demos", "capture", "--bag", *bags, "--out", tmp_path / "demos", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["demonstrations"] == 5
    demos = {"captured": load_demonstrations(tmp_path / "demos"), "recorded": load_demonstrations(direct)}
    pairs = [(load_trajectory(d), load_trajectory(c))
             for d, c in zip(sorted(direct.glob("*.mcap")), sorted((tmp_path / "demos").glob("*.mcap")))]
    starts = [float(np.linalg.norm(a.position[0] - b.position[0])) for a, b in pairs]
    ends = [float(np.linalg.norm(a.position[-1] - b.position[-1])) for a, b in pairs]
    with capsys.disabled():
        print(f"\n  captured vs direct, first pose {[round(v * 1e3, 3) for v in starts]} mm, "
              f"last {[round(v * 1e3, 3) for v in ends]} mm")
    # cut at the first motion: measured 0.25-1.02 mm from the direct recording's first pose (10
    # demonstrations, two runs; 1.02 under load, 0.999 idle), while the hand moves 0.1-0.45 mm per
    # tick there: 1 mm was the edge of what the cut gives, not a margin. A cut one motion too late
    # (the person's pull toward the hole) is centimetres off.
    assert max(starts) < 2e-3, starts
    assert max(ends) < 5e-4, ends            # the hole from the seated peg
    # held out: other people (in-process, the direct way), and failed trials
    runner = EpisodeRunner()
    from primlafd_ros.recording.ingestion import IngestionConfig, states
    cols = IngestionConfig.load().state

    def st(result):
        t = result.trajectory
        return states(np.array(t.position), t.rotations(), cols)
    people = [runner.run("round", None, DEMONSTRATION_BASE + 40 + i,
                         skill=lambda info, hole, i=i: Demonstrator(info.task, hole, 40 + i)) for i in range(5)]
    stuck = _stuck_failures()
    assert all(p.success for p in people) and not any(f.success for f in stuck)
    held, failed = [st(p) for p in people], [st(f) for f in stuck]
    held_out = {k: [] for k in demos}
    for start in range(EM_STARTS):
        for k, d in demos.items():
            model = LfdObjective(random_state=start).fit(d)
            # the paper's J (eq. 8 + the success bonus): failures below held-out successes
            assert min(model.score(h, True) for h in held) > max(model.score(f, False) for f in failed), (k, start)
            held_out[k].append(np.mean([model.log_likelihood(h) for h in held]))   # log p(xi) alone
    j = {k: float(np.mean(v)) for k, v in held_out.items()}
    print("held-out log p over", EM_STARTS, "EM starts:", {k: (round(j[k], 1), round(float(np.std(v)), 1))
                                                          for k, v in held_out.items()})
    assert j["captured"] == pytest.approx(j["recorded"], rel=TOLERANCE), j
