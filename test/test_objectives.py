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
    # one state: log p(x_0) alone (the x_{i-1} block's marginal); two: with one conditional
    for n in (1, 2):
        assert m.score(traj[:n], False) == pytest.approx(lfd_score(m.to_dict(), traj[:n], False), rel=1e-9, abs=1e-7)


def test_a_trajectory_with_no_state_or_a_non_finite_one_and_a_trial_without_one_are_refused(model):
    with pytest.raises(ValueError, match="at least one finite state"):
        model.log_likelihood(np.empty((0, 4)))
    bad = _demos(n=1)[0].copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="at least one finite state"):
        model.log_likelihood(bad)
    with pytest.raises(ValueError, match="the LfD objective needs the trial's trajectory"):
        model.score_trial(True, 5.0, None)
    assert model.score_trial(True, 5.0, _demos(n=1)[0]) == model.score(_demos(n=1)[0], True)


def test_the_defaults_are_the_paper_s_and_a_model_saved_before_progress_scores_as_the_paper_s(model, tmp_path):
    """K = 25 clusters (the paper, §4), B = 100; a model file written before the progress terms
    existed (no ``progress``, ``terminal_*`` or ``mean_length`` keys) loads with progress off and
    scores J = log p(xi) + B * success, the same as the model it came from."""
    import json
    fresh = LfdObjective()
    # K and B the paper's; reg_covar 0.3 and r = 1 (mm^2 / deg^2) as docs/demonstrations.md and the module say
    assert (fresh.n_components, fresh.success_bonus, fresh.progress) == (25, 100.0, False)
    assert (fresh.reg_covar, fresh.terminal_reg) == (0.3, 1.0)
    d = model.to_dict()
    for key in ("progress", "terminal_mean", "terminal_covariance", "mean_length", "terminal_reg"):
        d.pop(key)
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = LfdObjective.load(tmp_path / "old.json")
    traj = _demos(n=1, seed=4)[0]
    assert old.progress is False
    assert old.score(traj, True) == pytest.approx(model.log_likelihood(traj) + 100.0, abs=1e-9)
    # a progress model written before terminal_reg was a key: r = 1, as it was then
    d = model.with_progress(True).to_dict()
    d.pop("terminal_reg")
    (tmp_path / "no_reg.json").write_text(json.dumps(d))
    assert LfdObjective.load(tmp_path / "no_reg.json").score(traj, False) == \
        pytest.approx(model.with_progress(True).score(traj, False), abs=1e-9)


def test_fitting_needs_as_many_transitions_as_components_and_a_single_demonstration_has_a_point_terminal():
    """n transitions fit n components (and n - 1 are refused by name); the terminal density of one
    demonstration is its final state with zero spread (plus r I); the mean length counts the
    demonstrations that have a transition (2 states or more)."""
    demos = _demos(n=3)
    exact = np.vstack([demos[0][:26]])                        # 26 states: 25 transitions
    assert LfdObjective(n_components=25).fit([exact]).weights.shape == (25,)
    with pytest.raises(ValueError, match="24 transitions cannot fit 25 components"):
        LfdObjective(n_components=25).fit([exact[:25]])
    one = LfdObjective(n_components=5).fit([demos[1]])
    np.testing.assert_array_equal(one.terminal_covariance, np.zeros((4, 4)))
    np.testing.assert_allclose(one.terminal_mean, demos[1][-1])
    two = LfdObjective(n_components=5).fit(demos[:2])             # two final states: their sample covariance
    np.testing.assert_allclose(two.terminal_covariance, np.cov(np.array([demos[0][-1], demos[1][-1]]).T))
    # a 2-state demonstration has one transition and a final state; a 1-state one neither
    mixed = [demos[0], demos[1][:30], demos[2][:2], demos[2][:1]]
    lengths = LfdObjective(n_components=5).fit(mixed)
    assert lengths.mean_length == pytest.approx((44 + 30 + 2) / 3)
    np.testing.assert_allclose(lengths.terminal_mean, np.mean([demos[0][-1], demos[1][29], demos[2][1]], axis=0))
    pairs_only = LfdObjective(n_components=3).fit([d[k:k + 2] for d in demos for k in (0, 10)])    # 6 transitions
    assert pairs_only.weights.shape == (3,) and pairs_only.mean_length == 2.0


def test_the_time_objective_is_a_fixed_rule():
    import dataclasses
    j = TimeObjective()
    assert (j.episode_limit, j.failure_penalty) == (20.0, 10.0)          # the trials' 20 s limit, + 10 s
    with pytest.raises(dataclasses.FrozenInstanceError):
        j.failure_penalty = 0.0
    assert j.score_trial(True, 7.5) == -7.5 and j.score_trial(False, 3.0, states=np.zeros((5, 4))) == -30.0
