"""The trust-region optimiser (core/learning/trust_region.py) against its stated rules: the
initial design around the demonstration start, proposals inside the region and moving the stated
share of coordinates, the success / failure counting and the region's bounds, the GP it fits,
and the confident selection's bound computed independently of its helper."""
from __future__ import annotations

import math

import numpy as np
import pytest

from primlafd_ros.core.learning.parameterisation import Parameterisation
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.core.learning.trust_region import CONFIDENCE, TrustRegionOptimizer, _latent_cov


@pytest.fixture(scope="module")
def coords():
    return Parameterisation(SearchSpace.table1(), "linear")


def _tell_design(opt, coords, f):
    while opt.asked < len(opt._design):
        u = opt.ask_unit()
        opt.tell(coords.from_unit(u), f(u))


def test_the_design_around_a_start_is_the_start_then_a_latin_hypercube_inside_the_initial_region(coords):
    start = coords.from_unit(np.r_[np.full(coords.dim - 2, 0.5), 0.02, 0.97])     # two coordinates near the faces
    c = np.asarray(coords.to_unit(start))
    n, length = 9, 0.4
    opt = TrustRegionOptimizer(coords, seed=4, initial_points=n, length_init=length, initial_centre=start)
    assert len(opt._design) == n
    asked = [opt.ask_unit() for _ in range(n)]
    assert opt.asked == n
    np.testing.assert_allclose(asked[0], c, atol=1e-12)                              # the start first
    lo, hi = np.clip(c - length / 2, 0, 1), np.clip(c + length / 2, 0, 1)
    rest = np.array(asked[1:])
    assert np.all(rest >= lo - 1e-12) and np.all(rest <= hi + 1e-12)                # the region, clipped to the cube
    assert np.all(rest[:, -2] <= 0.22 + 1e-12) and np.all(rest[:, -1] >= 0.77 - 1e-12)
    strata = np.floor((rest - lo) / (hi - lo) * n).astype(int)                      # n - 1 rows of an n-row hypercube
    for axis in range(coords.dim):
        assert len(set(strata[:, axis])) == n - 1, axis
    asked[1][0] = -1.0                                                                # a copy: the design is not changed
    assert opt._design[1][0] >= 0.0
    # without a start: over the whole cube
    free = TrustRegionOptimizer(coords, seed=4, initial_points=n)
    cube = np.array([free.ask_unit() for _ in range(n)])
    assert cube.min() < 0.25 and cube.max() > 0.75


@pytest.mark.parametrize("perturbed, moved, length", [(1.0, (1, 10), 0.3), (31.0, (31, 31), 1.0)])
def test_proposals_stay_in_the_region_around_the_best_mean_and_move_the_stated_share_of_coordinates(
        coords, perturbed, moved, length):
    """Each coordinate moves with probability min(1, perturbed_dims / d), at least one, uniformly
    inside the region (side ``length`` about the centre, clipped to the cube)."""
    assert coords.dim == 31
    rng = np.random.default_rng(1)
    optimum = rng.uniform(0.3, 0.7, coords.dim)
    f = lambda u: -float(np.sum((u - optimum) ** 2))           # noqa: E731
    opt = TrustRegionOptimizer(coords, seed=2, initial_points=6, length_init=length, perturbed_dims=perturbed,
                               candidates=300)
    _tell_design(opt, coords, f)
    for _ in range(4):
        X = np.array(opt.X)
        gp = opt._fit(X, np.array(opt.y))
        centre = X[int(np.argmax(gp.predict(X)))]
        u = opt.ask_unit()
        assert np.all(np.abs(u - centre) <= opt.length / 2 + 1e-12) and np.all((u >= 0) & (u <= 1))
        n_moved = int(np.sum(u != centre))
        assert moved[0] <= n_moved <= moved[1], n_moved
        if n_moved == coords.dim:                    # 31 uniform draws: some go past a third of the side
            assert np.max(np.abs(u - centre)) > opt.length / 3
        opt.tell(coords.from_unit(u), f(u))


