"""Parameters read off demonstration bags (core/learning/demo_prior.py): the default initial design."""
from __future__ import annotations

import numpy as np
import pytest

from primlafd_ros.core.learning.demo_prior import DemonstrationError, DemoSignals, FROM_DEMONSTRATIONS, estimate, segment
from primlafd_ros.core.skills.demonstrator import HumanModel
from primlafd_ros.core.learning.parameterisation import Parameterisation
from primlafd_ros.core.params import HIGH, LOW, NAMES
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.recording.demonstrations import record_demonstrations_in_process
from primlafd_ros.recording.ingestion import load_trajectory
from primlafd_ros.learning.training import demonstration_params
from primlafd_ros.core.learning.training_config import TrainingConfig


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("demos")
    record_demonstrations_in_process("round", 3, d)
    return d


def _signals(path):
    from primlafd_ros.core.learning.demo_prior import in_nominal
    from primlafd_ros.core.tasks.library import TaskLibrary
    t = load_trajectory(path, signals=True)
    nominal = TaskLibrary.load()["round"].nominal_hole_pose.matrix()
    return DemoSignals(t.position, t.force, t.target_position, t.stiffness,
                       in_nominal(t.position, t.hole_pose, nominal), t.rotation, t.target_rotation,
                       np.einsum("ji,jk,nkl->nil", nominal[:3, :3], t.hole_pose[:3, :3], t.rotation))


def test_real_demonstrations_give_parameters_inside_table_1_that_match_what_the_person_did(demo_dir, tmp_path):
    files = sorted(demo_dir.glob("*.mcap"))
    demos = [_signals(f) for f in files]
    params, source = estimate(demos, Parameterisation(SearchSpace.table1(), "feasible"))
    v = params.vector()
    assert np.all(v >= LOW) and np.all(v <= HIGH)
    human = HumanModel()
    np.testing.assert_allclose(params.search_stiffness, human.stiffness)      # what the person commanded
    np.testing.assert_allclose(params.insertion_stiffness[[0, 1, 2, 5]], np.array(human.stiffness)[[0, 1, 2, 5]])
    # roll / pitch: the person's torque at the robot's misalignment (their lag ~0.3 deg, tilt up to 6 deg)
    assert 0.0 < params.insertion_stiffness_roll == params.insertion_stiffness_pitch < 0.2 * human.stiffness[3]
    assert human.contact_force <= params.contact_force_threshold <= 2.5 * human.contact_force
    assert params.insertion_depth > 0.020                                       # past the 20 mm seat
    assert 0.0 < params.search_exit_depth < params.search_depth
    # gamma: the person's firmest press while feeling for the hole, well above their typical one
    # (the exact readings of gamma, zeta, lambda and eta: the constructed demonstration below)
    gaps = [d.position[a:b, 2] - d.target_position[a:b, 2] for d, (a, b) in ((d, segment(d)) for d in demos)]
    assert params.search_depth > 2 * np.median([np.median(g) for g in gaps])
    # zeta: how far the peg had dropped when the person began pushing it in (they decide at 2 mm)
    assert 0.002 <= params.search_exit_depth <= 0.0035 < params.search_depth
    # one Lissajous figure in what a 20 s episode leaves after the person's approach and push
    touch_s = np.median([segment(d)[0] / 10 for d in demos])
    push_s = np.median([(len(d.position) - 1 - segment(d)[1]) / 10 for d in demos])
    assert params.search_frequency == pytest.approx(1 / (20.0 - touch_s - push_s))
    assert 0.05 < params.search_frequency < 0.08
    assert params.yaw_frequency == pytest.approx(10 * params.search_frequency)     # n2/n1 of the box's middle
    shorter, _ = estimate(demos, Parameterisation(SearchSpace.table1(), "feasible"), episode_time_limit=10.0)
    assert shorter.search_frequency == pytest.approx(1 / (10.0 - touch_s - push_s))
    # the search covers where the holes were (seeds 10000+: within +-5 mm of the nominal pose)
    from primlafd_ros.core.learning.demo_prior import COVERAGE
    from primlafd_ros.core.robot.pose_error import Perturbation
    from primlafd_ros.core.learning.seeds import DEMONSTRATION_BASE
    offsets = np.array([Perturbation().sample(DEMONSTRATION_BASE + k)[:2] for k in range(3)])
    # one bound for both axes: the largest horizontal offset, |x| or |y|
    assert params.search_amplitude_x == params.search_amplitude_y
    assert params.search_amplitude_x == pytest.approx(COVERAGE * np.abs(offsets).max(), abs=0.6e-3)
    assert {n for n, s in source.items() if s == "demonstrations"} == set(FROM_DEMONSTRATIONS)
    # touch before entry, entry before the end, for each demonstration
    for d in demos:
        touch, entry = segment(d)
        assert 0 < touch < entry < len(d.position) - 1
    # the training's helper writes what it used
    cfg = TrainingConfig(task="round")
    again = demonstration_params(cfg, demo_dir, tmp_path)
    assert again == params and (tmp_path / "demo_params.yaml").exists()


