"""The insertion policy of paper §3.2: a state machine of four motion primitives.

Each primitive is a desired-trajectory generator f, an exit condition h and a stiffness k
(expressed in the task frame = the *nominal* hole frame, z up, origin on the plate's top face):

1. free-space alignment (eq. 4): linear interpolation u(x_enter, x_target) to ``approach_height``
   above the nominal hole, k = k_max; exits when ||x - x_target|| < sigma.
2. move until contact (eq. 5): u(x_enter, x_enter - [0, 0, delta]), k = k_max; exits when the
   contact force along the task z exceeds eta.
3. Lissajous search (eq. 6): x_enter + [A sin(2 pi a n1/T t), B sin(2 pi b n1/T t), -gamma,
   0, 0, phi sin(2 pi n2/T t)], a = 7, b = 6, phi = 6 deg, k = k_search; exits when the peg has
   dropped more than zeta below its entry height.
4. compliant insertion (eq. 7): u(x_enter, x_enter - [0, 0, lambda]), k = k_insertion; exits on
   the task's success condition: the tip is the task's depth (within its tolerance) below the
   plate's top face and has stopped descending (it rests on the seat). The top face is fitted to
   the centres of pressure felt during (3) (:mod:`plate`), or is the level plane through the
   point of (2)'s contact when the wrench carries no torque.

The default preset replaces (3) and (4) by primitives that use the wrist's torque while they
run (their parameters extend Table 1, :data:`.params.EXTENSION`; at 0 they are (3) and (4)):

3'. guided search (:class:`GuidedSearch`), a tilted approach that stops where it feels the
   opening. At entry the centre of pressure says which edge of the end face touched the plate
   first; the peg is tilted so that this edge leads, ``search_lead_depth`` lower than the tip
   (the tilt follows from the task's outline). Eq. 6's sweep then drags the leading edge over the
   plate: where it passes over the opening it drops in, and the tip sinks below the plate felt so
   far (:mod:`plate`, fitted to the centres of pressure). Deeper than ``search_dip_depth``, the
   search engages (phase ``engaged``): the sweep halts there, the peg is righted about its tip
   over ``RIGHTING_TIME`` while pressing, the yaw sweep goes on and the yaw target follows the
   contact torque about the axis (``alignment_gain``). After ``search_dwell_time``, or once the
   dip has gone, the sweep goes on from there, tilted again. Exits like eq. 6 ("hole_found":
   dropped zeta below entry), and only upright (a tilted edge in the opening is not the hole).
4'. aligning insertion (:class:`AligningInsertion`): eq. 7's trajectory and stiffness, with the
   yaw target following the contact torque about the axis, so the walls of the hole turn the peg
   into line instead of holding it off (measured: 8 of 14 waterproof failures of the paper's
   primitives on development poses were plugs 2-9 mm in, the key pressed against its slot by the
   fixed yaw target with 0.2 N m).

The machine runs at 10 Hz: ``step(observation, t) -> Command`` and records why each primitive
ended (:class:`PrimitiveRecord`). The episode also ends on a time limit, or when a primitive
cannot finish (no contact within delta, alignment not reached).
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.plate import PlateEstimate, center_of_pressure
from primlafd_ros.core.sensor_mounting import SensorMounting
from primlafd_ros.core.tasks import Task
from primlafd_ros.core.transforms import rpy_to_matrix

# Table-1 maxima: "the highest stiffness values along each axis" (k_max of eq. 4-5)
K_MAX = np.array([600.0, 600.0, 600.0, 40.0, 40.0, 40.0])
LISSAJOUS_A, LISSAJOUS_B = 7, 6
YAW_AMPLITUDE = math.radians(6.0)   # phi: the largest yaw error of the estimated hole pose
FACE_MARGIN = 0.001                 # m: a centre of pressure this far outside the end face still counts


@dataclass(frozen=True)
class PolicyConfig:
    """Fixed (not learned) settings of the primitives."""

    approach_height: float = 0.010     # alignment target above the nominal hole's top face, m
    alignment_speed: float = 0.10      # m/s along u(.,.) of eq. 4
    alignment_tolerance: float = 0.001  # sigma of eq. 4, m
    alignment_timeout: float = 5.0     # s
    contact_speed: float = 0.02        # m/s along u(.,.) of eq. 5
    contact_settle: float = 1.0        # s after the end of eq. 5's trajectory before "no contact"
    insertion_speed: float = 0.02      # m/s along u(.,.) of eq. 7
    seated_still_time: float = 0.3     # s without descent that counts as resting on the seat
    seated_still_speed: float = 0.002  # m/s
    time_limit: float = 20.0           # s, the whole episode
    rate: float = 10.0                 # Hz
    k_max: tuple = tuple(K_MAX)


@dataclass(frozen=True)
class Observation:
    """What the policy sees, in the robot base frame: TCP pose and the F/T wrench."""

    position: np.ndarray
    rotation: np.ndarray
    wrench: np.ndarray                 # sensor frame, contact wrench on the tool


@dataclass(frozen=True)
class Command:
    """A target for the impedance controller, in the robot base frame."""

    position: np.ndarray
    rotation: np.ndarray
    stiffness: np.ndarray              # diagonal, in the target's frame


@dataclass
class PrimitiveRecord:
    name: str
    t_enter: float
    t_exit: float | None = None
    reason: str | None = None
    detail: dict | None = None         # what a primitive felt on the way (guided search: its engagements)


def yaw_of(r: np.ndarray) -> float:
    return math.atan2(r[1, 0], r[0, 0])


def rot_z(a: float) -> np.ndarray:
    return rpy_to_matrix((0.0, 0.0, a))


@dataclass
class TaskObservation:
    """An observation expressed in the task (nominal hole) frame."""

    t: float
    position: np.ndarray
    rotation: np.ndarray
    force: np.ndarray                  # contact force on the tool, task frame
    torque: np.ndarray | None = None   # contact torque on the tool about the tip, task frame


class Primitive(ABC):
    """A desired-trajectory generator, an exit condition and a stiffness."""

    name = "primitive"

    def enter(self, obs: TaskObservation) -> None:
        self.t0 = obs.t
        self.p0 = obs.position.copy()

    @abstractmethod
    def target(self, obs: TaskObservation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position and orientation (task frame) and the 6 stiffnesses, at ``obs.t``."""

    @abstractmethod
    def exit(self, obs: TaskObservation) -> str | None:
        """A termination reason, or None to go on."""


