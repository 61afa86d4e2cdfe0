"""``demonstrator``: a simulated person guiding the arm through one insertion
(``core.demonstrator``), for recording demonstrations over the node graph.

``~/demonstrate`` (Trigger) runs one demonstration and answers JSON {success, duration_s,
termination}. The person sees the hole, roughly: ``hole_xyz`` / ``hole_quaternion`` (w, x, y, z)
are its true pose (from the simulation's ``~/evaluate``; on a real cell a person simply looks),
and their estimate of it is off by a few mm, drawn from ``seed`` like their pace and pauses.
"""
from __future__ import annotations

import numpy as np

from ..core.demonstrator import Demonstrator
from ..core.transforms import matrix_from_quaternion
from . import node_main
from .skill_node import SkillNode


class DemonstratorNode(SkillNode):
    SERVICE = "~/demonstrate"

    def __init__(self, **kwargs):
        super().__init__("demonstrator", **kwargs)
        self.declare_parameter("seed", 0)
        self.declare_parameter("hole_xyz", [0.0, 0.0, 0.0])
        self.declare_parameter("hole_quaternion", [1.0, 0.0, 0.0, 0.0])

    def make_skill(self) -> Demonstrator:
        xyz = np.asarray(self.get_parameter("hole_xyz").value, dtype=float)
        quat = np.asarray(self.get_parameter("hole_quaternion").value, dtype=float)
        if xyz.shape != (3,) or quat.shape != (4,) or not np.all(np.isfinite(np.r_[xyz, quat])) \
                or np.linalg.norm(quat) < 1e-9:
            raise ValueError("hole_xyz needs 3 and hole_quaternion 4 finite values")
        hole = np.eye(4)
        hole[:3, :3], hole[:3, 3] = matrix_from_quaternion(quat), xyz
        return Demonstrator(self.task(), hole, int(self.get_parameter("seed").value))


def main(args=None) -> None:
    node_main.run(DemonstratorNode, "demonstrator", args)


if __name__ == "__main__":
    main()
