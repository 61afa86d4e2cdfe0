"""Where the wrist force/torque sensor sits on the tool: its frame seen from the TCP (the peg
tip), and the wrench it measures carried to the TCP.

The sensor reports the wrench the environment applies to the tool at the sensor's origin, in
the sensor's axes (sim/ft_sensor.py). The primitives (paper §3.2) reason about the force on the
peg and, for the plate estimate (core/skills/plate.py), the torque about the tip:

    F_tcp = R F_s,    tau_tcp = R tau_s + o x F_tcp

with R the sensor's axes in the TCP frame and o its origin in the TCP frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from primlafd_ros.core.robot.description import RobotDescription, resolve_robot
from primlafd_ros.core.tasks.library import Task

#: the sensor's axes in the TCP frame: the peg hangs from the flange turned half a turn about x,
#: so the TCP's z points from the tip back toward the flange (and the sensor's z toward the peg)
SENSOR_AXES_IN_TCP = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class SensorMounting:
    rotation: np.ndarray    # sensor axes in the TCP frame (3, 3): v_tcp = rotation @ v_sensor
    origin: np.ndarray      # sensor origin in the TCP frame, m (3,)

    def __post_init__(self):
        r = np.asarray(self.rotation, dtype=float)
        o = np.asarray(self.origin, dtype=float)
        if r.shape != (3, 3) or not np.all(np.isfinite(r)) or not np.allclose(r.T @ r, np.eye(3), atol=1e-9) \
                or np.linalg.det(r) < 0:
            raise ValueError(f"sensor mounting: rotation must be a proper 3x3 rotation, got {r.tolist()}")
        if o.shape != (3,) or not np.all(np.isfinite(o)):
            raise ValueError(f"sensor mounting: origin must be 3 finite numbers (m), got {o.tolist()}")
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "origin", o)

    def force(self, wrench) -> np.ndarray:
        """The measured force in the TCP frame."""
        return self.rotation @ np.asarray(wrench[:3], dtype=float)

    def torque(self, wrench) -> np.ndarray | None:
        """The measured torque about the TCP, in the TCP frame (None for a force-only reading)."""
        if len(wrench) < 6:
            return None
        return self.rotation @ np.asarray(wrench[3:6], dtype=float) + np.cross(self.origin, self.force(wrench))

    def tcp_in_sensor(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of the TCP in the sensor frame: where a model hangs the tool."""
        return -self.rotation.T @ self.origin, self.rotation.T


def sensor_mounting(task: Task, description: RobotDescription | None = None) -> SensorMounting:
    """The F/T sensor in the TCP (peg tip) frame: its axes (:data:`SENSOR_AXES_IN_TCP`) and its
    origin, the gripper's height plus the peg's length above the tip along the tool axis. The
    simulated scene hangs the peg from the sensor by this very transform."""
    g = (description or resolve_robot()).gripper
    return SensorMounting(SENSOR_AXES_IN_TCP, np.array([0.0, 0.0, float(g["size"][2]) + task.peg_length]))