def _interpolate(p0: np.ndarray, p1: np.ndarray, elapsed: float, speed: float) -> tuple[np.ndarray, bool]:
    """u(x_enter, x_target): linear interpolation at ``speed``; also whether it has arrived."""
    dist = float(np.linalg.norm(p1 - p0))
    if dist < 1e-12 or elapsed * speed >= dist:
        return p1.copy(), True
    return p0 + (p1 - p0) * (elapsed * speed / dist), False


class FreeSpaceAlignment(Primitive):
    name = "alignment"

    def __init__(self, config: PolicyConfig):
        self.c = config
        self.goal = np.array([0.0, 0.0, config.approach_height])

    def enter(self, obs):
        super().enter(obs)
        self.yaw0 = yaw_of(obs.rotation)

    def target(self, obs):
        p, arrived = _interpolate(self.p0, self.goal, obs.t - self.t0, self.c.alignment_speed)
        frac = 1.0 if arrived else float(np.linalg.norm(p - self.p0) / max(1e-12, np.linalg.norm(self.goal - self.p0)))
        return p, rot_z((1.0 - frac) * self.yaw0), np.asarray(self.c.k_max)

    def exit(self, obs):
        if np.linalg.norm(obs.position - self.goal) < self.c.alignment_tolerance and abs(yaw_of(obs.rotation)) < math.radians(1.0):
            return "aligned"
        if obs.t - self.t0 > self.c.alignment_timeout:
            return "alignment_timeout"
        return None