def test_a_success_is_above_the_centre_mean_by_more_than_a_thousandth_and_the_region_keeps_its_bounds(coords):
    opt = TrustRegionOptimizer(coords, seed=0, initial_points=3, length_init=0.4, length_min=0.1, length_max=1.6,
                               success_tolerance=2, failure_tolerance=2)
    _tell_design(opt, coords, lambda u: float(-np.sum(u ** 2)))
    assert opt.length == 0.4 and opt.successes == opt.failures == 0

    def tell_relative(delta):
        u = opt.ask_unit()
        best = opt._centre_mean
        opt.tell(coords.from_unit(u), best + delta * abs(best))

    tell_relative(1e-3)                           # at the bar: not a success
    assert (opt.successes, opt.failures, opt.length) == (0, 1, 0.4)
    tell_relative(2e-3)                           # above it: a success, and the failures start again
    assert (opt.successes, opt.failures) == (1, 0)
    tell_relative(0.5)                            # two in a row: doubled, the count starts again
    assert (opt.successes, opt.length) == (0, pytest.approx(0.8))
    tell_relative(0.5)
    tell_relative(-0.5)                           # a failure between resets the run of successes
    assert (opt.successes, opt.failures, opt.length) == (0, 1, pytest.approx(0.8))
    tell_relative(0.5)
    tell_relative(0.5)
    assert (opt.successes, opt.failures, opt.length) == (0, 0, pytest.approx(1.6))
    tell_relative(0.5)
    tell_relative(0.5)
    assert opt.length == pytest.approx(1.6), "never above length_max"
    for expected in (0.8, 0.4, 0.2, 0.1, 0.1):     # two failures in a row halve it, down to length_min
        tell_relative(-0.5)
        assert opt.failures == 1
        tell_relative(-0.5)
        assert opt.length == pytest.approx(expected) and opt.failures == 0


def test_a_non_finite_objective_is_refused_by_name_and_not_kept(coords):
    opt = TrustRegionOptimizer(coords, seed=0, initial_points=2)
    p = opt.ask()
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match=f"objective must be finite, got {bad}"):
            opt.tell(p, bad)
    assert opt.told == 0 and opt.X == []


def test_the_gp_is_the_documented_matern_5_2_with_fitted_noise_and_a_length_scale_floor(coords):
    """Matern 5/2, one length scale in [0.1, 10] (below 0.1 it would interpolate the noise between
    near-identical points), a white-noise term in [1e-3, 1], a signal variance in [0.01, 100], on
    the normalised objective: on noisy repeats of a few points the fitted length stays >= 0.1."""
    rng = np.random.default_rng(3)
    opt = TrustRegionOptimizer(coords, seed=0, initial_points=0)
    base = rng.uniform(0.2, 0.8, (5, coords.dim))
    X = np.vstack([base + rng.normal(0, 1e-3, base.shape) for _ in range(4)])
    y = np.tile(rng.normal(size=5), 4) + rng.normal(0, 1.0, 20)
    gp = opt._fit(X, y)
    signal, noise = gp.kernel_.k1, gp.kernel_.k2
    matern = signal.k2
    assert matern.nu == 2.5 and np.ndim(matern.length_scale) == 0
    assert tuple(np.ravel(matern.length_scale_bounds)) == (0.1, 10.0) and matern.length_scale >= 0.1
    assert tuple(np.ravel(noise.noise_level_bounds)) == (1e-3, 1.0) and 1e-3 <= noise.noise_level <= 1.0
    assert tuple(np.ravel(signal.k1.constant_value_bounds)) == (0.01, 100.0)
    assert gp.normalize_y and gp.n_restarts_optimizer == 2
    assert opt._fit(X, y).kernel_ == gp.kernel_, "deterministic for a seed and a history"


def _latent_reference(gp, X, x_ref):
    """The noise-free objective's posterior (co)variance, by the textbook formula with numpy:
    k(x, x') - k(x, X) (K + s^2 I)^-1 k(X, x'), in the objective's units (normalize_y's std^2)."""
    signal = gp.kernel_.k1
    xs = np.vstack([X, x_ref[None]])
    K = gp.kernel_(gp.X_train_)                       # signal + white noise on the diagonal
    ks = signal(gp.X_train_, xs)
    post = signal(xs) - ks.T @ np.linalg.solve(K, ks)
    scale = float(np.squeeze(gp._y_train_std)) ** 2
    return np.diag(post)[:-1] * scale, post[:-1, -1] * scale


