"""The pose-error bound the robot is told (``--pose-error MM,DEG``, core/skills/error_bound.py):
parsed and refused by name, carried by a skill file, and what the default preset's primitives
make of it on the real physics: with the hole where the robot believes, the policy calls the
seat it reaches (before: every episode ran to the 20 s limit), and never calls one it did not."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from primlafd_ros.core.learning.skill_file import read_skill, write_ros_parameters
from primlafd_ros.core.learning.training_config import TrainingConfig
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.robot.pose_error import Perturbation
from primlafd_ros.core.skills.error_bound import ErrorBound
from primlafd_ros.core.skills.primitives import PolicyConfig
from primlafd_ros.core.transforms import rpy_to_matrix
from primlafd_ros.sim.episode import EpisodeRunner

EXPERT = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")


def test_the_bound_is_read_as_mm_and_deg_and_bad_ones_are_refused_by_name():
    b = ErrorBound.parse("0.5,0.6")
    assert (b.translation, b.rotation) == (0.0005, math.radians(0.6)) and b.text() == "0.5,0.6"
    assert ErrorBound.parse("5,6") == ErrorBound() == ErrorBound.from_units(b.__class__().mm, ErrorBound().deg)
    assert Perturbation.of(ErrorBound()) == Perturbation()          # the paper's, the simulation's default
    for bad, needle in (("5", "give MM,DEG"), ("a,b", "give MM,DEG"), ("1,2,3", "give MM,DEG"),
                        ("-1,2", "mm must be a finite number >= 0"), ("1,nan", "deg must be a finite"),
                        ("1,45", "below 30 deg")):
        with pytest.raises(ValueError, match=needle):
            ErrorBound.parse(bad)
    with pytest.raises(ValueError, match="pose_error_mm|mm must be"):
        TrainingConfig(task="round", pose_error_mm=-1.0)


@pytest.mark.parametrize("mm,deg", [(5.0, 6.0), (0.5, 0.6), (2.0, 3.0)])
def test_a_depth_read_from_the_seat_reference_is_never_more_than_the_true_one(mm, deg):
    """Any true hole inside the bound, a tip d along its axis: the depth below the level plane
    through ``seat_reference`` is at most d (so a seat called from it is a seat)."""
    b = ErrorBound.from_units(mm, deg)
    ref = b.seat_reference()
    rng = np.random.default_rng(3)
    for _ in range(2000):
        delta = np.r_[rng.uniform(-b.translation, b.translation, 3), rng.uniform(-b.rotation, b.rotation, 3)]
        d = rng.uniform(0.0, 0.03)
        tip = delta[:3] + rpy_to_matrix(delta[3:]) @ np.array([0.0, 0.0, -d])   # nominal frame
        assert ref[2] - tip[2] <= d + 1e-12


def test_the_slide_comes_only_where_the_face_always_overlaps_the_opening():
    tenth, paper = ErrorBound.from_units(0.5, 0.6), ErrorBound()
    assert tenth.overlaps(radius=0.015, inradius=0.0149)                  # round at a tenth of the error
    assert not paper.overlaps(radius=0.015, inradius=0.0149)              # 6 deg lifts its rim 2 mm
    assert not tenth.overlaps(radius=0.0067, inradius=0.0010)             # the opening can leave the face
    assert tenth.slide_length() == pytest.approx(math.sqrt(2) * (0.0005 + 0.0005 * math.tan(math.radians(0.6)) + 0.0005))


def test_a_skill_file_records_the_bound_it_was_learned_for(tmp_path):
    cfg = TrainingConfig.preset("default", task="round", pose_error_mm=0.5, pose_error_deg=0.6)
    assert cfg.policy().pose_error == ErrorBound.from_units(0.5, 0.6)
    doc = {"task": "round", "hole": [[0.0, 0.0]], "params": EXPERT.as_dict(),
           "provenance": {"config": {"episode_time_limit": 20.0, "primitives": "guided",
                                     "pose_error_mm": 0.5, "pose_error_deg": 0.6}}}
    (tmp_path / "skill.yaml").write_text(yaml.safe_dump(doc))
    skill = read_skill(tmp_path / "skill.yaml", "round")
    assert skill.policy.pose_error == ErrorBound.from_units(0.5, 0.6)
    ros = read_skill(write_ros_parameters(tmp_path / "skill_params.yaml", EXPERT, "round", skill.policy), "round")
    assert ros.policy == skill.policy                                     # the --params-file carries it
    doc["provenance"]["config"]["pose_error_mm"] = "half"
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match="the pose error it was learned for"):
        read_skill(tmp_path / "bad.yaml", "round")


@pytest.fixture(scope="module")
def exact():
    """A runner whose hole is exactly where the robot believes, and whose policy is told so."""
    return EpisodeRunner(config=PolicyConfig(pose_error=ErrorBound(0.0, 0.0)))


@pytest.mark.parametrize("task", ["round", "rj45"])
def test_with_no_error_the_peg_goes_straight_in_and_the_seat_is_called_within_four_seconds(exact, task):
    params = PrimitiveParams.load(config_path("expert_params.yaml"), key=task)
    r = exact.run(task, params, seed=0, record=False)
    names = [p["name"] for p in r.primitives]
    assert r.success and r.termination == "seated" and names == ["alignment", "contact", "insertion"]
    assert r.primitives[1]["reason"] == "entered" and r.duration_s <= 4.0
    assert exact.sim.hole_perturbation().tolist() == [0.0] * 6


def test_the_paper_preset_ignores_the_bound():
    """eq. 4-7 bit for bit: the same episode whatever it is told."""
    told = [EpisodeRunner(config=PolicyConfig(paper_exits=True, pose_error=b)) for b in (ErrorBound(), ErrorBound(0.0, 0.0))]
    for r in told:
        r.sim.perturbation = Perturbation()                               # the same hole for both
    a, b = (t.run("round", EXPERT, seed=3) for t in told)
    assert a.trajectory.position == b.trajectory.position and a.termination == b.termination


def test_evaluate_reports_terminations_and_time_to_seat_and_writes_one_line_per_trial(tmp_path):
    out = tmp_path / "trials.jsonl"
    run = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "evaluate", "--task", "round", "--seeds", "0-2",
                          "--workers", "1", "--pose-error", "0,0", "--trials-out", str(out), "--json"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    row = json.loads(run.stdout.strip().splitlines()[-1])
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert row["terminations"] == {"seated": 3} and row["false_seats"] == 0 and row["pose_error"] == "0,0"
    times = sorted(x["duration_s"] for x in lines)
    assert row["seated_time_s_median"] == pytest.approx(times[1], abs=0.01) and times[1] <= 4.0
    assert row["seated_time_s_p90"] == pytest.approx(times[2], abs=0.01)
    assert [x["seed"] for x in lines] == [0, 1, 2] and all(x["failure_class"] == "seated" and x["called"] for x in lines)
    bad = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "evaluate", "--pose-error", "5"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "give MM,DEG" in bad.stderr and "Traceback" not in bad.stderr


def test_at_a_tenth_of_the_error_a_peg_on_the_rim_slides_off_its_support_and_drops_in():
    """Round at +-0.5 mm / +-0.6 deg, a pose (dev seed 7004) where the face lands on the rim: the
    search begins with the slide away from the centre of pressure, and the peg is in within 2 s
    (the start's sweep alone, without the slide: 9.3 s of search on this pose)."""
    tenth = ErrorBound.from_units(0.5, 0.6)
    r = EpisodeRunner(config=PolicyConfig(pose_error=tenth)).run("round", PrimitiveParams(_start("round")), 7004,
                                                                  record=False)
    search = next(p for p in r.primitives if p["name"] == "search")
    assert r.success and r.termination == "seated"
    assert search["reason"] == "hole_found" and search["t_exit"] - search["t_enter"] < 2.0
    assert 0 < search["detail"]["slid_mm"] < 1e3 * tenth.slide_length()          # it dropped while sliding


def _start(task: str) -> dict:
    """The task's demonstration start as the default preset reads it off its 10 demonstrations
    (recorded by benchmarks/reliability.py: results/bench_reliability_starts.yaml)."""
    return yaml.safe_load((Path(__file__).parents[1] / "results" / "bench_reliability_starts.yaml").read_text())[task]


def test_a_narrow_search_widens_to_the_starts_own_sweep_after_half_its_period():
    """The narrow sweep (a tenth of the error: 1 mm, light press, 1/7 Hz) gives way to the start's
    sweep (its A, f and gamma) after half a period without the opening, from the figure's start."""
    from primlafd_ros.core.skills.primitives import LissajousSearch, TaskObservation, rot_z
    p = PrimitiveParams(_start("round"))
    bound = ErrorBound.from_units(0.5, 0.6)
    s = LissajousSearch(p, PolicyConfig(pose_error=bound))
    s.narrow(bound.search_reach(), 0.0)
    assert s.a_x == pytest.approx(bound.search_reach()) and s.f1 == pytest.approx(1 / 7)
    assert s.gamma * p.search_stiffness_z == pytest.approx(2.0)                # 2 N, not the start's press

    def at(t):
        return TaskObservation(t=t, position=np.zeros(3), rotation=rot_z(0.0), force=np.array([0.0, 0.0, 2.0]))

    s.enter(at(0.0))
    s.target(at(0.0))
    assert s.target(at(3.4))[0][0] != pytest.approx(0.0) and s.narrowed       # still narrow at 3.4 s
    s.target(at(3.6))                                                          # 0.5 / (1/7) = 3.5 s
    assert not s.narrowed and (s.a_x, s.f1, s.gamma) == (p.search_amplitude_x, p.search_frequency, p.search_depth)
    goal = s.target(at(3.6 + 1.3))[0]
    w = 2 * math.pi * p.search_frequency * 1.3                                 # its clock from the widening
    assert goal[0] == pytest.approx(p.search_amplitude_x * math.sin(7 * w), abs=1e-4)