class MoveUntilContact(Primitive):
    name = "contact"

    def __init__(self, params: PrimitiveParams, config: PolicyConfig):
        self.delta, self.eta, self.c = params.contact_displacement, params.contact_force_threshold, config

    def target(self, obs):
        goal = self.p0 - np.array([0.0, 0.0, self.delta])
        p, self._arrived = _interpolate(self.p0, goal, obs.t - self.t0, self.c.contact_speed)
        return p, np.eye(3), np.asarray(self.c.k_max)

    def exit(self, obs):
        if obs.force[2] > self.eta:
            return "contact"
        travel = self.delta / self.c.contact_speed if self.c.contact_speed > 0 else 0.0
        if obs.t - self.t0 > travel + self.c.contact_settle:
            return "no_contact"
        return None


class LissajousSearch(Primitive):
    name = "search"

    def __init__(self, params: PrimitiveParams):
        p = params
        self.a_x, self.a_y = p.search_amplitude_x, p.search_amplitude_y
        self.f1, self.f2 = p.search_frequency, p.yaw_frequency
        self.gamma, self.zeta = p.search_depth, p.search_exit_depth
        self.k = p.search_stiffness
        self.yaw = 0.0

    def sweep(self, tau: float) -> np.ndarray:
        """Eq. 6's offset from the entry point after ``tau`` s of sweeping (x, y, and -gamma)."""
        w = 2 * math.pi * self.f1 * tau
        return np.array([self.a_x * math.sin(LISSAJOUS_A * w), self.a_y * math.sin(LISSAJOUS_B * w), -self.gamma])

    def yaw_sweep(self, tau: float) -> float:
        """Eq. 6's yaw, phi sin(2 pi n2/T tau)."""
        return YAW_AMPLITUDE * math.sin(2 * math.pi * self.f2 * tau)

    def target(self, obs):
        tau = obs.t - self.t0
        self.yaw = self.yaw_sweep(tau)
        return self.p0 + self.sweep(tau), rot_z(self.yaw), self.k

    def exit(self, obs):
        return "hole_found" if self.p0[2] - obs.position[2] > self.zeta else None


ENGAGE_RELEASE_TIME = 0.5             # s: an engagement whose dip has gone lasts at least this long
RIGHTING_TIME = 1.0                   # s: an engaged guided search rights the tilted peg over this long
MAX_ALIGNMENT = math.radians(12.0)    # the torque-following correction: the yaw error (6 deg) + phi
DEFAULT_LEAD = np.array([0.0, -1.0])  # the leading edge's direction when the touch gives no centre of pressure


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx


def lead_tilt(outline: np.ndarray, lead: np.ndarray, lead_depth: float) -> tuple[np.ndarray, float]:
    """(axis, angle) of the tilt that puts the end face's extreme point in direction ``lead``
    (a unit xy vector, tip frame) ``lead_depth`` below the tip: the axis is z x lead, so a
    positive angle lowers that side; the angle is asin(lead_depth / the outline's extent)."""
    lead = np.asarray(lead, dtype=float) / np.linalg.norm(lead)
    extent = float(np.max(np.asarray(outline) @ lead))
    angle = math.asin(min(1.0, lead_depth / extent)) if extent > 0 and lead_depth > 0 else 0.0
    return np.array([-lead[1], lead[0], 0.0]), angle


def follow_torque(offset: np.ndarray, torque: np.ndarray | None, stiffness: np.ndarray, gain: float,
                  axes=(0, 1, 2)) -> np.ndarray:
    """One tick of torque following: the orientation target moves ``gain`` of the way the
    contact torque would deflect a spring of the commanded rotational ``stiffness``,
    d_offset = gain * tau / k (task-frame roll, pitch, yaw; an axis with k = 0 is already free),
    so that a wall pressing the peg turns its target instead of being fought. Bounded to
    +-MAX_ALIGNMENT per axis."""
    out = offset.copy()
    if torque is None or gain <= 0:
        return out
    for i in axes:
        k = float(stiffness[3 + i])
        if k > 1e-9:
            out[i] = float(np.clip(out[i] + gain * float(torque[i]) / k, -MAX_ALIGNMENT, MAX_ALIGNMENT))
    return out


