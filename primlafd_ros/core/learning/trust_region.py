"""Trust-region Bayesian optimisation (TuRBO-1, Eriksson et al. 2019) for the 21-D parameters.

A global GP-EI in 21 dimensions with <= 80 evaluations mostly explores the box's corners and
behaves like random search (issue 6; ``test_bo.py``). TuRBO keeps the GP but proposes only inside
a hypercube *trust region* centred on the best point so far, sized in the unit cube:

* ``initial_points`` space-filling points (a Latin hypercube) first — over the whole cube, or,
  given an ``initial_centre`` (the demonstration-informed design, :mod:`.demo_prior`), that
  centre followed by a Latin hypercube over the initial trust region around it;
* then each ``ask`` fits a GP (Matern 5/2, one length scale, fitted noise; normalised objective)
  to every point told so far, centres the region on the told point of best GP mean (not of best
  observed J: two trials on random hole poses make J noisy, and the best observation is often
  a lucky one), draws ``candidates`` points uniformly in the region, each moving only some
  coordinates of the centre (each with probability min(1, ``perturbed_dims`` / d), at least
  one: BoTorch's TuRBO uses 20 / d for d in the hundreds; with 21 dimensions and ~30 noisy
  evaluations, moving ~5 at a time lets the GP tell which changes helped), and returns the one
  of highest Expected Improvement over that centre's mean;
* after each ``tell``: an observation above the GP mean at the centre (by more than 1e-3 of its
  magnitude) counts a success, else a failure (against the best *observation*, as in noise-free
  TuRBO, one lucky iteration makes every later one a failure and collapses the region on it); ``success_tolerance`` successes in a row double the side (up to
  ``length_max``), ``failure_tolerance`` failures in a row halve it, down to ``length_min``.
  TuRBO restarts a collapsed region; with ~30 noisy evaluations a collapse only re-tests one
  point (seen: 20 near-identical proposals in a row), so here the region keeps a floor of 0.1
  and shrinks only after 10 failures in a row.

The skill at the end (``recommend_over``, the default's ``selection: confident``): the told
point whose improvement over the start the GP is surest of, by ``CONFIDENCE`` = 2 posterior sd
of the noise-free difference; the start itself unless one clears that. Two trials per point on
fresh poses cannot tell a 90 % from a 60 % configuration, and the best GP mean alone named
skills below their own start (benchmarks: 339 vs 367 of 480 evaluation trials).

Deterministic for a seed: replaying the same ask/tell sequence proposes the same points (a
resumed training relies on it).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import ndtr
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

from primlafd_ros.core.params import PrimitiveParams

#: sd of the posterior improvement by which an iterate must beat the start to be named the skill
CONFIDENCE = 2.0


class TrustRegionOptimizer:
    """``ask() -> PrimitiveParams``, ``tell(params, objective)``; maximises the objective."""

    def __init__(self, coords, seed: int = 0, initial_points: int = 10, candidates: int = 2000,
                 length_init: float = 0.4, length_min: float = 0.1, length_max: float = 1.6,
                 success_tolerance: int = 3, failure_tolerance: int = 10,
                 initial_centre: PrimitiveParams | None = None, perturbed_dims: float = 5.0):
        self.coords = coords                     # a core.parameterisation.Parameterisation
        self.dim = coords.dim
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7B0]))
        self.initial_points, self.candidates = int(initial_points), int(candidates)
        self.length_init, self.length_min, self.length_max = length_init, length_min, length_max
        self.success_tolerance, self.failure_tolerance = int(success_tolerance), int(failure_tolerance)
        self.length = length_init
        self.perturbed_dims = float(perturbed_dims)
        self.successes = self.failures = 0
        self._centre_mean = None                 # GP mean at the region's centre when last asked
        self.asked = 0                           # points proposed (a re-test tells without asking)
        self.X: list[np.ndarray] = []
        self.y: list[float] = []
        self._design = self._latin_hypercube(self.initial_points)
        if initial_centre is not None and self.initial_points:
            c = np.asarray(coords.to_unit(initial_centre), dtype=float)
            lo, hi = np.clip(c - length_init / 2, 0, 1), np.clip(c + length_init / 2, 0, 1)
            self._design = np.vstack([c, lo + self._design[1:] * (hi - lo)])
        self.seed = int(seed)

    @property
    def told(self) -> int:
        return len(self.y)

    def _latin_hypercube(self, n: int) -> np.ndarray:
        if n <= 0:
            return np.empty((0, self.dim))
        cells = np.stack([self.rng.permutation(n) for _ in range(self.dim)], axis=1)
        return (cells + self.rng.random((n, self.dim))) / n

    # ------------------------------------------------------------------ ask / tell
    def ask(self) -> PrimitiveParams:
        return self.coords.from_unit(self.ask_unit())

    def ask_unit(self) -> np.ndarray:
        self.asked += 1
        if self.asked <= len(self._design):
            return self._design[self.asked - 1].copy()
        X, y = np.array(self.X), np.array(self.y)
        gp = self._fit(X, y)
        centre = X[int(np.argmax(gp.predict(X)))]     # best by the GP's mean: trials are noisy
        cand = self._candidates(centre)
        mean, std = gp.predict(cand, return_std=True)
        best = float(gp.predict(centre[None])[0])
        self._centre_mean = best
        z = (mean - best) / np.maximum(std, 1e-12)
        ei = (mean - best) * _norm_cdf(z) + std * _norm_pdf(z)
        return cand[int(np.argmax(ei))]

    def _candidates(self, centre: np.ndarray) -> np.ndarray:
        """``candidates`` points uniform in the region around ``centre``, each moving a random share
        ``perturbed_dims / dim`` of its coordinates (at least one) and keeping the centre's others."""
        lo = np.clip(centre - self.length / 2, 0.0, 1.0)
        hi = np.clip(centre + self.length / 2, 0.0, 1.0)
        cand = np.tile(centre, (self.candidates, 1))
        mask = self.rng.random((self.candidates, self.dim)) < min(1.0, self.perturbed_dims / self.dim)
        mask[np.arange(self.candidates), self.rng.integers(0, self.dim, self.candidates)] = True
        draw = lo + self.rng.random((self.candidates, self.dim)) * (hi - lo)
        cand[mask] = draw[mask]
        return cand

    def recommend(self) -> int:
        """Index of the told point with the best GP mean: the learned skill, denoised (a point
        whose two trials were lucky does not win over one the model trusts more)."""
        X, y = np.array(self.X), np.array(self.y)
        return int(np.argmax(self._fit(X, y).predict(X)))

    def recommend_over(self, reference: int = 0, confidence: float = CONFIDENCE) -> int:
        """Index of the told point whose improvement over told point ``reference`` (the
        demonstration start) the GP is surest of: the largest lower bound
        mu(x) - mu(x_ref) - ``confidence`` sd(f(x) - f(x_ref)) of the noise-free objective's
        posterior; ``reference`` itself (bound 0) unless some point's bound is positive. A
        neighbour that looks better by a lucky pair of trials does not displace the start."""
        X, y = np.array(self.X), np.array(self.y)
        gp = self._fit(X, y)
        mean = gp.predict(X)
        var, cov_ref = _latent_cov(gp, X, X[reference])
        sd = np.sqrt(np.maximum(var + var[reference] - 2.0 * cov_ref, 0.0))
        bound = mean - mean[reference] - confidence * sd
        bound[reference] = 0.0
        best = int(np.argmax(bound))
        return best if bound[best] > 0.0 else int(reference)

    def tell(self, params: PrimitiveParams, objective: float) -> None:
        if not math.isfinite(objective):
            raise ValueError(f"objective must be finite, got {objective}")
        u = np.asarray(self.coords.to_unit(params), dtype=float)
        if self.asked > len(self._design):            # the region adapts once the design is done
            best = self._centre_mean if self._centre_mean is not None else max(self.y)
            if objective > best + 1e-3 * abs(best):
                self.successes, self.failures = self.successes + 1, 0
            else:
                self.successes, self.failures = 0, self.failures + 1
            if self.successes >= self.success_tolerance:
                self.length, self.successes = min(2.0 * self.length, self.length_max), 0
            elif self.failures >= self.failure_tolerance:
                self.length, self.failures = max(self.length / 2.0, self.length_min), 0
        self.X.append(u)
        self.y.append(float(objective))

    # ------------------------------------------------------------------ the GP
    def _fit(self, X: np.ndarray, y: np.ndarray):
        # a length scale below 0.1 of the cube would let the GP interpolate the noise between
        # near-identical points (two trials each on random poses): it must average them instead
        kernel = ConstantKernel(1.0, (0.01, 100.0)) * Matern(0.5, (0.1, 10.0), nu=2.5) + \
            WhiteKernel(0.1, (1e-3, 1.0))
        gp = GaussianProcessRegressor(kernel, normalize_y=True, n_restarts_optimizer=2,
                                      random_state=self.seed + len(y))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            gp.fit(X, y)
        return gp


def _latent_cov(gp, X: np.ndarray, x_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Posterior variance of the noise-free objective at each row of X and its covariance with
    the objective at x_ref (the fitted white-noise term left out), in the objective's units."""
    signal = gp.kernel_.k1                       # ConstantKernel * Matern; k2 is the noise
    xs = np.vstack([X, x_ref[None]])
    v = solve_triangular(gp.L_, signal(gp.X_train_, xs), lower=True)
    post = signal(xs) - v.T @ v
    # back to the objective's units (normalize_y): the public predictive variance at x_ref is
    # scale * (latent + noise) in the normalised units, so the scale needs no private attribute
    full = float(gp.predict(x_ref[None], return_std=True)[1][0]) ** 2
    scale = full / (post[-1, -1] + gp.kernel_.k2.noise_level)
    return np.diag(post)[:-1] * scale, post[:-1, -1] * scale


def _norm_pdf(z: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)


def _norm_cdf(z: np.ndarray) -> np.ndarray:
    return ndtr(z)
