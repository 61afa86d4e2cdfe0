"""Per-trial hole-pose error (paper §4.1): the true hole pose is the nominal one perturbed
uniformly by up to +-5 mm in translation and +-6 deg in orientation on each axis, from a seed.
The robot side only ever sees the nominal pose."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.tasks import Pose
from ..core.transforms import rpy_to_matrix


@dataclass(frozen=True)
class Perturbation:
    max_translation: float = 0.005           # m, per axis
    max_rotation: float = math.radians(6.0)  # rad, per axis

    def sample(self, seed: int) -> np.ndarray:
        """[dx, dy, dz, droll, dpitch, dyaw] in the nominal hole frame, uniform, from ``seed``."""
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5EED]))
        t = rng.uniform(-self.max_translation, self.max_translation, 3)
        r = rng.uniform(-self.max_rotation, self.max_rotation, 3)
        return np.concatenate([t, r])

    @staticmethod
    def apply(nominal: Pose, delta: np.ndarray) -> np.ndarray:
        """True hole pose as a 4x4 matrix: T_true = T_nominal * T_delta."""
        d = np.eye(4)
        d[:3, :3] = rpy_to_matrix(delta[3:])
        d[:3, 3] = delta[:3]
        return nominal.matrix() @ d
