"""Objectives J of a trial (paper §3.3), to be maximised.

* :class:`TimeObjective`: minus the completion time; a failure scores minus (the episode limit
  plus a penalty), so every failure looks the same (sparse, as Johannsmeier et al. 2019).
* :class:`LfdObjective`: J(xi) = log p(xi) + B * success, with the trajectory modelled as
  Markovian (eq. 8): log p(xi) = log p(x_0) + sum_i log p(x_i | x_{i-1}). A K-component GMM with
  full, regularised covariances is fitted to the demonstrations' pairs [x_i; x_{i-1}]; the
  conditional (eq. 9) is again a GMM with means mu1 + S12 S22^-1 (x_{i-1} - mu2) and covariances
  S11 - S12 S22^-1 S21, weighted by each component's responsibility for x_{i-1} (the posterior
  weights; eq. 9's phi_j read as such, which is what makes it a conditional density). p(x_0) is the
  joint's marginal over the x_{i-1} block. Everything is evaluated in log space.

``LfdObjective(progress=True)`` (the product default; ``--preset paper`` keeps it off) adds two
terms that make getting further score higher, both still likelihoods under the demonstrations:

* length normalisation: the mean log-likelihood per state, log p(xi) / n, so a short failure (no
  contact, ~40 states) no longer outscores a longer success for having fewer terms to sum (it
  also shrinks this term's trial-to-trial noise: summed, it varied by +-400 between trials of the
  same parameters and swamped B = 100);
* a terminal-state likelihood: max_i log N(x_i; mu_T, S_T + r I), the Gaussian of the
  demonstrations' final states (the seated peg), at the trial's state closest to it — how far the
  trial got toward where every demonstration ended (r = ``terminal_reg``, 1 mm^2 / 1 deg^2).

So J = log p(xi) / n + max_i log p_T(x_i) + B * success.

States are rows of an (n, d) array in the units the caller chose (the ingestion uses mm and deg,
where a reg_covar of ~0.3 suits demonstration noise). Models persist as JSON (no pickle).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from sklearn.mixture import GaussianMixture


def logsumexp(a: np.ndarray, axis: int, keepdims: bool = False) -> np.ndarray:
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    out = np.log(np.sum(np.exp(a - m), axis=axis, keepdims=True)) + m
    return out if keepdims else np.squeeze(out, axis=axis)


@dataclass(frozen=True)
class TimeObjective:
    episode_limit: float = 20.0     # s
    failure_penalty: float = 10.0   # s on top of the limit

    def score(self, success: bool, duration_s: float) -> float:
        return -float(duration_s) if success else -(self.episode_limit + self.failure_penalty)

    def score_trial(self, success: bool, duration_s: float, states=None) -> float:
        """The training loop's common call (:mod:`.bo`): the trajectory plays no part."""
        return self.score(success, duration_s)


def _gauss_logpdf(x: np.ndarray, mean: np.ndarray, chol: np.ndarray) -> np.ndarray:
    """log N(x; mean, L L^T) for rows of x, with L the lower Cholesky factor."""
    d = mean.shape[0]
    z = np.linalg.solve(chol, (x - mean).T)            # (d, n)
    return -0.5 * (z * z).sum(axis=0) - np.log(np.diag(chol)).sum() - 0.5 * d * math.log(2 * math.pi)