class GuidedSearch(LissajousSearch):
    """The tilted sweep that stops where it feels the opening (3' in the module docstring).

    ``outline`` is the peg's end face (tip frame); ``plate`` (set by the policy, fed the
    centres of pressure) is where the top face is; ``lead`` (set by the policy at entry: the
    centre of pressure of the first touch, tip frame) which edge leads. The tip deeper below the
    plate than ``search_dip_depth`` engages: the sweep's own clock stops (the xy target holds at
    the sweep point where it stopped), the tilt goes to 0 over ``RIGHTING_TIME``, the yaw sweep
    goes on and the yaw target follows the contact torque about the axis. The engagement ends
    after ``search_dwell_time`` or, from ``ENGAGE_RELEASE_TIME`` on, once the dip has gone.
    """

    def __init__(self, params: PrimitiveParams, outline: np.ndarray):
        super().__init__(params)
        self.dip, self.dwell, self.gain = params.search_dip_depth, params.search_dwell_time, params.alignment_gain
        self.lead_depth, self.outline = params.search_lead_depth, np.asarray(outline, dtype=float)
        self.plate: PlateEstimate | None = None
        self.lead = DEFAULT_LEAD

    def enter(self, obs):
        super().enter(obs)
        self._sweep_t, self._last_t = 0.0, obs.t
        self._engaged_at: float | None = None
        self.yaw_offset = np.zeros(3)
        self.engagements: list[dict] = []
        self.set_lead(self.lead)

    def set_lead(self, lead) -> None:
        """Which edge leads (an xy direction in the tip frame; ``DEFAULT_LEAD`` if too short)."""
        lead = np.asarray(lead, dtype=float)[:2]
        self.lead = lead / np.linalg.norm(lead) if np.linalg.norm(lead) > 1e-3 else DEFAULT_LEAD
        self.tilt_axis, self.max_tilt = lead_tilt(self.outline, self.lead, self.lead_depth)
        self.tilt = self.max_tilt

    @property
    def upright(self) -> bool:
        return self.tilt <= 1e-9

    @property
    def engaged(self) -> bool:
        return self._engaged_at is not None

    def depth(self, obs: TaskObservation) -> float:
        """How far the tip is below the plate felt so far (the entry height before any is felt)."""
        return self.plate.depth(obs.position) if self.plate is not None else float(self.p0[2] - obs.position[2])

    def update(self, obs: TaskObservation) -> None:
        """Engage or release on what the tip's height says (called once per tick, before target)."""
        dipped = self.dwell > 0 and self.depth(obs) > self.dip
        if not self.engaged:
            if dipped:
                self._engaged_at = obs.t
                self.engagements.append({"t": round(obs.t, 3), "x": float(obs.position[0]), "y": float(obs.position[1]),
                                         "depth": round(self.depth(obs), 6)})
        elif obs.t - self._engaged_at >= self.dwell - 1e-9 or \
                (not dipped and obs.t - self._engaged_at >= ENGAGE_RELEASE_TIME - 1e-9):
            self.engagements[-1]["released"] = round(obs.t, 3)
            self._engaged_at = None

    def target(self, obs):
        self.update(obs)
        dt, self._last_t = obs.t - self._last_t, obs.t
        if not self.engaged:
            self._sweep_t += dt
        if self.engaged:
            self.yaw_offset = follow_torque(self.yaw_offset, obs.torque, self.k, self.gain, axes=(2,))
            self.tilt = self.max_tilt * max(0.0, 1.0 - (obs.t - self._engaged_at) / RIGHTING_TIME)
        else:
            self.tilt = self.max_tilt
        self.yaw = self.yaw_sweep(obs.t - self.t0) + self.yaw_offset[2]
        return self.p0 + self.sweep(self._sweep_t), axis_angle(self.tilt_axis, self.tilt) @ rot_z(self.yaw), self.k

    def exit(self, obs):
        return super().exit(obs) if self.upright else None

    def detail(self) -> dict:
        return {"lead": [round(float(v), 4) for v in self.lead], "tilt_deg": round(math.degrees(self.max_tilt), 3),
                "engagements": self.engagements}