def test_demonstrations_without_contact_or_entry_are_refused_by_name():
    n = 30
    z = np.linspace(0.02, 0.0, n)
    free = DemoSignals(np.c_[np.zeros(n), np.zeros(n), z], np.zeros((n, 3)), np.c_[np.zeros((n, 2)), z],
                       np.tile([600, 600, 600, 40, 40, 40.0], (n, 1)), np.zeros((n, 3)))
    with pytest.raises(DemonstrationError, match="demo_3.mcap: the contact force never exceeds"):
        estimate([free], Parameterisation(SearchSpace.table1()), ["demo_3.mcap"])
    flat = np.zeros((n, 3))
    touching = DemoSignals(flat, np.tile([0, 0, 5.0], (n, 1)), flat, free.stiffness, flat)     # pressing, never in
    with pytest.raises(DemonstrationError, match="never goes 1 mm below"):
        estimate([touching], Parameterisation(SearchSpace.table1()))
    # touched and went in, but the target never went down (no push to read): zeta from the middle
    z_in = np.r_[np.zeros(10), np.linspace(0, -0.003, 20)]
    pos = np.c_[np.zeros(n), np.zeros(n), z_in]
    force = np.tile([0, 0, 5.0], (n, 1))
    still = DemoSignals(pos, force, np.c_[np.zeros((n, 2)), np.full(n, -0.005)], free.stiffness, pos)
    p, src = estimate([still], Parameterisation(SearchSpace.table1()))
    assert src["search_exit_depth"] == "middle" and p.search_exit_depth == pytest.approx(p.search_depth / 2)
    with pytest.raises(DemonstrationError, match="no demonstrations"):
        estimate([], Parameterisation(SearchSpace.table1()))


def _constructed_demonstration():
    """A 10 Hz demonstration built so that every value the reading should give is known by
    construction (no helper of demo_prior is used to say what it should be):
    approach 0-9 (free), touch at tick 10 (4 N; 6 N at tick 12), feeling 10-29 with the target
    2 mm below the peg and 4 mm at tick 20 (the firmest press), the peg 1.5 mm down at tick 30
    (the entry, 1.5 mm > 1 mm), 2.5 mm down at tick 33, the person's push from tick 34 (the target
    10 mm lower in one tick), the target 30 mm below the touch height at its deepest, end at 49."""
    n = 50
    pos, target = np.zeros((n, 3)), np.zeros((n, 3))
    force = np.zeros((n, 3))
    pos[:10, 2] = np.linspace(0.02, 0.001, 10)
    target[:10, 2] = pos[:10, 2]
    force[10:30, 2] = 4.0
    force[12, 2] = 6.0
    force[15, 2] = 9.0            # after the 0.5 s touch window: not the threshold
    target[10:30, 2] = -0.002
    target[20, 2] = -0.004
    pos[30:34, 2] = [-0.0015, -0.002, -0.0025, -0.0025]
    target[30:34, 2] = -0.002
    target[34:, 2] = np.linspace(-0.012, -0.030, n - 34)
    pos[34:, 2] = np.linspace(-0.003, -0.020, n - 34)
    nominal = pos.copy()
    nominal[:, 0], nominal[:, 1] = 0.002, -0.003            # where it entered, in the nominal frame
    stiffness = np.tile([500, 500, 500, 30, 30, 30.0], (n, 1))
    stiffness[30:] = [400, 400, 300, 20, 20, 10.0]
    return DemoSignals(pos, force, target, stiffness, nominal)


def test_each_parameter_read_off_a_constructed_demonstration_is_the_value_built_into_it():
    p, src = estimate([_constructed_demonstration()], Parameterisation(SearchSpace.table1()))
    assert p.contact_force_threshold == pytest.approx(6.0)        # the largest force in ticks 10-14
    assert p.search_depth == pytest.approx(0.004)                 # gamma: the firmest press while feeling
    assert p.search_exit_depth == pytest.approx(0.0025)           # zeta: the drop at tick 33, before the push
    assert p.insertion_depth == pytest.approx(0.030)              # lambda: the target's deepest below the touch
    assert p.search_amplitude_x == p.search_amplitude_y == pytest.approx(1.75 * 0.003)   # COVERAGE x max(|x|, |y|)
    np.testing.assert_allclose(p.search_stiffness, [500, 500, 500, 30, 30, 30])
    np.testing.assert_allclose(p.insertion_stiffness, [400, 400, 300, 20, 20, 10])
    # touch at 1.0 s, entry to the end 1.9 s: one figure in the 17.1 s left of a 20 s episode
    assert p.search_frequency == pytest.approx(1 / 17.1)
    assert p.recovery_attempts == 0.0                             # the peg never rose after entry
    assert src["search_exit_depth"] == "demonstrations"