def test_the_confident_selection_s_bound_is_mean_gain_minus_confidence_posterior_sds(coords):
    rng = np.random.default_rng(7)
    opt = TrustRegionOptimizer(coords, seed=1, initial_points=0)
    X = rng.uniform(0, 1, (16, coords.dim))
    y = -np.sum((X - 0.5) ** 2, axis=1) + rng.normal(0, 0.05, 16)
    for u, v in zip(X, y):
        opt.tell(coords.from_unit(u), float(v))
    Xo = np.array(opt.X)
    gp = opt._fit(Xo, np.array(opt.y))
    ref = int(np.argmin(y))
    var, cov = _latent_cov(gp, Xo, Xo[ref])
    want_var, want_cov = _latent_reference(gp, Xo, Xo[ref])
    np.testing.assert_allclose(var, want_var, rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(cov, want_cov, rtol=1e-6, atol=1e-10)
    mean = gp.predict(Xo)
    sd = np.sqrt(np.maximum(want_var + want_var[ref] - 2 * want_cov, 0.0))
    for confidence in (0.0, 1.0, CONFIDENCE, 1e3):
        bound = mean - mean[ref] - confidence * sd
        bound[ref] = 0.0
        want = int(np.argmax(bound)) if bound.max() > 0 else ref
        assert opt.recommend_over(ref, confidence) == want, confidence
    assert opt.recommend_over(ref, 1e3) == ref, "nothing clears a bar that high: the start"
    # a bar that leaves the best bound just below 0 (-0.5, in the objective's units): still the start
    def best_bound(c):
        b = mean - mean[ref] - c * sd
        b[ref] = -np.inf
        return b.max()
    lo, hi = 0.0, 1e3
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if best_bound(mid) > -0.5 else (lo, mid)
    assert best_bound(hi) == pytest.approx(-0.5, abs=1e-6) and opt.recommend_over(ref, hi) == ref
    # where the best bound crosses 0: just below, that point; just above, the start
    lo, hi = 0.0, 1e3
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if best_bound(mid) > 0 else (lo, mid)
    winner = int(np.argmax(np.where(np.arange(len(mean)) == ref, -np.inf, mean - mean[ref] - lo * sd)))
    assert opt.recommend_over(ref, lo * (1 - 1e-6)) == winner != ref
    assert opt.recommend_over(ref, hi * (1 + 1e-6)) == ref
    assert opt.recommend_over(confidence=1e3) == 0, "the reference is the first told point by default"
    assert opt.recommend_over(ref, 0.0) == int(np.argmax(mean)), "no bar: the best mean"
    assert CONFIDENCE == 2.0


def test_the_defaults_are_the_documented_ones_and_the_normal_density_is_the_standard_one():
    """The module's docstring: a region of 0.4 of the cube, doubled after 3 successes up to 1.6,
    halved after 10 failures down to a floor of 0.1, ~5 coordinates moved, 2 sd of confidence."""
    from scipy.stats import norm
    from primlafd_ros.core.learning.trust_region import _norm_cdf, _norm_pdf
    opt = TrustRegionOptimizer(Parameterisation(SearchSpace.table1(), "linear"))
    assert (opt.length_init, opt.length_min, opt.length_max) == (0.4, 0.1, 1.6)
    assert (opt.success_tolerance, opt.failure_tolerance, opt.perturbed_dims) == (3, 10, 5.0)
    assert (opt.initial_points, opt.candidates, CONFIDENCE) == (10, 2000, 2.0)
    z = np.linspace(-6, 6, 121)
    np.testing.assert_allclose(_norm_pdf(z), norm.pdf(z), rtol=1e-12)
    np.testing.assert_allclose(_norm_cdf(z), norm.cdf(z), rtol=1e-12)


def test_a_proposal_is_the_candidate_of_highest_expected_improvement_over_the_centre_s_mean(coords):
    """EI(x) = (mu - mu_c) Phi(z) + sd phi(z), z = (mu - mu_c) / sd (computed here with scipy), over
    the candidates the optimiser's own random stream draws (a copy of it draws the same ones)."""
    import copy
    from scipy.stats import norm
    rng = np.random.default_rng(11)
    optimum = rng.uniform(0.3, 0.7, coords.dim)
    f = lambda u: -float(np.sum((u - optimum) ** 2)) + 0.01 * float(rng.normal())     # noqa: E731
    opt = TrustRegionOptimizer(coords, seed=5, initial_points=8, candidates=400)
    _tell_design(opt, coords, f)
    for _ in range(3):
        X, y = np.array(opt.X), np.array(opt.y)
        gp = opt._fit(X, y)
        centre = X[int(np.argmax(gp.predict(X)))]
        cand = copy.deepcopy(opt)._candidates(centre)
        mean, sd = gp.predict(cand, return_std=True)
        mu_c = float(gp.predict(centre[None])[0])
        z = (mean - mu_c) / sd
        ei = (mean - mu_c) * norm.cdf(z) + sd * norm.pdf(z)
        u = opt.ask_unit()
        np.testing.assert_allclose(u, cand[int(np.argmax(ei))], atol=1e-12)
        assert opt._centre_mean == pytest.approx(mu_c)
        opt.tell(coords.from_unit(u), f(u))


def test_a_design_of_one_point_and_of_none(coords):
    one = TrustRegionOptimizer(coords, seed=0, initial_points=1)
    assert len(one._design) == 1 and np.all((one._design >= 0) & (one._design <= 1))
    assert len(TrustRegionOptimizer(coords, seed=0, initial_points=0)._design) == 0
    opt = TrustRegionOptimizer(coords, seed=0, initial_points=0)
    for k in range(4):
        opt.tell(coords.from_unit(np.full(coords.dim, 0.2 * (k + 1))), float(k))
    assert opt.recommend_over() == opt.recommend_over(0), "the reference is the first told point by default"