class LfdObjective:
    """``fit(demonstrations)`` then ``score(states, success)``; scikit-learn style."""

    def __init__(self, n_components: int = 25, reg_covar: float = 0.3, success_bonus: float = 100.0,
                 random_state: int = 0, progress: bool = False, terminal_reg: float = 1.0):
        self.n_components, self.reg_covar = int(n_components), float(reg_covar)
        self.success_bonus, self.random_state = float(success_bonus), int(random_state)
        self.progress, self.terminal_reg = bool(progress), float(terminal_reg)
        self.weights = self.means = self.covariances = None
        self.terminal_mean = self.terminal_covariance = None
        self.mean_length = None

    # ------------------------------------------------------------------ fitting
    @staticmethod
    def pairs(states: np.ndarray) -> np.ndarray:
        """Rows [x_i; x_{i-1}] for i = 1..n-1."""
        s = np.asarray(states, dtype=float)
        return np.hstack([s[1:], s[:-1]])

    def fit(self, demonstrations: Sequence[np.ndarray]) -> "LfdObjective":
        data = np.vstack([self.pairs(d) for d in demonstrations if len(d) >= 2])
        if len(data) < self.n_components:
            raise ValueError(f"{len(data)} transitions cannot fit {self.n_components} components")
        if not np.all(np.isfinite(data)):
            raise ValueError("demonstrations contain non-finite states")
        gmm = GaussianMixture(self.n_components, covariance_type="full", reg_covar=self.reg_covar,
                              random_state=self.random_state, n_init=1, max_iter=500).fit(data)
        self._set(gmm.weights_, gmm.means_, gmm.covariances_)
        finals = np.array([np.asarray(d, dtype=float)[-1] for d in demonstrations if len(d) >= 2])
        cov = np.cov(finals.T) if len(finals) > 1 else np.zeros((finals.shape[1],) * 2)
        self._set_terminal(finals.mean(axis=0), np.atleast_2d(cov),
                           float(np.mean([len(d) for d in demonstrations if len(d) >= 2])))
        return self

    def _set_terminal(self, mean, covariance, mean_length) -> None:
        self.terminal_mean = np.asarray(mean, dtype=float)
        self.terminal_covariance = np.asarray(covariance, dtype=float)
        self.mean_length = float(mean_length)
        d = len(self.terminal_mean)
        self._chol_terminal = np.linalg.cholesky(self.terminal_covariance + self.terminal_reg * np.eye(d))

    def _set(self, weights, means, covariances) -> None:
        self.weights = np.asarray(weights, dtype=float)
        self.means = np.asarray(means, dtype=float)
        self.covariances = np.asarray(covariances, dtype=float)
        k, d2 = self.means.shape
        d = d2 // 2
        self.dim = d
        s11, s12 = self.covariances[:, :d, :d], self.covariances[:, :d, d:]
        s22 = self.covariances[:, d:, d:]
        gain = np.einsum("kij,kjl->kil", s12, np.linalg.inv(s22))          # S12 S22^-1
        self._gain = gain
        self._chol_joint = np.linalg.cholesky(self.covariances)
        self._chol_prev = np.linalg.cholesky(s22)
        self._chol_cond = np.linalg.cholesky(s11 - np.einsum("kij,klj->kil", gain, s12))
        self._log_w = np.log(self.weights)

    # ------------------------------------------------------------------ densities
    def _component_logpdf(self, x: np.ndarray, means: np.ndarray, chols: np.ndarray) -> np.ndarray:
        return np.stack([_gauss_logpdf(x, means[k], chols[k]) for k in range(len(means))], axis=1)

    def joint_logpdf(self, pairs: np.ndarray) -> np.ndarray:
        """log p([x_i; x_{i-1}]) of the joint GMM."""
        return logsumexp(self._log_w + self._component_logpdf(pairs, self.means, self._chol_joint), axis=1)

    def marginal_logpdf(self, states: np.ndarray) -> np.ndarray:
        """log p(x) of the x_{i-1} block's marginal (used for p(x_0))."""
        d = self.dim
        return logsumexp(self._log_w + self._component_logpdf(states, self.means[:, d:], self._chol_prev), axis=1)

    def conditional_logpdf(self, current: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """log p(x_i | x_{i-1}) by eq. 9, row by row."""
        d = self.dim
        cur, prev = np.atleast_2d(current), np.atleast_2d(previous)
        # responsibilities of each component for x_{i-1}
        lp = self._log_w + self._component_logpdf(prev, self.means[:, d:], self._chol_prev)
        log_resp = lp - logsumexp(lp, axis=1, keepdims=True)
        out = np.empty((len(cur), self.n_components))
        for k in range(self.n_components):
            mean = self.means[k, :d] + (prev - self.means[k, d:]) @ self._gain[k].T
            z = np.linalg.solve(self._chol_cond[k], (cur - mean).T)
            out[:, k] = (-0.5 * (z * z).sum(axis=0) - np.log(np.diag(self._chol_cond[k])).sum()
                         - 0.5 * d * math.log(2 * math.pi))
        return logsumexp(log_resp + out, axis=1)

    def log_likelihood(self, states: np.ndarray) -> float:
        """log p(xi) = log p(x_0) + sum_i log p(x_i | x_{i-1}) (eq. 8), summed, not averaged."""
        s = np.asarray(states, dtype=float)
        if len(s) == 0 or not np.all(np.isfinite(s)):
            raise ValueError("a trajectory needs at least one finite state")
        total = float(self.marginal_logpdf(s[:1])[0])
        if len(s) > 1:
            total += float(self.conditional_logpdf(s[1:], s[:-1]).sum())
        return total

    def terminal_logpdf(self, states: np.ndarray) -> np.ndarray:
        """log N(x; mu_T, S_T + r I) of each state under the demonstrations' final states."""
        if self.terminal_mean is None:
            raise ValueError("this model has no terminal-state density (fitted before it existed): refit it")
        return _gauss_logpdf(np.atleast_2d(np.asarray(states, dtype=float)), self.terminal_mean, self._chol_terminal)

    def score(self, states: np.ndarray, success: bool) -> float:
        """J = log p(xi) + B * success (the paper's); with ``progress``, J = log p(xi) / n
        + max_i log p_T(x_i) + B * success."""
        bonus = self.success_bonus if success else 0.0
        if not self.progress:
            return self.log_likelihood(states) + bonus
        s = np.asarray(states, dtype=float)
        return self.log_likelihood(s) / len(s) + float(self.terminal_logpdf(s).max()) + bonus

    def score_trial(self, success: bool, duration_s: float, states) -> float:
        """The training loop's common call (:mod:`.bo`): J of the trial's 10 Hz states."""
        if states is None:
            raise ValueError("the LfD objective needs the trial's trajectory")
        return self.score(states, success)

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict:
        return {"kind": "LfdObjective", "n_components": self.n_components, "reg_covar": self.reg_covar,
                "success_bonus": self.success_bonus, "random_state": self.random_state,
                "progress": self.progress, "terminal_reg": self.terminal_reg,
                "weights": self.weights.tolist(), "means": self.means.tolist(),
                "covariances": self.covariances.tolist(),
                "terminal_mean": None if self.terminal_mean is None else self.terminal_mean.tolist(),
                "terminal_covariance": None if self.terminal_covariance is None else self.terminal_covariance.tolist(),
                "mean_length": self.mean_length}

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict()))

    @classmethod
    def load(cls, path: str | Path) -> "LfdObjective":
        try:
            d = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"cannot read objective model {path}: {exc}") from None
        if d.get("kind") != "LfdObjective":
            raise ValueError(f"{path} is not an LfdObjective model")
        obj = cls(d["n_components"], d["reg_covar"], d["success_bonus"], d["random_state"],
                  d.get("progress", False), d.get("terminal_reg", 1.0))
        obj._set(d["weights"], d["means"], d["covariances"])
        if d.get("terminal_mean") is not None:
            obj._set_terminal(d["terminal_mean"], d["terminal_covariance"], d["mean_length"])
        elif obj.progress:
            raise ValueError(f"{path}: progress is on but the model has no terminal-state density")
        return obj

    def with_progress(self, progress: bool) -> "LfdObjective":
        """The same fitted model, scoring with or without the progress terms."""
        obj = LfdObjective.__new__(LfdObjective)
        obj.__dict__.update(self.__dict__)
        obj.progress = bool(progress)
        return obj
