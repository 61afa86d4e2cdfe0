"""How the optimiser's unit cube maps onto the search box (the same Table-1 space, other coordinates).

* ``linear`` (the paper's, ``--preset paper``): every parameter linearly from [0, 1] to its box.
* ``feasible`` (the default): the same box, coordinates that put the optimiser's volume where
  insertions can succeed, each mapping back to exact Table-1 values:

  - **stiffnesses** are scale parameters: k = low + (high - low) u^p with p = ``STIFFNESS_POWER``
    (3), so the soft end of [0, 40] N m/rad gets as much of the cube as the stiff end (a 6 deg
    tilt jams unless roll/pitch compliance is high: <= 1 N m/rad is u <= 0.29 instead of 2.5 % of
    the linear axis).
  - **search exit depth** zeta as a fraction of the search depth gamma: zeta = u gamma in the
    Table-1 box; in a sub-box [zeta_lo, zeta_hi] (a transferred space), zeta = zeta_lo + u
    (min(zeta_hi, gamma) - zeta_lo), which is zeta_lo where gamma <= zeta_lo. The search target lies gamma below the contact, so the peg can never drop
    further than gamma: a zeta >= gamma never ends the search (half of the linear box is this
    dead region). Only zeta < gamma is reachable, which is all of the feasible part of Table 1.

The warp is monotone per coordinate, so ``to_unit(from_unit(u)) == u`` and, for any parameter
set inside the reachable region, ``from_unit(to_unit(p)) == p`` (tested to 1e-12).
"""
from __future__ import annotations

import numpy as np

from .params import HIGH, LOW, NAMES, PrimitiveParams
from .search_space import SearchSpace

PARAMETERISATIONS = ("feasible", "linear")
STIFFNESS_POWER = 3.0
_STIFF = np.array([n.startswith(("search_stiffness", "insertion_stiffness")) for n in NAMES])
_GAMMA, _ZETA = NAMES.index("search_depth"), NAMES.index("search_exit_depth")


class Parameterisation:
    """``from_unit(u) -> PrimitiveParams`` and ``to_unit(params) -> u`` over a :class:`SearchSpace`."""

    def __init__(self, space: SearchSpace, kind: str = "feasible"):
        if kind not in PARAMETERISATIONS:
            raise ValueError(f"unknown parameterisation {kind!r}; use one of {', '.join(PARAMETERISATIONS)}")
        self.space, self.kind = space, kind
        self.lo, self.hi = np.array(space.low, dtype=float), np.array(space.high, dtype=float)

    def from_unit(self, u) -> PrimitiveParams:
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        if self.kind == "linear":
            return self.space.from_unit(u)
        w = u.copy()
        w[_STIFF] = u[_STIFF] ** STIFFNESS_POWER
        v = self.lo + w * (self.hi - self.lo)
        v[_ZETA] = self.lo[_ZETA] + u[_ZETA] * self._zeta_span(v[_GAMMA])
        return PrimitiveParams.from_vector(np.clip(v, LOW, HIGH))

    def to_unit(self, params: PrimitiveParams) -> list[float]:
        if self.kind == "linear":
            return self.space.to_unit(params)
        v = params.vector()
        w = np.clip((v - self.lo) / (self.hi - self.lo), 0.0, 1.0)
        w[_STIFF] = w[_STIFF] ** (1.0 / STIFFNESS_POWER)
        span = self._zeta_span(v[_GAMMA])
        w[_ZETA] = 0.0 if span <= 0 else float(np.clip((v[_ZETA] - self.lo[_ZETA]) / span, 0.0, 1.0))
        return w.tolist()

    def _zeta_span(self, gamma: float) -> float:
        return max(0.0, min(self.hi[_ZETA], gamma) - self.lo[_ZETA])
