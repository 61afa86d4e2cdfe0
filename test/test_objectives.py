"""The objectives of §3.3: the GMM trajectory likelihood (eq. 8-9) and the time objective."""
from __future__ import annotations

import numpy as np
import pytest

from primlafd_ros.core.learning.objectives import LfdObjective, TimeObjective


def _demos(n=10, steps=44, seed=0):
    """Demonstration-like trajectories in (x, y, z, yaw) mm / deg: approach, search, insert."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        t = np.linspace(0, 1, steps)
        start = rng.normal([0, 0, 15, 0], [3, 3, 1, 2])
        z = np.where(t < 0.5, 15 - 30 * t, -20 * (t - 0.5) * 2)
        xy = start[:2][None] * (1 - t[:, None]) + rng.normal(0, 0.3, (steps, 2))
        yaw = start[3] * (1 - t) + rng.normal(0, 0.3, steps)
        out.append(np.c_[xy, z + rng.normal(0, 0.2, steps), yaw])
    return out


@pytest.fixture(scope="module")
def model():
    return LfdObjective(n_components=25, reg_covar=0.3).fit(_demos())


def test_conditional_equals_joint_minus_marginal(model):
    rng = np.random.default_rng(1)
    cur, prev = rng.normal(0, 5, (200, 4)), rng.normal(0, 5, (200, 4))
    cond = model.conditional_logpdf(cur, prev)
    ref = model.joint_logpdf(np.hstack([cur, prev])) - model.marginal_logpdf(prev)
    np.testing.assert_allclose(cond, ref, rtol=0, atol=1e-8)


def test_finite_far_from_every_component(model):
    far = np.full((3, 4), 1e4)
    assert np.all(np.isfinite(model.conditional_logpdf(far, far * -1)))
    assert np.isfinite(model.log_likelihood(np.vstack([far, -far])))


def test_held_out_demonstrations_score_above_a_trajectory_that_stays_away(model):
    held_out = _demos(n=3, seed=7)
    hover = np.tile([12.0, -9.0, 2.0, 5.0], (44, 1)) + np.random.default_rng(3).normal(0, 0.2, (44, 4))
    assert min(model.score(d, False) for d in held_out) > model.score(hover, False)
    assert model.score(held_out[0], True) - model.score(held_out[0], False) == model.success_bonus


def test_saved_model_scores_the_same(model, tmp_path):
    model.save(tmp_path / "m.json")
    again = LfdObjective.load(tmp_path / "m.json")
    traj = _demos(n=1, seed=9)[0]
    assert again.score(traj, True) == pytest.approx(model.score(traj, True), abs=1e-9)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="not an LfdObjective"):
        LfdObjective.load(tmp_path / "bad.json")


def test_time_objective_is_sparse():
    j = TimeObjective(episode_limit=20.0, failure_penalty=10.0)
    assert j.score(True, 6.0) > j.score(True, 9.0)
    assert j.score(False, 3.0) == j.score(False, 20.0) == -30.0


@pytest.mark.parametrize("progress", [False, True])
def test_score_is_eq_8_computed_independently_with_scipy(model, progress):
    from _reference import lfd_score
    m = model.with_progress(progress)
    for seed in (9, 11):
        traj = _demos(n=1, seed=seed)[0]
        for success in (False, True):
            assert m.score(traj, success) == pytest.approx(lfd_score(m.to_dict(), traj, success), rel=1e-9, abs=1e-7)
    # one state: log p(x_0) alone (the x_{i-1} block's marginal)
    assert m.score(traj[:1], False) == pytest.approx(lfd_score(m.to_dict(), traj[:1], False), rel=1e-9, abs=1e-7)


def test_the_defaults_are_the_paper_s_and_a_model_saved_before_progress_scores_as_the_paper_s(model, tmp_path):
    """K = 25 clusters (the paper, §4), B = 100; a model file written before the progress terms
    existed (no ``progress``, ``terminal_*`` or ``mean_length`` keys) loads with progress off and
    scores J = log p(xi) + B * success, the same as the model it came from."""
    import json
    fresh = LfdObjective()
    assert (fresh.n_components, fresh.success_bonus, fresh.progress) == (25, 100.0, False)
    d = model.to_dict()
    for key in ("progress", "terminal_mean", "terminal_covariance", "mean_length", "terminal_reg"):
        d.pop(key)
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = LfdObjective.load(tmp_path / "old.json")
    traj = _demos(n=1, seed=4)[0]
    assert old.progress is False
    assert old.score(traj, True) == pytest.approx(model.log_likelihood(traj) + 100.0, abs=1e-9)
