"""The 21 learnable primitive parameters of the paper's Table 1, by name, with units and ranges.

| symbol       | name                          | unit   | range            | primitive        |
|--------------|-------------------------------|--------|------------------|------------------|
| delta        | contact_displacement          | m      | [0, 0.1]         | move until contact (eq. 5) |
| eta          | contact_force_threshold       | N      | [1, 10]          | move until contact |
| A            | search_amplitude_x            | m      | [0, 0.02]        | search (eq. 6)   |
| B            | search_amplitude_y            | m      | [0, 0.02]        | search           |
| n1/T         | search_frequency              | 1/s    | [0, 0.2]         | search           |
| n2/T         | yaw_frequency                 | 1/s    | [0, 2.0]         | search           |
| gamma        | search_depth                  | m      | [0, 0.02]        | search           |
| zeta         | search_exit_depth             | m      | [0, 0.02]        | search           |
| k_search     | search_stiffness_{x..yaw}     | N/m, N m/rad | [0, 600] x3, [0, 40] x3 | search |
| lambda       | insertion_depth               | m      | [0, 0.05]        | insertion (eq. 7) |
| k_insertion  | insertion_stiffness_{x..yaw}  | N/m, N m/rad | [0, 600] x3, [0, 40] x3 | insertion |

The default preset's extension (beside Table 1; :data:`EXTENSION`): four parameters of the
search that feels for the opening (:class:`~.primitives.GuidedSearch`) and of the insertion that
lets the contact torque align the peg (:class:`~.primitives.AligningInsertion`). Each is 0 when
not given; ``search_dwell_time`` = 0 is eq. 6 (the other two search parameters then do nothing)
and ``alignment_gain`` = 0 is eq. 7: with the extension at 0 the primitives are eq. 4-7 exactly
(the ``paper`` preset never moves them).

| symbol       | name                          | unit   | range            | primitive        |
|--------------|-------------------------------|--------|------------------|------------------|
| d_lead       | search_lead_depth             | m      | [0, 0.001]       | guided search: the edge that touched first leads, this much lower than the tip |
| d_dip        | search_dip_depth              | m      | [0, 0.0008]      | guided search: the tip this far below the felt plate engages |
| t_dwell      | search_dwell_time             | s      | [0, 4]           | guided search: longest engagement (0: eq. 6, no guided search) |
| g_align      | alignment_gain                | 1      | [0, 1]           | guided search (engaged) and insertion: yaw follows the torque at this rate |

and the recovery's four (:data:`RECOVERY`) and two speeds (:data:`SPEEDS`, 0 = the preset's):

| symbol       | name                          | unit   | range            | primitive        |
|--------------|-------------------------------|--------|------------------|------------------|
| v_contact    | contact_speed                 | m/s    | [0, 0.08]        | move until contact: eq. 5's interpolation speed |
| v_insertion  | insertion_speed               | m/s    | [0, 0.04]        | insertion: eq. 7's interpolation speed |
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np
import yaml

from primlafd_ros.core.resources import config_path
from primlafd_ros.core.resources import read_yaml

AXES = ("x", "y", "z", "roll", "pitch", "yaw")


class ParameterError(ValueError):
    """A parameter set that is incomplete, unknown, non-finite or outside its range."""


@dataclass(frozen=True)
class ParameterSpec:
    name: str
    symbol: str
    unit: str
    low: float
    high: float
    description: str
    table_1: bool = True          # False: the default preset's extension (beside Table 1)

    @property
    def range_label(self) -> str:
        """How its range is named in messages: the paper's Table 1, or the extension's declared one."""
        return "Table-1" if self.table_1 else "declared"


def _stiffness(prefix: str, symbol: str, what: str) -> list[ParameterSpec]:
    return [ParameterSpec(f"{prefix}_{a}", f"{symbol}_{a}", "N/m" if i < 3 else "N m/rad",
                          0.0, 600.0 if i < 3 else 40.0, f"{what} stiffness along {a}")
            for i, a in enumerate(AXES)]


#: Table 1, in the order of the paper's columns (this is also the vector order)
TABLE_1: tuple[ParameterSpec, ...] = tuple([
    ParameterSpec("contact_displacement", "delta", "m", 0.0, 0.1, "how far to move down looking for the plate"),
    ParameterSpec("contact_force_threshold", "eta", "N", 1.0, 10.0, "contact force that ends the approach"),
    ParameterSpec("search_amplitude_x", "A", "m", 0.0, 0.02, "Lissajous amplitude along x"),
    ParameterSpec("search_amplitude_y", "B", "m", 0.0, 0.02, "Lissajous amplitude along y"),
    ParameterSpec("search_frequency", "n1/T", "1/s", 0.0, 0.2, "Lissajous base frequency"),
    ParameterSpec("yaw_frequency", "n2/T", "1/s", 0.0, 2.0, "yaw oscillation frequency"),
    ParameterSpec("search_depth", "gamma", "m", 0.0, 0.02, "how far below the contact the search target lies"),
    ParameterSpec("search_exit_depth", "zeta", "m", 0.0, 0.02, "z drop that ends the search"),
    *_stiffness("search_stiffness", "k_search", "search"),
    ParameterSpec("insertion_depth", "lambda", "m", 0.0, 0.05, "how far the insertion target goes down"),
    *_stiffness("insertion_stiffness", "k_insertion", "insertion"),
])
#: the default preset's extension of Table 1 (see the module docstring); 0 = off = the paper's primitives
EXTENSION: tuple[ParameterSpec, ...] = (
    ParameterSpec("search_lead_depth", "d_lead", "m", 0.0, 0.001,
                  "the guided search tilts the peg so that the edge that touched the plate first is this much "
                  "lower than the tip (0: level, as eq. 6)", table_1=False),
    ParameterSpec("search_dip_depth", "d_dip", "m", 0.0, 0.0008,
                  "the tip this far below the plate felt so far stops the sweep there (guided search)", table_1=False),
    ParameterSpec("search_dwell_time", "t_dwell", "s", 0.0, 4.0,
                  "longest the guided search stays where it felt a dip (0: it never stops; eq. 6 alone)", table_1=False),
    ParameterSpec("alignment_gain", "g_align", "1", 0.0, 1.0,
                  "fraction of the contact torque's yaw deflection the yaw target follows per tick "
                  "(0: a fixed yaw, as eq. 6-7)", table_1=False),
)
#: the default preset's insertion that does not give up (:mod:`.recovery`, issue 33); part of the
#: extension, 0 = off (``stall_time`` 0: the insertion waits for the time limit, as before)
RECOVERY: tuple[ParameterSpec, ...] = (
    ParameterSpec("recovery_attempts", "n_retry", "1", 0.0, 2.0,
                  "how many times a stalled insertion backs off and retries in place before the search goes on "
                  "(rounded to a whole number)", table_1=False),
    ParameterSpec("stall_time", "t_stall", "s", 0.0, 2.0,
                  "the insertion has stalled when its tip gains less than 0.15 mm of depth in this long under the full "
                  "press (0: never, and no recovery: eq. 7)", table_1=False),
    ParameterSpec("recovery_lift", "h_lift", "m", 0.0, 0.008,
                  "how far above the stall a retry backs off before it inserts again", table_1=False),
    ParameterSpec("recovery_yaw", "psi", "rad", 0.0, 0.07,
                  "the retries' yaw dither step: +psi, -psi, +2 psi, ... about the stalled yaw", table_1=False),
)
#: the default preset's learnable speeds of eq. 5 and 7's interpolation u(.,.) (issue 45: the
#: cycle time is the objective's second term); part of the extension, 0 = the preset's fixed
#: speed (:meth:`.skills.primitives.PolicyConfig.speed`). Each range's middle is the default
#: preset's speed, so the demonstration start (which takes the middle: the person's hand speed
#: says nothing of what the arm's controller can hold) runs at it
SPEEDS: tuple[ParameterSpec, ...] = (
    ParameterSpec("contact_speed", "v_contact", "m/s", 0.0, 0.08,
                  "how fast the move until contact goes down (eq. 5's interpolation; 0: the preset's, "
                  "0.04 m/s in the default)", table_1=False),
    ParameterSpec("insertion_speed", "v_insertion", "m/s", 0.0, 0.04,
                  "how fast the insertion's target goes down (eq. 7's interpolation; 0: the preset's, "
                  "0.02 m/s)", table_1=False),
)
EXTENSION = EXTENSION + RECOVERY + SPEEDS
ALL_SPECS: tuple[ParameterSpec, ...] = TABLE_1 + EXTENSION
SPECS: dict[str, ParameterSpec] = {s.name: s for s in ALL_SPECS}
NAMES: tuple[str, ...] = tuple(SPECS)                        # Table 1, then the extension (the vector order)
TABLE_1_NAMES: tuple[str, ...] = tuple(s.name for s in TABLE_1)
EXTENSION_NAMES: tuple[str, ...] = tuple(s.name for s in EXTENSION)
RECOVERY_NAMES: tuple[str, ...] = tuple(s.name for s in RECOVERY)
#: the vector of a set written before the recovery parameters existed (issue 20's 25: recovery 0)
GUIDED_ONLY_LEN = len(NAMES) - len(RECOVERY) - len(SPEEDS)
#: and before the speeds (29: the speeds 0, the preset's)
BEFORE_SPEEDS_LEN = len(NAMES) - len(SPEEDS)
assert all(s.table_1 for s in TABLE_1) and not any(s.table_1 for s in EXTENSION)
LOW = np.array([s.low for s in ALL_SPECS])
HIGH = np.array([s.high for s in ALL_SPECS])
assert len(TABLE_1) == 21


def validate(name: str, value) -> float:
    """One parameter, checked against its Table-1 range; the error names it and its range."""
    if name not in SPECS:
        raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(NAMES)}")
    s = SPECS[name]
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    if not s.low <= v <= s.high:
        raise ParameterError(f"{name} = {v:g} {s.unit} is outside its {s.range_label} range "
                             f"[{s.low:g}, {s.high:g}] {s.unit}")
    return v


class PrimitiveParams(Mapping[str, float]):
    """An immutable, validated set of the 21 Table-1 parameters and the extension's 4 (0 where
    not given: the paper's primitives); a mapping name -> value."""

    __slots__ = ("_v",)

    def __init__(self, values: Mapping[str, float]):
        missing = [n for n in TABLE_1_NAMES if n not in values]
        if missing:
            raise ParameterError(f"missing parameter(s): {', '.join(missing)}")
        extra = [n for n in values if n not in SPECS]
        if extra:
            raise ParameterError(f"unknown parameter(s): {', '.join(map(str, extra))}; known: {', '.join(NAMES)}")
        self._v = np.array([validate(n, values[n] if n in values else 0.0) for n in NAMES])

    # mapping protocol
    def __getitem__(self, name: str) -> float:
        try:
            return float(self._v[NAMES.index(name)])
        except ValueError:
            raise KeyError(name) from None

    def __iter__(self):
        return iter(NAMES)

    def __len__(self) -> int:
        return len(NAMES)

    def __getattr__(self, name: str) -> float:
        if name in SPECS:
            return float(self._v[NAMES.index(name)])
        raise AttributeError(name)

    def __repr__(self) -> str:
        return "PrimitiveParams(" + ", ".join(f"{n}={v:g}" for n, v in zip(NAMES, self._v)) + ")"

    def __eq__(self, other) -> bool:
        return isinstance(other, PrimitiveParams) and np.array_equal(self._v, other._v)

    __hash__ = None

    # vector <-> named
    def vector(self) -> np.ndarray:
        return self._v.copy()

    @classmethod
    def from_vector(cls, v: Iterable[float]) -> "PrimitiveParams":
        """From the vector in :data:`NAMES` order: all of them, the first 29 (speeds 0), the first
        25 (recovery and speeds 0) or the 21 of Table 1 (extension 0)."""
        v = np.asarray(list(v), dtype=float)
        if v.shape not in ((len(NAMES),), (BEFORE_SPEEDS_LEN,), (GUIDED_ONLY_LEN,), (len(TABLE_1_NAMES),)):
            raise ParameterError(f"expected a vector of {len(NAMES)} (or the {BEFORE_SPEEDS_LEN} before the speeds, "
                                 f"the {GUIDED_ONLY_LEN} before the recovery parameters, or the {len(TABLE_1_NAMES)} "
                                 f"of Table 1) parameters, got shape {v.shape}")
        return cls(dict(zip(NAMES, v)))

    @classmethod
    def mid_range(cls) -> "PrimitiveParams":
        """Table 1's mid-range; the extension 0 (the paper's primitives)."""
        return cls.from_vector(((LOW + HIGH) / 2)[:len(TABLE_1_NAMES)])

    @property
    def guided(self) -> bool:
        """Whether any of the extension is on (else the primitives are eq. 4-7 exactly)."""
        return bool(np.any(self._v[len(TABLE_1_NAMES):] != 0.0))

    def stiffness(self, prefix: str) -> np.ndarray:
        return np.array([self[f"{prefix}_{a}"] for a in AXES])

    @property
    def search_stiffness(self) -> np.ndarray:
        return self.stiffness("search_stiffness")

    @property
    def insertion_stiffness(self) -> np.ndarray:
        return self.stiffness("insertion_stiffness")

    def replace(self, **changes) -> "PrimitiveParams":
        return PrimitiveParams({**dict(self.items()), **changes})

    # YAML
    def as_dict(self) -> dict[str, float]:
        """All 31 by name; a set with the extension off writes the 21 of Table 1 alone."""
        names = NAMES if self.guided else TABLE_1_NAMES
        return {n: float(v) for n, v in zip(names, self._v)}

    def save(self, path: str | Path) -> None:
        Path(path).write_text(yaml.safe_dump(self.as_dict(), sort_keys=False))

    @classmethod
    def load(cls, path: str | Path, key: str | None = None) -> "PrimitiveParams":
        """Load a flat name: value mapping, or the entry ``key`` of a mapping of such sets."""
        doc = read_yaml(path, "parameter file", ParameterError)
        if key is not None:
            if not isinstance(doc, dict) or key not in doc:
                raise ParameterError(f"parameter file {path} has no entry {key!r}")
            doc = doc[key]
        if not isinstance(doc, dict):
            raise ParameterError(f"parameter file {path}: expected a mapping of parameter names to values")
        try:
            return cls(doc)
        except ParameterError as exc:
            raise ParameterError(f"{path}: {exc}") from None


def named_params(spec: str, task: str) -> PrimitiveParams:
    """A parameter set by name, as ``--params`` takes it: ``expert`` (config/expert_params.yaml,
    the task's entry), ``mid`` (Table-1 mid-range) or a file: one flat parameter set, or a mapping
    of task name -> parameter set."""
    if spec == "expert":
        return PrimitiveParams.load(config_path("expert_params.yaml"), key=task)
    if spec == "mid":
        return PrimitiveParams.mid_range()
    doc = read_yaml(spec, "parameter file", ParameterError)
    per_task = isinstance(doc, dict) and isinstance(doc.get(task), dict)
    return PrimitiveParams.load(spec, key=task if per_task else None)