class CompliantInsertion(Primitive):
    name = "insertion"

    def __init__(self, params: PrimitiveParams, task: Task, config: PolicyConfig):
        self.lam, self.k, self.task, self.c = params.insertion_depth, params.insertion_stiffness, task, config
        self.plate = PlateEstimate(np.zeros(3))   # set by the policy: what the search felt
        self.yaw = 0.0

    def enter(self, obs):
        super().enter(obs)
        self._still_since = None
        self._last = (obs.t, obs.position[2])

    def target(self, obs):
        goal = self.p0 - np.array([0.0, 0.0, self.lam])
        p, _ = _interpolate(self.p0, goal, obs.t - self.t0, self.c.insertion_speed)
        return p, rot_z(self.yaw), self.k

    def exit(self, obs):
        t_prev, z_prev = self._last
        self._last = (obs.t, obs.position[2])
        speed = (z_prev - obs.position[2]) / max(1e-9, obs.t - t_prev)
        if speed < self.c.seated_still_speed and \
                abs(self.plate.depth(obs.position) - self.task.depth) <= self.task.success_tolerance:
            self._still_since = obs.t if self._still_since is None else self._still_since
            if obs.t - self._still_since >= self.c.seated_still_time - 1e-9:
                return "seated"
        else:
            self._still_since = None
        return None


class AligningInsertion(CompliantInsertion):
    """Eq. 7 with the orientation target following the contact torque (4' in the module docstring)."""

    def __init__(self, params: PrimitiveParams, task: Task, config: PolicyConfig):
        super().__init__(params, task, config)
        self.gain = params.alignment_gain

    def enter(self, obs):
        super().enter(obs)
        self.offset = np.zeros(3)

    def target(self, obs):
        p, r, k = super().target(obs)
        # yaw alone: following the roll/pitch torque of a peg partly in tilts it further (measured:
        # the correction ran to its bound on 2 of 3 rj45 jams); the low k_roll/pitch of eq. 7 serves there
        self.offset = follow_torque(self.offset, obs.torque, k, self.gain, axes=(2,))
        return p, rot_z(self.offset[2]) @ r, k

    def detail(self) -> dict:
        return {"yaw_alignment_deg": round(math.degrees(self.offset[2]), 3)}


