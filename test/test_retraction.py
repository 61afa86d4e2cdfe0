"""The real cell's retraction (issue 21) on synthetic observations: it pulls along the estimated
hole axis with a bounded lead, ends ``stuck`` when the peg does not come up, and returns to the
start pose; and the pose-error model of a real cell (the error on the estimate)."""
import math

import numpy as np
import pytest

from primlafd_ros.core.robot.pose_error import EstimateError, Perturbation, check_estimate, estimate_from_error
from primlafd_ros.core.skills.primitives import Observation
from primlafd_ros.core.skills.retraction import Retraction, RetractionConfig
from primlafd_ros.core.transforms import rpy_to_matrix

HOLE = np.eye(4)
START = np.eye(4)
START[:3, 3] = [-0.04, 0.03, 0.08]


def obs(p, r=np.eye(3)):
    return Observation(position=np.asarray(p, dtype=float), rotation=r, wrench=np.zeros(6))


def test_a_peg_that_does_not_come_up_ends_stuck_and_the_pull_is_bounded():
    cfg = RetractionConfig(extract_timeout=2.0)
    r = Retraction(HOLE, START, cfg)
    tip = np.array([0.001, 0.0, -0.02])                     # 20 mm in, and it stays there
    for k in range(31):
        cmd = r.step(obs(tip), 0.1 * k)
        if r.done:
            break
        assert cmd.position[2] - tip[2] <= cfg.max_lead + 1e-12      # lead (pull = k_z * lead) bounded
        np.testing.assert_allclose(cmd.position[:2], tip[:2])        # along the axis
    assert r.done and r.termination == "stuck" and not r.succeeded
    assert [(p.name, p.reason) for p in r.records] == [("extract", "stuck")]


def test_a_free_peg_is_extracted_then_returned_to_the_start_pose():
    r = Retraction(HOLE, START)
    tip, rot = np.array([0.0, 0.0, -0.02]), rpy_to_matrix((0, 0, 0.1))
    t = 0.0
    while not r.done and t < 20:
        cmd = r.step(obs(tip, rot), t)
        tip, rot = cmd.position.copy(), cmd.rotation         # a perfect follower
        t += 0.1
    assert r.termination == "returned" and [p.reason for p in r.records] == ["extracted", "returned"]
    assert np.linalg.norm(tip - START[:3, 3]) < 1e-3


def test_the_estimate_carries_the_simulations_error_exactly_and_a_far_one_is_refused():
    nominal = np.eye(4)
    nominal[:3, 3] = [0.6, 0.0, 0.2]
    for seed in (0, 1, 2):
        delta = Perturbation().sample(seed)
        est = estimate_from_error(nominal, delta)
        true_in_sim = Perturbation.apply(type("P", (), {"matrix": lambda self: nominal})(), delta)
        # the fixture seen from the estimate == the perturbed hole seen from the nominal pose
        np.testing.assert_allclose(np.linalg.inv(est) @ nominal, np.linalg.inv(nominal) @ true_in_sim, atol=1e-12)
        np.testing.assert_allclose(check_estimate(nominal, est), delta, atol=1e-12)
    far = estimate_from_error(nominal, np.array([0, 0, 0, 0, 0, math.radians(7)]))
    with pytest.raises(EstimateError, match="in yaw"):
        check_estimate(nominal, far)


def test_the_pull_ramps_up_from_when_the_retraction_began_not_from_time_zero():
    """Begun at t = 5 s with the tip held 20 mm in: the target rises extract_speed per second from
    the tip (within the lead's bound), the same as a retraction begun at t = 0."""
    cfg = RetractionConfig(extract_timeout=10.0)
    tip = np.array([0.0, 0.0, -0.02])
    late, early = Retraction(HOLE, START, cfg), Retraction(HOLE, START, cfg)
    for k in range(6):
        a, b = late.step(obs(tip), 5.0 + 0.1 * k), early.step(obs(tip), 0.1 * k)
        np.testing.assert_allclose(a.position, b.position, atol=1e-12)
        assert a.position[2] == pytest.approx(min(tip[2] + cfg.extract_speed * 0.1 * k, tip[2] + cfg.max_lead))
