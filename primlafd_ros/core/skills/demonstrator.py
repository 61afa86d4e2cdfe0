"""A simulated person guiding the arm to insert the peg, as in kinesthetic teaching (paper §4.2).

The person sees the hole, but only roughly: their estimate of its pose is the true one off by a
few mm and a degree or two. They move with minimum-jerk speed profiles at a person's pace, pause
now and then, lower the peg until they feel the plate, then find the hole by feel: pressing
lightly and wiggling, they slide the peg over the edge they feel toward the opening (their hand
senses where it is, which the robot's sensors alone do not tell it) until it drops in, and push
it home. Every demonstration differs (its own seed:
pace, pauses, estimate, path). Like :class:`~primlafd_ros.core.skills.policy.InsertionPolicy` it is
a ``step(observation, t) -> Command`` at 10 Hz, so the same controller and nodes carry it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from primlafd_ros.core.control.impedance import orientation_error
from primlafd_ros.core.skills.primitives import K_MAX, Command, Observation, rot_z
from primlafd_ros.core.tasks.library import Task


@dataclass(frozen=True)
class HumanModel:
    position_error: float = 0.002        # m, 1-sigma of the person's estimate of the hole, per axis
    yaw_error_deg: float = 1.0           # deg, 1-sigma
    reach_duration: tuple = (1.0, 1.6)   # s, to bring the peg above the hole
    approach_speed: tuple = (0.02, 0.035)   # m/s, lowering it
    contact_force: float = 4.0           # N felt as "touching"
    feel_duration: tuple = (0.6, 1.1)    # s to slide from where they touched to the opening
    feel_wiggle: float = 0.0004          # m, radius of the small circles while feeling
    feel_turn_hz: float = 2.0            # wiggles per second
    push_speed: float = 0.025            # m/s pushing in
    pause_probability: float = 0.6       # of a pause between phases
    pause_duration: tuple = (0.1, 0.4)   # s
    hover_height: float = 0.008          # m above the hole where the reach ends
    stiffness: tuple = (600.0, 600.0, 400.0, 5.0, 5.0, 5.0)   # how firmly the person guides


@dataclass(frozen=True)
class HandModel:
    """The person's hand on the teaching handle in teach mode: their arm pulls the tool toward
    where they want it like a spring (the demonstrator's ``stiffness``) with a damper (a hand's
    grip, N s/m and N m s/rad); the controller only compensates gravity. The handle is above the
    F/T sensor (``Simulator.apply_hand``), so the sensor reads the contact, which is what the
    person feels through the tool."""
    damping: float = 100.0
    angular_damping: float = 0.5

    def wrench(self, command: Command, position, rotation, twist) -> tuple[np.ndarray, np.ndarray]:
        """(force, torque) in the base frame the hand puts on the tool (``twist``: the TCP's
        [linear; angular] velocity)."""
        k = np.asarray(command.stiffness, dtype=float)
        v = np.asarray(twist, dtype=float)
        force = k[:3] * (command.position - position) - self.damping * v[:3]
        torque = -k[3:] * orientation_error(rotation, command.rotation) - self.angular_damping * v[3:]
        return force, torque


def minimum_jerk(s: float) -> float:
    """Position fraction of a minimum-jerk move at time fraction s (10 s^3 - 15 s^4 + 6 s^5)."""
    s = min(1.0, max(0.0, s))
    return s * s * s * (10 - 15 * s + 6 * s * s)


class Demonstrator:
    """One demonstration; ``done`` when the peg is in (or after ``time_limit``)."""

    PHASES = ("reach", "approach", "feel", "push", "done")

    def __init__(self, task: Task, true_hole: np.ndarray, seed: int, human: HumanModel | None = None,
                 time_limit: float = 15.0):
        self.task, self.h, self.time_limit = task, human or HumanModel(), time_limit
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xDE40]))
        self.rng = rng
        est = np.array(true_hole, dtype=float)
        err = np.eye(4)
        err[:3, :3] = rot_z(math.radians(rng.normal(0, self.h.yaw_error_deg)))
        err[:3, 3] = [rng.normal(0, self.h.position_error), rng.normal(0, self.h.position_error), 0.0]
        self.hole = est @ err                      # the person's estimate of the hole
        # where the opening really is, in the estimate's frame: what they find by feel
        rel = np.linalg.inv(self.hole) @ est
        self.felt_center = rel[:3, 3].copy()
        self.felt_yaw = math.atan2(rel[1, 0], rel[0, 0])
        self.feel_time = rng.uniform(*self.h.feel_duration)
        self.push_more = np.zeros(2)
        self.z_last, self.still_since = None, None
        self.reach_time = rng.uniform(*self.h.reach_duration)
        self.approach_speed = rng.uniform(*self.h.approach_speed)
        self.feel_phase0 = rng.uniform(0, 2 * math.pi)
        self.phase, self.t0, self.t_phase, self.pause_until = "reach", None, None, 0.0
        self.done, self.termination = False, None
        self.last: Command | None = None

    def _in_hole(self, obs: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r, p = self.hole[:3, :3], self.hole[:3, 3]
        force = obs.rotation @ np.diag([1.0, -1.0, -1.0]) @ np.asarray(obs.wrench[:3])
        return r.T @ (np.asarray(obs.position) - p), r.T @ obs.rotation, r.T @ force

    def _next(self, phase: str, t: float, pos: np.ndarray) -> None:
        self.phase, self.t_phase, self.p_phase = phase, t, pos.copy()
        if self.rng.random() < self.h.pause_probability:     # a moment of hesitation
            self.pause_until = t + self.rng.uniform(*self.h.pause_duration)

    def step(self, obs: Observation, t: float) -> Command:
        pos, rot, force = self._in_hole(obs)
        if self.t0 is None:
            self.t0, self.t_phase, self.p_phase = t, t, pos.copy()
            self.yaw0 = math.atan2(rot[1, 0], rot[0, 0])
        if not self.done and t - self.t0 > self.time_limit:
            self.done, self.termination = True, "time_limit"
        if self.done:
            return self.last
        if t < self.pause_until:
            return self.last if self.last is not None else self._command(pos, 0.0)
        tau = t - self.t_phase
        yaw = 0.0
        if self.phase == "reach":
            goal = np.array([0.0, 0.0, self.h.hover_height])
            s = minimum_jerk(tau / self.reach_time)
            target = self.p_phase + s * (goal - self.p_phase)
            yaw = (1 - s) * self.yaw0
            if s >= 1.0:
                self._next("approach", t, target)
        elif self.phase == "approach":
            target = self.p_phase - np.array([0.0, 0.0, self.approach_speed * tau])
            if force[2] > self.h.contact_force:
                self.surface, self.touch = pos[2], pos.copy()
                self._next("feel", t, pos)
        elif self.phase == "feel":
            xy = self._toward_opening(pos, tau)
            target = np.array([xy[0], xy[1], self.p_phase[2] - 0.003])
            yaw = minimum_jerk(tau / self.feel_time) * self.felt_yaw
            if self.surface - pos[2] > 0.002:                 # it dropped: the peg is in
                self._next("push", t, pos)
        else:   # push, still guiding it sideways toward where they feel the opening
            xy = self._toward_opening(pos, self.feel_time + tau)
            target = np.array([xy[0], xy[1], self.p_phase[2] - self.h.push_speed * tau])
            yaw = self.felt_yaw
            # in when it has gone about the depth and bottoms out (stops going down for 0.3 s)
            deep = self.surface - pos[2] >= self.task.depth - self.task.success_tolerance
            moving = self.z_last is not None and self.z_last - pos[2] > 0.0002
            self.z_last = pos[2]
            self.still_since = None if (moving or not deep) else (self.still_since or t)
            if self.still_since is not None and t - self.still_since >= 0.3 - 1e-9:
                self.done, self.termination = True, "inserted"
                self.phase = "done"
        self.last = self._command(target, yaw)
        return self.last

    def _toward_opening(self, pos: np.ndarray, tau: float) -> np.ndarray:
        """Slide (minimum jerk) from where they touched to where they feel the opening, wiggling
        a little, and push harder sideways while it is still off."""
        s = minimum_jerk(tau / self.feel_time)
        xy = (1 - s) * self.touch[:2] + s * self.felt_center[:2]
        if s >= 1.0:
            self.push_more = np.clip(self.push_more + 0.5 * (self.felt_center[:2] - pos[:2]), -0.002, 0.002)
            xy = xy + self.push_more
        a = self.feel_phase0 + 2 * math.pi * self.h.feel_turn_hz * tau
        wiggle = min(self.h.feel_wiggle, 0.5 * self.task.clearance)   # no larger than the play they feel
        return xy + wiggle * np.array([math.cos(a), math.sin(a)])

    def _command(self, target_in_hole: np.ndarray, yaw: float) -> Command:
        r, p = self.hole[:3, :3], self.hole[:3, 3]
        return Command(position=r @ target_in_hole + p, rotation=r @ rot_z(yaw),
                       stiffness=np.minimum(np.asarray(self.h.stiffness), K_MAX))

    @property
    def active(self) -> str:
        return self.phase

    @property
    def succeeded(self) -> bool:
        return self.termination == "inserted"