class InsertionPolicy:
    """The primitive state machine; ``step(observation, t) -> Command`` at 10 Hz."""

    SEQUENCE = ("alignment", "contact", "search", "insertion")

    def __init__(self, params: PrimitiveParams, task: Task, config: PolicyConfig | None = None, *,
                 sensor: SensorMounting, hole_pose: np.ndarray | None = None):
        self.params, self.task, self.config = params, task, config or PolicyConfig()
        # the robot knows only the nominal pose, or an estimate of it (a real cell's pose estimator)
        self.hole = task.nominal_hole_pose.matrix() if hole_pose is None else np.asarray(hole_pose, dtype=float)
        self.sensor = sensor       # the F/T sensor in the TCP frame (the robot's description)
        # the peg's end face, tip frame (a corner touching can read just outside it)
        self._face = Polygon(task.peg).convex_hull.buffer(FACE_MARGIN)
        self.reset()

    def reset(self) -> None:
        c, p = self.config, self.params
        # the extension's parameters at 0 are the paper's primitives, eq. 6-7, exactly
        search = GuidedSearch(p, self.task.peg) if p.search_dwell_time > 0 else LissajousSearch(p)
        insertion = AligningInsertion(p, self.task, c) if p.alignment_gain > 0 else CompliantInsertion(p, self.task, c)
        self.primitives = {"alignment": FreeSpaceAlignment(c), "contact": MoveUntilContact(p, c),
                           "search": search, "insertion": insertion}
        self.index = -1
        self.records: list[PrimitiveRecord] = []
        self.done = False
        self.termination: str | None = None
        self.t_start: float | None = None
        self.last_command: Command | None = None
        self.plate: PlateEstimate | None = None

    @property
    def active(self) -> str:
        """The active primitive (``engaged``: the guided search stopped where it felt the opening)."""
        if self.done:
            return "done"
        if self.index < 0:
            return "idle"
        name = self.SEQUENCE[self.index]
        return "engaged" if name == "search" and getattr(self.primitives[name], "engaged", False) else name

    @property
    def succeeded(self) -> bool:
        return self.termination == "seated"

    def to_task(self, obs: Observation, t: float) -> TaskObservation:
        r_h, p_h = self.hole[:3, :3], self.hole[:3, 3]
        f_tcp = self.sensor.force(obs.wrench)
        tau_tcp = self.sensor.torque(obs.wrench)      # about the tip; None for a force-only reading
        torque = None if tau_tcp is None else r_h.T @ obs.rotation @ tau_tcp
        return TaskObservation(t=t, position=r_h.T @ (np.asarray(obs.position) - p_h),
                               rotation=r_h.T @ obs.rotation, force=r_h.T @ obs.rotation @ f_tcp, torque=torque)

    def _enter(self, index: int, tobs: TaskObservation) -> None:
        self.index = index
        prim = self.primitives[self.SEQUENCE[index]]
        prim.enter(tobs)
        if prim.name == "search":         # the search begins where the peg touched the plate
            self.plate = PlateEstimate(tobs.position, max(self.params.search_amplitude_x, self.params.search_amplitude_y))
            if isinstance(prim, GuidedSearch):
                prim.plate = self.plate
                cop = None if tobs.torque is None else center_of_pressure(tobs.position, tobs.rotation, tobs.force,
                                                                          tobs.torque, self._face)
                if cop is not None:            # the edge that touched first leads (tip frame)
                    prim.set_lead((tobs.rotation.T @ (cop - tobs.position))[:2])
        if prim.name == "insertion":
            prim.plate, prim.yaw = self.plate, self.primitives["search"].yaw
        self.records.append(PrimitiveRecord(prim.name, tobs.t))

    def _close(self, reason: str, t: float) -> None:
        rec = self.records[-1]
        rec.t_exit, rec.reason = t, reason
        prim = self.primitives[self.SEQUENCE[self.index]]
        if hasattr(prim, "detail"):
            rec.detail = prim.detail()

    def _finish(self, reason: str, t: float) -> None:
        if self.records and self.records[-1].t_exit is None:
            self._close(reason, t)
        self.done, self.termination = True, reason

    def abort(self, reason: str, t: float) -> None:
        """End the episode from outside (the controller's safety limit: ``fault: wrench_limit``)."""
        if not self.done:
            self._finish(reason, t)

    def step(self, obs: Observation, t: float) -> Command:
        tobs = self.to_task(obs, t)
        if self.t_start is None:
            self.t_start = t
            self._enter(0, tobs)
        if not self.done:
            prim = self.primitives[self.SEQUENCE[self.index]]
            if prim.name == "search" and tobs.torque is not None:    # the end face on the plate
                self.plate.add(center_of_pressure(tobs.position, tobs.rotation, tobs.force, tobs.torque,
                                                  self._face), tobs.position)
            reason = prim.exit(tobs)
            if reason is not None:
                self._close(reason, t)
                if reason in ("aligned", "contact", "hole_found"):
                    self._enter(self.index + 1, tobs)
                else:
                    self._finish(reason, t)
            if not self.done and t - self.t_start >= self.config.time_limit - 1e-9:
                self._finish("time_limit", t)
        if self.done and self.last_command is not None:
            return self.last_command                   # hold the last target
        prim = self.primitives[self.SEQUENCE[self.index]]
        p, r, k = prim.target(tobs)
        r_h, p_h = self.hole[:3, :3], self.hole[:3, 3]
        self.last_command = Command(position=r_h @ p + p_h, rotation=r_h @ r, stiffness=np.asarray(k, dtype=float))
        return self.last_command

    def elapsed(self, t: float) -> float:
        return 0.0 if self.t_start is None else t - self.t_start
