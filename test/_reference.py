"""Independent reference computations for tests: written from the paper's equations with scipy,
sharing no code with the package, so that a test's expected value does not come from the code
under test."""
from __future__ import annotations

import numpy as np
from scipy.special import logsumexp
from scipy.stats import multivariate_normal


def _mixture_logpdf(x, weights, means, covariances):
    return logsumexp([np.log(w) + multivariate_normal(m, c).logpdf(x)
                      for w, m, c in zip(weights, means, covariances)], axis=0)


def lfd_score(model: dict, states, success: bool) -> float:
    """J of eq. 8 for a saved LfdObjective model (its ``to_dict``): log p(x_0) + sum_i log
    p(x_i | x_{i-1}) + B * success, with each conditional as the joint mixture of [x_i; x_{i-1}]
    over the mixture of x_{i-1} (the identity eq. 9 implements in closed form); with
    ``progress``: the log-likelihood over its length plus the best state's terminal density."""
    s = np.atleast_2d(np.asarray(states, dtype=float))
    w, mu, cov = (np.asarray(model[k], dtype=float) for k in ("weights", "means", "covariances"))
    d = s.shape[1]
    prev = (mu[:, d:], cov[:, d:, d:])
    total = float(np.atleast_1d(_mixture_logpdf(s[:1], w, *prev))[0])
    if len(s) > 1:
        joint = np.atleast_1d(_mixture_logpdf(np.hstack([s[1:], s[:-1]]), w, mu, cov))
        total += float(np.sum(joint - np.atleast_1d(_mixture_logpdf(s[:-1], w, *prev))))
    bonus = model["success_bonus"] if success else 0.0
    if not model.get("progress"):
        return total + bonus
    terminal = multivariate_normal(np.asarray(model["terminal_mean"]),
                                   np.asarray(model["terminal_covariance"]) + model["terminal_reg"] * np.eye(d))
    return total / len(s) + float(np.max(terminal.logpdf(s))) + bonus
