"""Bayesian optimisation of the primitive parameters (paper §3.3): the paper's global GP-EI.

:class:`BayesianOptimizer` — ask/tell over scikit-optimize's ``Optimizer`` (a GP, Expected
Improvement), on the unit cube of a :class:`SearchSpace`: every parameter is mapped linearly to
[0, 1] of its box, so a GP length scale (bounded to [0.01, 100]) is a fraction of each box
whatever the parameter's unit. The kernel is a Matern 5/2 with *one* length scale shared by the
21 dimensions (``kernel="isotropic"``, the default) plus a fitted noise term: with <= 40 points
the 21 length scales of skopt's default ARD kernel (``kernel="ard"``) cannot be identified, the
fit drives most of them to their bounds and EI then proposes corners of the box. On a 21-D
sphere with 30 evaluations (test_bo.py) ARD did no better than random search (best 1.23-1.60
vs random 1.04-1.30, 4 seeds) while the isotropic kernel reached 0.38-0.60. It *maximises* J:
skopt minimises, so it is told -J. The default preset's optimiser is :mod:`.trust_region`;
scikit-optimize is imported when a :class:`BayesianOptimizer` is made (~2 s of a process's start).
"""
from __future__ import annotations

import math

from primlafd_ros.core.learning.parameterisation import Parameterisation
from primlafd_ros.core.params import TABLE_1_NAMES, PrimitiveParams
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.core.learning.training_config import KERNELS


class BayesianOptimizer:
    """``ask() -> PrimitiveParams``, ``tell(params, objective)``; maximises the objective.
    ``parameterisation`` is how its unit cube maps onto the box (:mod:`.parameterisation`)."""

    KERNELS = KERNELS

    def __init__(self, space: SearchSpace, seed: int = 0, initial_points: int = 10, acq_func: str = "EI",
                 kernel: str = "isotropic", parameterisation: str = "linear", names=TABLE_1_NAMES):
        if kernel not in self.KERNELS:
            raise ValueError(f"unknown kernel {kernel!r}; use one of {', '.join(self.KERNELS)}")
        from skopt import Optimizer
        from skopt.space import Real
        self.space = space
        self.coords = Parameterisation(space, parameterisation, names)
        self._opt = Optimizer([Real(0.0, 1.0, name=n) for n in self.coords.names], base_estimator=_gp(kernel, seed),
                              acq_func=acq_func, n_initial_points=int(initial_points), random_state=int(seed))
        self.told = 0

    def ask(self) -> PrimitiveParams:
        return self.coords.from_unit(self._opt.ask())

    def tell(self, params: PrimitiveParams, objective: float) -> None:
        if not math.isfinite(objective):
            raise ValueError(f"objective must be finite, got {objective}")
        self._opt.tell(self.coords.to_unit(params), -float(objective))
        self.told += 1


def _gp(kernel: str, seed: int):
    if kernel == "ard":
        return "GP"                      # skopt's own: Matern 5/2 with one length scale per dimension
    from skopt.learning import GaussianProcessRegressor
    from skopt.learning.gaussian_process.kernels import ConstantKernel, Matern
    k = ConstantKernel(1.0, (0.01, 1000.0)) * Matern(length_scale=1.0, length_scale_bounds=(0.01, 100.0), nu=2.5)
    return GaussianProcessRegressor(kernel=k, normalize_y=True, noise="gaussian", n_restarts_optimizer=2,
                                    random_state=int(seed))
