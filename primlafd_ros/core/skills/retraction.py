"""Back to the start between trials on a real cell (issue 21), where nothing teleports the arm.

A skill with the policy's interface (``step(observation, t) -> Command``, ``done``,
``termination``, ``succeeded``, ``active``, ``records``) in two primitives:

1. **extract**: the peg is pulled out along the (estimated) hole axis at low lateral and
   rotational stiffness, so that the hole's walls guide it out; the target leads the tip by at
   most ``max_lead`` (a pull of at most k_z * max_lead: 6 N by default). Ends ``extracted`` once
   the tip is ``clearance`` above the estimated top face, or ``stuck`` when it has not got there
   within ``extract_timeout`` (the peg is jammed: training must stop, a person must look);
2. **return**: u(x_enter, x_start) at ``speed`` and k_max (eq. 4's interpolation, orientation
   turned in proportion) to the start pose; ends ``returned`` within ``tolerance`` /
   ``angle_tolerance`` of it, or ``return_timeout``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from primlafd_ros.core.control.impedance import orientation_error
from primlafd_ros.core.skills.primitives import K_MAX, Command, Observation, PrimitiveRecord, _interpolate
from primlafd_ros.core.transforms import axis_angle


@dataclass(frozen=True)
class RetractionConfig:
    clearance: float = 0.015           # m above the estimated top face: clear of a plate up to 5 mm higher, tilted 6 deg
    extract_speed: float = 0.02        # m/s along the hole axis
    max_lead: float = 0.01             # m: the extraction target leads the tip by at most this
    extract_timeout: float = 5.0       # s
    extract_stiffness: tuple = (100.0, 100.0, 600.0, 2.0, 2.0, 2.0)   # soft sideways and in rotation
    speed: float = 0.10                # m/s to the start pose
    tolerance: float = 0.001           # m
    angle_tolerance: float = math.radians(1.0)
    settle_time: float = 3.0           # s beyond the travel time before return_timeout


def _rotation_towards(r0: np.ndarray, r1: np.ndarray, frac: float) -> np.ndarray:
    """R0 turned ``frac`` of the way to R1 (about the axis of R1 R0^T)."""
    v = -orientation_error(r0, r1)      # log(R1 R0^T)
    angle = float(np.linalg.norm(v))
    return r1.copy() if angle < 1e-12 else axis_angle(v, frac * angle) @ r0


def pose_distance(position: np.ndarray, rotation: np.ndarray, pose: np.ndarray) -> tuple[float, float]:
    """(m, rad) between a TCP pose and ``pose`` (4x4)."""
    return (float(np.linalg.norm(np.asarray(position) - pose[:3, 3])),
            float(np.linalg.norm(orientation_error(rotation, pose[:3, :3]))))


class Retraction:
    """Extract along the hole axis, then return to ``start`` (4x4, base frame). ``hole`` is the
    estimated hole pose (4x4, base frame) the last episode used."""

    def __init__(self, hole: np.ndarray, start: np.ndarray, config: RetractionConfig | None = None):
        self.hole, self.start = np.asarray(hole, dtype=float), np.asarray(start, dtype=float)
        self.c = config or RetractionConfig()
        self.records: list[PrimitiveRecord] = []
        self.done, self.termination, self.phase = False, None, None

    @property
    def active(self) -> str:
        return "done" if self.done else (self.phase or "idle")

    @property
    def succeeded(self) -> bool:
        return self.termination == "returned"

    def _enter(self, phase: str, obs: Observation, t: float) -> None:
        self.phase, self.t0 = phase, t
        self.p0, self.r0 = np.asarray(obs.position, dtype=float).copy(), np.asarray(obs.rotation, dtype=float).copy()
        self.records.append(PrimitiveRecord(phase, t))

    def _end(self, reason: str, t: float) -> None:
        rec = self.records[-1]
        rec.t_exit, rec.reason = t, reason
        if reason == "extracted":
            return
        self.done, self.termination = True, reason

    def abort(self, reason: str, t: float) -> None:
        if not self.done and self.records:
            self._end(reason, t)
        self.done, self.termination = True, self.termination or reason

    def step(self, obs: Observation, t: float) -> Command:
        if self.phase is None:
            self._enter("extract", obs, t)
        rh, ph = self.hole[:3, :3], self.hole[:3, 3]
        if self.phase == "extract":
            height = float((rh.T @ (np.asarray(obs.position) - ph))[2])
            if height >= self.c.clearance:
                self._end("extracted", t)
                self._enter("return", obs, t)
            elif t - self.t0 > self.c.extract_timeout:
                self._end("stuck", t)
        if self.phase == "return" and not self.done:
            dist, angle = pose_distance(obs.position, obs.rotation, self.start)
            travel = float(np.linalg.norm(self.start[:3, 3] - self.p0)) / self.c.speed
            if dist < self.c.tolerance and angle < self.c.angle_tolerance:
                self._end("returned", t)
            elif t - self.t0 > travel + self.c.settle_time:
                self._end("return_timeout", t)
        return self._target(obs, t)

    def _target(self, obs: Observation, t: float) -> Command:
        if self.phase == "extract":
            rh, ph = self.hole[:3, :3], self.hole[:3, 3]
            p0_local = rh.T @ (self.p0 - ph)
            tip = rh.T @ (np.asarray(obs.position) - ph)
            z = min(p0_local[2] + self.c.extract_speed * (t - self.t0), tip[2] + self.c.max_lead, self.c.clearance + 0.005)
            goal = np.array([p0_local[0], p0_local[1], z])
            # the stiffness acts along the target's axes: the peg's own orientation, within a few
            # degrees of the hole's axis, so soft sideways and stiff along it
            return Command(position=rh @ goal + ph, rotation=self.r0,
                           stiffness=np.asarray(self.c.extract_stiffness, dtype=float))
        p, arrived = _interpolate(self.p0, self.start[:3, 3], t - self.t0, self.c.speed)
        total = float(np.linalg.norm(self.start[:3, 3] - self.p0))
        frac = 1.0 if arrived or total < 1e-12 else float(np.linalg.norm(p - self.p0)) / total
        return Command(position=p, rotation=_rotation_towards(self.r0, self.start[:3, :3], frac),
                       stiffness=np.asarray(K_MAX, dtype=float))


def start_pose(nominal_hole: np.ndarray, offset) -> np.ndarray:
    """The start pose (4x4, base frame): the nominal hole frame * the start offset (a Pose)."""
    return np.asarray(nominal_hole, dtype=float) @ offset.matrix()

