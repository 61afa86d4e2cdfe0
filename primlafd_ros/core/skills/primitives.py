"""The four motion primitives of paper §3.2 (eq. 4-7), and the vocabulary the policy speaks.

Each primitive is a desired-trajectory generator f, an exit condition h and a stiffness k
(expressed in the task frame = the *nominal* hole frame, z up, origin on the plate's top face):

1. free-space alignment (eq. 4): linear interpolation u(x_enter, x_target) to ``approach_height``
   above the nominal hole, k = k_max; exits when ||x - x_target|| < sigma (the default preset also
   on ``alignment_timeout``).
2. move until contact (eq. 5): u(x_enter, x_enter - [0, 0, delta]) (at the learned
   ``contact_speed`` where the default preset learns it, else the preset's), k = k_max; exits when the
   contact force along the task z exceeds eta (the default preset also ``no_contact``: nothing
   felt ``contact_settle`` after the trajectory's end). ``PolicyConfig.paper_exits`` (the paper
   preset) keeps only the paper's exits: a primitive whose condition never fires holds its last
   target until the episode's time limit.
3. Lissajous search (eq. 6): x_enter + [A sin(2 pi a n1/T t), B sin(2 pi b n1/T t), -gamma,
   0, 0, phi sin(2 pi n2/T t)], a = 7, b = 6, phi = 6 deg, k = k_search; exits when the peg has
   dropped more than zeta below its entry height.
4. compliant insertion (eq. 7): u(x_enter, x_enter - [0, 0, lambda]), k = k_insertion; exits on
   the task's success condition: the tip is the task's depth (within its tolerance) below the
   plate's top face and has stopped descending (it rests on the seat). The top face is fitted to
   the centres of pressure felt during (3) (:mod:`plate`), or is the level plane through the
   point of (2)'s contact when the wrench carries no torque.

The default preset's variants of (3) and (4) that use the wrist's torque are in :mod:`.guided`;
the state machine that runs them is :mod:`.policy`.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.error_bound import ErrorBound
from primlafd_ros.core.skills.plate import MAX_SLOPE as PLATE_MAX_SLOPE
from primlafd_ros.core.skills.plate import PlateEstimate
from primlafd_ros.core.tasks.library import Task
from primlafd_ros.core.transforms import rpy_to_matrix

# Table-1 maxima: "the highest stiffness values along each axis" (k_max of eq. 4-5)
K_MAX = np.array([600.0, 600.0, 600.0, 40.0, 40.0, 40.0])
LISSAJOUS_A, LISSAJOUS_B = 7, 6
YAW_AMPLITUDE = math.radians(6.0)   # phi: the largest yaw error of the estimated hole pose
FACE_MARGIN = 0.001                 # m: a centre of pressure this far outside the end face still counts
#: Hz: eq. 6's fastest component, a n1/T, no faster than a tenth of the policy's 10 Hz (a narrower
#: search keeps its sweep speed up to this)
MAX_SWEEP_FREQUENCY = 1.0 / LISSAJOUS_A
SLIDE_SPEED = 0.002                 # m/s: the slide toward the opening
NARROW_SWEEPS = 0.5                  # periods of the narrow sweep before the start's own (:meth:`LissajousSearch.widen_if_due`)
LIGHT_PRESS = 2.0                   # N: a narrow search's press on the plate (:meth:`LissajousSearch.narrow`)
SLIDE_AVERAGING = 0.3               # weight of a tick's centre of pressure in the slide's direction
SLIDE_WAIT = 0.5                    # s more than the slide's travel for a direction to be felt
SLIDE_MIN_OFFSET = 0.0005           # m: a centre of pressure closer to the tip than this says no direction
TRACKING_GAIN = 0.3                 # of the tip's miss added to the search's xy target per 10 Hz tick
MAX_TRACKING_LAG = 0.004            # m: the largest such correction per axis
DEPTH_READ_MARGIN = 0.0002          # m: how well the plate's fit reads a depth (benchmarks/seated.py)
AVOID_RADIUS = 0.002                # m: a search resumed after a stall (:mod:`.recovery`) ignores drops this close to it


#: m/s of eq. 4, 5 and 7's interpolation: the paper preset's (as the paper's FANUC ran them)
PAPER_SPEEDS = {"alignment": 0.10, "contact": 0.02, "insertion": 0.02}
#: the default preset's, twice those (measured, 160 dev poses at the paper's error: the same seats,
#: 1.2 s less to seat; with no error 3.0 s instead of 3.9 s; no wrench-limit end)
DEFAULT_SPEEDS = {"alignment": 0.20, "contact": 0.04, "insertion": 0.02}


@dataclass(frozen=True)
class PolicyConfig:
    """Fixed (not learned) settings of the primitives."""

    approach_height: float = 0.010     # the paper's alignment target above the nominal top face, m (paper_exits;
    #                                    the default preset's is the pose-error bound's, :meth:`approach`)
    #: m/s along u(.,.) of eq. 4, 5 and 7; None: the preset's (:data:`PAPER_SPEEDS` with paper_exits,
    #: else :data:`DEFAULT_SPEEDS`), read through :meth:`speed`
    alignment_speed: float | None = None
    alignment_tolerance: float = 0.001  # sigma of eq. 4, m
    alignment_timeout: float = 5.0     # s
    contact_speed: float | None = None
    contact_settle: float = 1.0        # s after the end of eq. 5's trajectory before "no contact"
    insertion_speed: float | None = None
    seated_still_time: float = 0.3     # s without descent that counts as resting on the seat
    seated_still_speed: float = 0.002  # m/s
    time_limit: float = 20.0           # s, the whole episode
    rate: float = 10.0                 # Hz
    k_max: tuple = tuple(K_MAX)
    #: True: a primitive ends only by its exit condition of eq. 4-7 (the paper preset, issue 35): an
    #: alignment that never reaches sigma, a move that never feels eta, hold their last target to
    #: the time limit; False (the default preset's): also ``alignment_timeout`` and ``no_contact``
    paper_exits: bool = False
    #: the bound on the hole-pose error the robot is told (``--pose-error``); the default preset
    #: reads from it how high to approach, when a tip is in the hole, how wide to search and eq. 6's
    #: phi (:mod:`.error_bound`); the paper's primitives (paper_exits) keep the paper's fixed values
    pose_error: ErrorBound = ErrorBound()

    def speed(self, primitive: str, learned: float = 0.0) -> float:
        """m/s of ``alignment``, ``contact`` or ``insertion``: as set here (a cell's fixed speed),
        else the ``learned`` one (> 0: :data:`.params.SPEEDS`, the default preset's), else the preset's."""
        v = getattr(self, f"{primitive}_speed")
        if v is not None:
            return float(v)
        if learned > 0 and not self.paper_exits:
            return float(learned)
        return (PAPER_SPEEDS if self.paper_exits else DEFAULT_SPEEDS)[primitive]

    def approach(self, radius: float) -> float:
        """Eq. 4's target height above the nominal top face for an end face of ``radius``."""
        return self.approach_height if self.paper_exits else self.pose_error.approach_height(radius)

    @property
    def max_slope(self) -> float:
        """The steepest the plate may be (:class:`.plate.PlateEstimate`): the paper's 6 deg, or the bound's."""
        return PLATE_MAX_SLOPE if self.paper_exits else self.pose_error.max_slope

    @property
    def yaw_amplitude(self) -> float:
        """Eq. 6's phi: the largest yaw error (the paper's 6 deg, or the bound's)."""
        return YAW_AMPLITUDE if self.paper_exits else self.pose_error.rotation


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


class SupportDirection:
    """Which way the opening lies from a face that overlaps it: the plate bears the face on the
    part outside the opening, so the opening is opposite the centre of pressure (from the tip,
    task frame), averaged over the ticks felt (``SLIDE_AVERAGING``)."""

    def __init__(self):
        self.mean: np.ndarray | None = None

    def add(self, offset: np.ndarray | None) -> None:
        if offset is not None:
            xy = np.asarray(offset, dtype=float)[:2]
            self.mean = xy if self.mean is None else self.mean + SLIDE_AVERAGING * (xy - self.mean)

    @property
    def toward_opening(self) -> np.ndarray | None:
        """Unit xy away from the averaged centre of pressure; None while it is within ``SLIDE_MIN_OFFSET`` of the tip."""
        if self.mean is None or np.linalg.norm(self.mean) <= SLIDE_MIN_OFFSET:
            return None
        return -self.mean / np.linalg.norm(self.mean)


def near(position: np.ndarray, spots: list, radius: float = AVOID_RADIUS) -> bool:
    """Whether ``position`` (xy) is within ``radius`` of one of ``spots`` (xy), task frame."""
    return any(float(np.hypot(position[0] - s[0], position[1] - s[1])) < radius for s in spots)


def _interpolate(p0: np.ndarray, p1: np.ndarray, elapsed: float, speed: float) -> tuple[np.ndarray, bool]:
    """u(x_enter, x_target): linear interpolation at ``speed``; also whether it has arrived."""
    dist = float(np.linalg.norm(p1 - p0))
    if dist < 1e-12 or elapsed * speed >= dist:
        return p1.copy(), True
    return p0 + (p1 - p0) * (elapsed * speed / dist), False


class FreeSpaceAlignment(Primitive):
    name = "alignment"

    def __init__(self, config: PolicyConfig, radius: float = 0.0):
        self.c = config
        self.goal = np.array([0.0, 0.0, config.approach(radius)])

    def enter(self, obs):
        super().enter(obs)
        self.yaw0 = yaw_of(obs.rotation)

    def target(self, obs):
        p, arrived = _interpolate(self.p0, self.goal, obs.t - self.t0, self.c.speed("alignment"))
        frac = 1.0 if arrived else float(np.linalg.norm(p - self.p0) / max(1e-12, np.linalg.norm(self.goal - self.p0)))
        return p, rot_z((1.0 - frac) * self.yaw0), np.asarray(self.c.k_max)

    def exit(self, obs):
        if np.linalg.norm(obs.position - self.goal) < self.c.alignment_tolerance and abs(yaw_of(obs.rotation)) < math.radians(1.0):
            return "aligned"
        if not self.c.paper_exits and obs.t - self.t0 > self.c.alignment_timeout:
            return "alignment_timeout"
        return None


class MoveUntilContact(Primitive):
    name = "contact"

    def __init__(self, params: PrimitiveParams, config: PolicyConfig):
        self.delta, self.eta, self.c = params.contact_displacement, params.contact_force_threshold, config
        self.speed = config.speed("contact", params.contact_speed)
        # below this the tip has passed every plate the bound allows: it is in the hole (default preset)
        self.floor = None if config.paper_exits else config.pose_error.entry_floor()

    def target(self, obs):
        goal = self.p0 - np.array([0.0, 0.0, self.delta])
        p, self._arrived = _interpolate(self.p0, goal, obs.t - self.t0, self.speed)
        return p, np.eye(3), np.asarray(self.c.k_max)

    def exit(self, obs):
        if self.floor is not None and obs.position[2] < self.floor:
            return "entered"
        if obs.force[2] > self.eta:
            return "contact"
        if self.c.paper_exits:              # eq. 5's only exit: the target x_enter - delta is held
            return None
        travel = self.delta / self.speed if self.speed > 0 else 0.0
        if obs.t - self.t0 > travel + self.c.contact_settle:
            return "no_contact"
        return None


class LissajousSearch(Primitive):
    name = "search"

    def __init__(self, params: PrimitiveParams, config: PolicyConfig | None = None):
        p, c = params, config or PolicyConfig()
        self.a_x, self.a_y = p.search_amplitude_x, p.search_amplitude_y
        self.f1, self.f2 = p.search_frequency, p.yaw_frequency
        self.gamma, self.zeta = p.search_depth, p.search_exit_depth
        self.k = p.search_stiffness
        self.phi = c.yaw_amplitude
        self.tracking = False             # the tip, not only the spring's end, follows the target (:meth:`narrow`)
        self.lag = np.zeros(2)
        self.slide_length = 0.0           # the slide toward the opening first (:meth:`narrow`)
        self.narrowed = False             # the narrow sweep of :meth:`narrow`, until :meth:`widen_if_due`
        self.cop: np.ndarray | None = None    # the latest centre of pressure from the tip, task frame (the policy's)
        self._goal: np.ndarray | None = None  # the sweep's point last tick (:meth:`track`)
        self.yaw = 0.0
        self.avoid: list = []          # xy where an insertion stalled (:mod:`.recovery`): not the opening

    def sweep(self, tau: float) -> np.ndarray:
        """Eq. 6's offset from the entry point after ``tau`` s of sweeping (x, y, and -gamma)."""
        w = 2 * math.pi * self.f1 * tau
        return np.array([self.a_x * math.sin(LISSAJOUS_A * w), self.a_y * math.sin(LISSAJOUS_B * w), -self.gamma])

    def yaw_sweep(self, tau: float) -> float:
        """Eq. 6's yaw, phi sin(2 pi n2/T tau)."""
        return self.phi * math.sin(2 * math.pi * self.f2 * tau)

    def narrow(self, reach: float, slide: float) -> None:
        """The search of a small pose error (default preset, :meth:`.error_bound.ErrorBound.overlaps`):
        first the slide toward the opening (:meth:`slide_target`, up to ``slide`` m), then eq. 6's
        sweep no wider than ``reach`` (at the sweep speed A f of the start's, up to
        ``MAX_SWEEP_FREQUENCY``), both pressed with ``LIGHT_PRESS`` and the target tracking
        the tip (:meth:`track`). Friction holds a pressed peg mu F_z / k_xy off its target: ~3 mm
        at the start's 5.5 N and 600 N/m, more than the whole error here, so a sweep as pressed
        and as narrow as that would not move the tip at all."""
        widest = max(self.a_x, self.a_y)
        self._wide = (self.a_x, self.a_y, self.f1, self.gamma)
        if 0 < reach < widest:
            self.a_x, self.a_y = min(self.a_x, reach), min(self.a_y, reach)
            self.f1 = min(self.f1 * widest / max(self.a_x, self.a_y), max(self.f1, MAX_SWEEP_FREQUENCY))
        self.gamma = min(self.gamma, LIGHT_PRESS / max(float(self.k[2]), 1e-9))
        self.tracking, self.slide_length, self.narrowed = True, float(slide), True

    def widen_if_due(self, sweep_time: float) -> bool:
        """After ``NARROW_SWEEPS`` of the narrow sweep's period without the opening, the start's own
        sweep (its amplitude, frequency and press; no tracking), from the start of its figure:
        True when it widened now (the caller restarts the sweep's clock)."""
        if not self.narrowed or sweep_time < NARROW_SWEEPS / max(self.f1, 1e-9):
            return False
        self.a_x, self.a_y, self.f1, self.gamma = self._wide
        self.tracking, self.narrowed, self.lag = False, False, np.zeros(2)
        return True

    def enter(self, obs):
        super().enter(obs)
        self._slid, self._slide_dir, self._slide_t, self._support = 0.0, None, obs.t, SupportDirection()
        self.sliding = self.slide_length > 0
        self._goal = None

    def felt(self, offset: np.ndarray | None) -> None:
        """Where the plate bears the face this tick: the centre of pressure from the tip (task frame), or None."""
        self.cop = None if offset is None else np.asarray(offset, dtype=float)

    def slide_target(self, obs: TaskObservation) -> np.ndarray | None:
        """The slide toward the opening, or None once it is over (then the sweep begins, its clock
        from there). Where the end face overlaps the opening, the plate bears it on the part
        outside it, so the centre of pressure lies away from the opening: the target moves from
        the entry point away from it (the direction re-read every tick) at ``SLIDE_SPEED``, up to
        ``slide_length``, and where the face comes over the opening the peg drops in."""
        if not self.sliding:
            return None
        dt, self._slide_t = obs.t - self._slide_t, obs.t
        self._support.add(self.cop)
        if self._support.toward_opening is not None:
            self._slide_dir = self._support.toward_opening
        if self._slide_dir is not None:
            self._slid = min(self.slide_length, self._slid + SLIDE_SPEED * dt)
        if self._slid >= self.slide_length - 1e-12 or \
                obs.t - self.t0 >= self.slide_length / SLIDE_SPEED + SLIDE_WAIT - 1e-9:
            self.sliding = False               # no drop (or no direction felt): the sweep, its clock from now
            self.t0 = obs.t
            return None
        goal = self.p0 - np.array([0.0, 0.0, self.gamma])
        if self._slide_dir is not None:
            goal[:2] += self._slide_dir * self._slid
        return goal

    def track(self, obs: TaskObservation, goal: np.ndarray, hold: bool = False) -> np.ndarray:
        """``goal`` (the sweep's point) moved by what holds the tip off it (the default preset):
        friction on the plate holds a pressed peg ``mu F_z / k_xy`` short of its target (~3 mm at
        5 N and 600 N/m, more than a tenth of the paper's error), so the xy target gains
        ``TRACKING_GAIN`` of the tip's last miss per tick, bounded by ``MAX_TRACKING_LAG``.
        ``hold``: keep the correction as it is (an engaged guided search stands still)."""
        if not self.tracking:
            return goal
        if not hold and self._goal is not None:
            miss = self._goal[:2] - obs.position[:2]
            self.lag = np.clip(self.lag + TRACKING_GAIN * miss, -MAX_TRACKING_LAG, MAX_TRACKING_LAG)
        self._goal = goal.copy()
        out = goal.copy()
        out[:2] += self.lag
        return out

    def target(self, obs):
        self._t_last = obs.t
        slide = self.slide_target(obs)
        if slide is None and self.widen_if_due(obs.t - self.t0):
            self.t0 = obs.t
        tau = obs.t - self.t0
        self.yaw = self.yaw_sweep(tau)
        return self.track(obs, self.p0 + self.sweep(tau) if slide is None else slide), rot_z(self.yaw), self.k

    def resume(self, obs: TaskObservation) -> None:
        """Go on sweeping from where the search last stood (after a recovery gave up, :mod:`.recovery`):
        the sweep's clock does not count the time away."""
        self.t0 += obs.t - self._t_last

    def exit(self, obs):
        if self.avoid and near(obs.position, self.avoid):
            return None
        return "hole_found" if self.p0[2] - obs.position[2] > self.zeta else None


def seat_window(task: Task) -> float:
    """How far from the task's depth (m) a still tip may read and be called seated (default preset).
    The task's success is the tip within ``success_tolerance`` of the seat in 3-D, and a peg in
    the hole may stand up to its ``clearance`` (diametral) off the axis, which the policy does not
    see; with the depth read to ``DEPTH_READ_MARGIN`` (the plate's fit), a call inside
    sqrt(tol^2 - clearance^2) - margin is a seat. (Measured: called at 1.8 mm short and 1 mm off the
    axis, 3 parallelogram jams of 100 fresh poses read as seats under the tolerance alone.)"""
    tol, play = task.success_tolerance, task.clearance
    return max(0.0, math.sqrt(max(0.0, tol * tol - play * play)) - DEPTH_READ_MARGIN)


class CompliantInsertion(Primitive):
    name = "insertion"

    def __init__(self, params: PrimitiveParams, task: Task, config: PolicyConfig):
        self.lam, self.k, self.task, self.c = params.insertion_depth, params.insertion_stiffness, task, config
        self.plate = PlateEstimate(np.zeros(3))   # set by the policy: what the search felt
        self.yaw = 0.0
        self.window = task.success_tolerance if config.paper_exits else seat_window(task)
        self.speed = config.speed("insertion", params.insertion_speed)

    def enter(self, obs):
        super().enter(obs)
        self._still_since = None
        self._last = (obs.t, obs.position[2])
        self.arrived = False

    def target(self, obs):
        goal = self.p0 - np.array([0.0, 0.0, self.lam])
        p, self.arrived = _interpolate(self.p0, goal, obs.t - self.t0, self.speed)
        return p, rot_z(self.yaw), self.k

    @property
    def current_yaw(self) -> float:
        """The yaw target (task frame) it last commanded."""
        return self.yaw

    def exit(self, obs):
        t_prev, z_prev = self._last
        self._last = (obs.t, obs.position[2])
        speed = (z_prev - obs.position[2]) / max(1e-9, obs.t - t_prev)
        if speed < self.c.seated_still_speed and \
                abs(self.plate.depth(obs.position) - self.task.depth) <= self.window:
            self._still_since = obs.t if self._still_since is None else self._still_since
            if obs.t - self._still_since >= self.c.seated_still_time - 1e-9:
                return "seated"
        else:
            self._still_since = None
        return None
