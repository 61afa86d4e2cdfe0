"""An insertion that does not give up (issue 33): the stall, the back-off and the retry.

The default preset's extension (:data:`.params.RECOVERY`); at ``stall_time`` = 0 the insertion
is eq. 7 (or :class:`.guided.AligningInsertion`) as before, bit for bit.

* **stalled** (an exit of the insertion, :class:`StallDetector`): under the insertion's full
  press (its trajectory u(x_enter, x_enter - lambda) has arrived: the spring pushes with about
  k_z lambda) the tip has gained less than ``STALL_PROGRESS`` of depth below the felt plate over
  the last ``stall_time`` s, and it is not at the task's depth. A peg partly in and caught on a
  wall or an edge, or a drop that was not the opening, looks like this. Before the full press a
  slow start is no stall (measured: the waterproof plug creeps 0.4 mm in its first second, then
  slides in; a stall counted from the insertion's start cost 11 of its 37 development seats).
  Connectors also creep under the full press (0.3-0.6 mm/s for 3-6 s, the key or latch finding
  its slot, then they slide in), while a printed peg caught on an edge creeps 0.1-0.3 mm/s and
  never arrives: the two overlap, so ``STALL_PROGRESS`` is set low (0.15 mm per ``stall_time``):
  on development poses 6100-6139 (rj45, waterproof, rectangle, triangle) 0.5 mm gave 127 of 160
  seated against 128 without the recovery (connectors -5: creeps cut short), 0.15 mm 132 (the
  connectors as without it, printed +4); on 6000-6039 both 298-299 of 320 against 295.
* **recovery** (:class:`Recovery`, a primitive): the peg backs off ``recovery_lift`` above where
  it stalled, moved sideways ``RECENTRE_STEP`` along the lateral contact force it felt there (the
  wall it was pressed against pushes it towards the opening's middle) and turned by the next yaw
  of the dither (+psi, -psi, +2 psi, -2 psi, ... with psi = ``recovery_yaw``: a peg caught by a
  few degrees of yaw needs the other side tried), and the insertion runs again from there
  (exit ``retry``). After ``recovery_attempts`` retries (0: none) it lifts the peg clear of the
  plate (``CLEAR_HEIGHT`` above it) and the search goes on where it stopped (exit
  ``search_again``), and neither engages nor exits again within ``AVOID_RADIUS`` of a place where
  an insertion stalled (a stall there was an edge or a wrong drop, not the opening: measured on
  development poses, the search otherwise fell back into the same catch within 1.2 s).

Everything is read from what a real robot has: the TCP pose, the wrench, the plate felt by the
search, the task's depth.
"""
from __future__ import annotations

import math

import numpy as np

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.plate import PlateEstimate
from primlafd_ros.core.skills.primitives import AVOID_RADIUS, PolicyConfig, Primitive, TaskObservation, rot_z  # noqa: F401

STALL_PROGRESS = 0.00015    # m: less depth than this gained over stall_time is a stall (see the module docstring)
RECENTRE_STEP = 0.0005      # m: the retry's sideways move along the lateral contact force
MIN_LATERAL_FORCE = 0.5     # N: a lateral force below this says nothing about where the wall is
CLEAR_HEIGHT = 0.001        # m above the felt plate: where a recovery that gives up lifts the tip
BACKOFF_SPEED = 0.02        # m/s
BACKOFF_TIMEOUT = 1.5       # s: a back-off that cannot lift further (held by friction) retries anyway
MAX_DITHER = math.radians(12.0)


def attempts(params: PrimitiveParams) -> int:
    """``recovery_attempts`` as the whole number of retries it stands for."""
    return int(round(params.recovery_attempts))


class StallDetector:
    """``update(t, depth, pressing, at_depth) -> bool``: whether the insertion has stalled (module docstring)."""

    def __init__(self, stall_time: float):
        self.stall_time = stall_time
        self.history: list[tuple[float, float]] = []    # (t, depth) over the last stall_time

    def update(self, t: float, depth: float, pressing: bool, at_depth: bool) -> bool:
        if not pressing:
            self.history.clear()
            return False
        self.history.append((t, depth))
        while self.history and self.history[0][0] < t - self.stall_time - 1e-9:
            self.history.pop(0)
        t0, d0 = self.history[0]
        if at_depth or t - t0 < self.stall_time - 1e-9:
            return False
        return max(d for _, d in self.history) - d0 < STALL_PROGRESS


def dither(attempt: int, psi: float) -> float:
    """The yaw offset of retry ``attempt`` (1, 2, ...): +psi, -psi, +2 psi, -2 psi, ... (bounded)."""
    k = (attempt + 1) // 2
    return float(np.clip((1 if attempt % 2 else -1) * k * psi, -MAX_DITHER, MAX_DITHER))


class Recovery(Primitive):
    """Back off, re-centre, turn, and hand back to the insertion (or, spent, to the search)."""

    name = "recovery"

    def __init__(self, params: PrimitiveParams, config: PolicyConfig):
        self.n, self.lift, self.psi = attempts(params), params.recovery_lift, params.recovery_yaw
        self.k = params.insertion_stiffness
        self.c = config
        self.used = 0                           # retries begun in this episode
        self.plate: PlateEstimate | None = None  # set by the policy
        self.base_yaw = 0.0                     # the insertion's yaw when it stalled (set by the policy)
        self.yaw = 0.0
        self.log: list[dict] = []

    def enter(self, obs: TaskObservation) -> None:
        super().enter(obs)
        self.used += 1
        self.giving_up = self.used > self.n
        f = np.asarray(obs.force[:2], dtype=float)
        push = f / np.linalg.norm(f) * RECENTRE_STEP if np.linalg.norm(f) > MIN_LATERAL_FORCE else np.zeros(2)
        goal = obs.position.copy()
        if self.giving_up:
            self.yaw = self.base_yaw
            plate_z = obs.position[2] + (self.plate.depth(obs.position) if self.plate is not None else 0.0)
            goal[2] = plate_z + CLEAR_HEIGHT
        else:
            goal[:2] += push
            goal[2] += self.lift
            self.yaw = self.base_yaw + dither(self.used, self.psi)
        self.goal = goal
        self.log.append({"t": round(obs.t, 3), "x": round(float(obs.position[0]), 6),
                         "y": round(float(obs.position[1]), 6),
                         "depth": round(self.plate.depth(obs.position), 6) if self.plate is not None else None,
                         "push": [round(float(v), 6) for v in push], "give_up": self.giving_up})

    def target(self, obs):
        dist = float(np.linalg.norm(self.goal - self.p0))
        s = min(1.0, (obs.t - self.t0) * BACKOFF_SPEED / dist) if dist > 1e-12 else 1.0
        return self.p0 + (self.goal - self.p0) * s, rot_z(self.yaw), np.asarray(self.k)

    def exit(self, obs):
        risen = obs.position[2] >= self.goal[2] - 0.2 * max(self.lift, CLEAR_HEIGHT)
        if risen or obs.t - self.t0 > BACKOFF_TIMEOUT:
            return "search_again" if self.giving_up else "retry"
        return None

    def detail(self) -> dict:
        return {"attempt": self.used, "retries": self.log[-1:]}
