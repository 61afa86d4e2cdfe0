"""The box the optimiser searches: the Table-1 ranges, or any sub-box of them given as a file.

A file is YAML ``name: [low, high]`` for any of the parameters (Table 1's 21 and the default
preset's extension, names as in :mod:`.params`); parameters it does not list keep their range. Bounds must lie inside
Table 1 and have low <= high. A zero-width dimension (a transferred box whose skills agree, or a
value pinned by hand) is widened to ``min_width`` of its Table-1 range around its value, inside
Table 1, because scikit-optimize refuses empty dimensions.

The optimiser works on the unit cube: each parameter is mapped linearly from its box to [0, 1],
so one GP length scale means the same fraction of every dimension's box whatever its unit.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from primlafd_ros.core.params import HIGH, LOW, NAMES, SPECS, ParameterError, PrimitiveParams
from primlafd_ros.core.resources import read_yaml


@dataclass(frozen=True)
class SearchSpace:
    low: tuple
    high: tuple
    source: str = "Table 1"

    MIN_WIDTH = 0.01   # of the Table-1 range

    @classmethod
    def table1(cls) -> "SearchSpace":
        return cls(tuple(LOW), tuple(HIGH))

    @classmethod
    def from_bounds(cls, bounds: dict, source: str = "<bounds>", min_width: float = MIN_WIDTH) -> "SearchSpace":
        if not isinstance(bounds, dict):
            raise ParameterError(f"search space {source}: expected a mapping name: [low, high]")
        unknown = [n for n in bounds if n not in SPECS]
        if unknown:
            raise ParameterError(f"search space {source}: unknown parameter(s) {', '.join(map(str, unknown))}")
        lo, hi = LOW.copy(), HIGH.copy()
        for name, b in bounds.items():
            i, s = NAMES.index(name), SPECS[name]
            try:
                a, c = (float(v) for v in b)
            except (TypeError, ValueError):
                raise ParameterError(f"search space {source}: {name} must be [low, high], got {b!r}") from None
            if not (np.isfinite(a) and np.isfinite(c)):
                raise ParameterError(f"search space {source}: {name} bounds must be finite, got {b!r}")
            if a > c:
                raise ParameterError(f"search space {source}: {name} has min {a:g} > max {c:g}")
            if a < s.low or c > s.high:
                raise ParameterError(f"search space {source}: {name} [{a:g}, {c:g}] leaves its {s.range_label} range "
                                     f"[{s.low:g}, {s.high:g}] {s.unit}")
            lo[i], hi[i] = a, c
        return cls._widened(lo, hi, source, min_width)

    @classmethod
    def _widened(cls, lo, hi, source, min_width) -> "SearchSpace":
        lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
        width = min_width * (HIGH - LOW)
        for i in np.flatnonzero(hi - lo < width):
            mid = np.clip((lo[i] + hi[i]) / 2, LOW[i] + width[i] / 2, HIGH[i] - width[i] / 2)
            lo[i], hi[i] = mid - width[i] / 2, mid + width[i] / 2
        return cls(tuple(lo), tuple(hi), source)

    @classmethod
    def load(cls, path: str | Path | None) -> "SearchSpace":
        if not path:
            return cls.table1()
        return cls.from_bounds(read_yaml(path, "search space", ParameterError) or {}, str(path))

    def as_dict(self) -> dict:
        return {n: [float(a), float(b)] for n, a, b in zip(NAMES, self.low, self.high)}

    def save(self, path: str | Path) -> None:
        Path(path).write_text(yaml.safe_dump(self.as_dict(), sort_keys=False))

    # the unit cube the optimiser sees
    def to_unit(self, params: PrimitiveParams) -> list[float]:
        lo, hi = np.array(self.low), np.array(self.high)
        return np.clip((params.vector() - lo) / (hi - lo), 0.0, 1.0).tolist()

    def from_unit(self, u) -> PrimitiveParams:
        lo, hi = np.array(self.low), np.array(self.high)
        v = lo + np.clip(np.asarray(u, dtype=float), 0.0, 1.0) * (hi - lo)
        return PrimitiveParams.from_vector(np.clip(v, LOW, HIGH))
