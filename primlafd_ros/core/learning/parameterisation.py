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

The optimiser's coordinates are the parameters the configuration learns (``names``): all 31
(Table 1 and the default preset's extension, :mod:`.params`) by default, the 21 of Table 1 for
the paper's primitives, whose extension stays 0, so the paper's optimiser sees the
same 21-D cube as before the extension existed.

The warp is monotone per coordinate, so ``to_unit(from_unit(u)) == u`` and, for any parameter
set inside the reachable region, ``from_unit(to_unit(p)) == p`` (tested to 1e-12).
"""
from __future__ import annotations

import numpy as np

from primlafd_ros.core.params import HIGH, LOW, NAMES, TABLE_1_NAMES, PrimitiveParams
from primlafd_ros.core.learning.search_space import SearchSpace

PARAMETERISATIONS = ("feasible", "linear")
STIFFNESS_POWER = 3.0
_STIFF = np.array([n.startswith(("search_stiffness", "insertion_stiffness")) for n in NAMES])
_GAMMA, _ZETA = NAMES.index("search_depth"), NAMES.index("search_exit_depth")


class Parameterisation:
    """``from_unit(u) -> PrimitiveParams`` and ``to_unit(params) -> u`` over a :class:`SearchSpace`."""

    def __init__(self, space: SearchSpace, kind: str = "feasible", names=NAMES):
        if kind not in PARAMETERISATIONS:
            raise ValueError(f"unknown parameterisation {kind!r}; use one of {', '.join(PARAMETERISATIONS)}")
        unknown = [n for n in names if n not in NAMES]
        if unknown or not set(TABLE_1_NAMES) <= set(names):
            raise ValueError(f"learned parameters must include Table 1 and be known, got {list(names)}")
        self.space, self.kind = space, kind
        self.names = tuple(n for n in NAMES if n in names)           # the optimiser's coordinates, in order
        self._free = np.array([n in self.names for n in NAMES])
        self.dim = int(self._free.sum())
        self.lo, self.hi = np.array(space.low, dtype=float), np.array(space.high, dtype=float)

    def from_unit(self, u) -> PrimitiveParams:
        """Parameters from the optimiser's ``dim`` coordinates (parameters not learned: 0)."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        if u.shape != (self.dim,):
            raise ValueError(f"expected {self.dim} unit coordinates, got shape {u.shape}")
        full = np.zeros(len(NAMES))
        full[self._free] = u
        if self.kind == "linear":
            v = self.space.from_unit(full).vector()
            v[~self._free] = 0.0
            return PrimitiveParams.from_vector(v)
        u = full
        w = u.copy()
        w[_STIFF] = u[_STIFF] ** STIFFNESS_POWER
        v = self.lo + w * (self.hi - self.lo)
        v[_ZETA] = self.lo[_ZETA] + u[_ZETA] * self._zeta_span(v[_GAMMA])
        v = np.clip(v, LOW, HIGH)
        v[~self._free] = 0.0
        return PrimitiveParams.from_vector(v)

    def to_unit(self, params: PrimitiveParams) -> list[float]:
        """The optimiser's ``dim`` coordinates of ``params``."""
        if self.kind == "linear":
            return np.asarray(self.space.to_unit(params))[self._free].tolist()
        v = params.vector()
        w = np.clip((v - self.lo) / (self.hi - self.lo), 0.0, 1.0)
        w[_STIFF] = w[_STIFF] ** (1.0 / STIFFNESS_POWER)
        span = self._zeta_span(v[_GAMMA])
        w[_ZETA] = 0.0 if span <= 0 else float(np.clip((v[_ZETA] - self.lo[_ZETA]) / span, 0.0, 1.0))
        return w[self._free].tolist()

    def _zeta_span(self, gamma: float) -> float:
        return max(0.0, min(self.hi[_ZETA], gamma) - self.lo[_ZETA])
