"""Per-trial hole-pose error (paper §4.1): uniform, up to +-5 mm in translation and +-6 deg in
orientation on each axis, from a seed.

In simulation the true hole is the nominal pose perturbed by it and the robot knows only the
nominal pose. On a real cell (issue 21) the hole stays in its fixture and the error is applied to
the robot's *estimate* instead (as the paper did on its FANUC): T_estimate = T_fixture T_delta^-1,
so that the hole seen from the estimate, T_estimate^-1 T_fixture = T_delta, is exactly what the
simulation's nominal frame sees for the same seed (:func:`estimate_from_error`,
:func:`estimate_error`)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from primlafd_ros.core.tasks.library import Pose
from primlafd_ros.core.transforms import matrix_to_rpy, rpy_to_matrix


@dataclass(frozen=True)
class Perturbation:
    max_translation: float = 0.005           # m, per axis
    max_rotation: float = math.radians(6.0)  # rad, per axis

    @classmethod
    def of(cls, bound) -> "Perturbation":
        """The per-trial error drawn uniformly inside ``bound`` (``translation`` m, ``rotation`` rad per
        axis: the bound the policy is told, :class:`.skills.error_bound.ErrorBound`)."""
        return cls(float(bound.translation), float(bound.rotation))

    def sample(self, seed: int) -> np.ndarray:
        """[dx, dy, dz, droll, dpitch, dyaw] in the nominal hole frame, uniform, from ``seed``."""
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5EED]))
        t = rng.uniform(-self.max_translation, self.max_translation, 3)
        r = rng.uniform(-self.max_rotation, self.max_rotation, 3)
        return np.concatenate([t, r])

    @staticmethod
    def matrix(delta: np.ndarray) -> np.ndarray:
        """T_delta (4x4) of [dx, dy, dz, droll, dpitch, dyaw]."""
        d = np.eye(4)
        d[:3, :3] = rpy_to_matrix(delta[3:])
        d[:3, 3] = delta[:3]
        return d

    @staticmethod
    def apply(nominal: Pose, delta: np.ndarray) -> np.ndarray:
        """True hole pose as a 4x4 matrix: T_true = T_nominal * T_delta."""
        return nominal.matrix() @ Perturbation.matrix(delta)


class EstimateError(ValueError):
    """A hole-pose estimate further from the nominal pose than the error the policy was told."""


def estimate_from_error(fixture: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """The estimated hole pose (4x4) of a fixture at ``fixture`` with the pose error ``delta``."""
    return np.asarray(fixture, dtype=float) @ np.linalg.inv(Perturbation.matrix(delta))


def estimate_error(nominal: np.ndarray, estimate: np.ndarray) -> np.ndarray:
    """[dx, dy, dz, droll, dpitch, dyaw] of the nominal pose seen from the estimate (= delta)."""
    rel = np.linalg.inv(np.asarray(estimate, dtype=float)) @ np.asarray(nominal, dtype=float)
    return np.concatenate([rel[:3, 3], matrix_to_rpy(rel[:3, :3])])


def check_estimate(nominal: np.ndarray, estimate: np.ndarray, bounds: Perturbation = Perturbation()) -> np.ndarray:
    """The estimate's error if it lies within ``bounds`` on every axis, else EstimateError naming the axis."""
    e = estimate_error(nominal, estimate)
    if not np.all(np.isfinite(e)):
        raise EstimateError("hole estimate is not finite")
    axes = ("x", "y", "z", "roll", "pitch", "yaw")
    for i, name in enumerate(axes):
        limit, unit, scale = (bounds.max_translation, "mm", 1e3) if i < 3 else (bounds.max_rotation, "deg", 180 / math.pi)
        if abs(e[i]) > limit * (1 + 1e-6) + 1e-9:
            raise EstimateError(f"hole estimate is {e[i] * scale:+.2f} {unit} off the nominal pose in {name}, "
                                f"more than the +-{limit * scale:g} {unit} the policy was told")
    return e
