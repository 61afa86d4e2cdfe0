"""The default preset's primitives that feel with the wrist's torque while they run (their
parameters extend Table 1, :data:`.params.EXTENSION`; at 0 they are eq. 6 and eq. 7 of
:mod:`.primitives`).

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
"""
from __future__ import annotations

import math

import numpy as np

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.plate import PlateEstimate
from primlafd_ros.core.skills.primitives import (SLIDE_SPEED, CompliantInsertion, LissajousSearch, PolicyConfig,
                                                 SupportDirection, TaskObservation, near, rot_z)
from primlafd_ros.core.tasks.library import Task
from primlafd_ros.core.transforms import axis_angle

ENGAGE_RELEASE_TIME = 0.5             # s: an engagement whose dip has gone lasts at least this long
RIGHTING_TIME = 1.0                   # s: an engaged guided search rights the tilted peg over this long
MAX_CENTRING = 0.003                  # m: how far an engaged search moves toward the opening
MAX_ALIGNMENT = math.radians(12.0)    # the torque-following correction: the yaw error (6 deg) + phi
DEFAULT_LEAD = np.array([0.0, -1.0])  # the leading edge's direction when the touch gives no centre of pressure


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

    def __init__(self, params: PrimitiveParams, outline: np.ndarray, config: PolicyConfig | None = None):
        super().__init__(params, config)
        self.dip, self.dwell, self.gain = params.search_dip_depth, params.search_dwell_time, params.alignment_gain
        self.lead_depth, self.outline = params.search_lead_depth, np.asarray(outline, dtype=float)
        self.plate: PlateEstimate | None = None
        self.lead = DEFAULT_LEAD
        self.centres = config is not None and not config.paper_exits
        self._centre, self._c_support = np.zeros(2), SupportDirection()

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
        dipped = self.dwell > 0 and self.depth(obs) > self.dip and not (self.avoid and near(obs.position, self.avoid))
        if not self.engaged:
            if dipped:
                self._engaged_at, self._centre, self._c_support = obs.t, np.zeros(2), SupportDirection()
                self.engagements.append({"t": round(obs.t, 3), "x": float(obs.position[0]), "y": float(obs.position[1]),
                                         "depth": round(self.depth(obs), 6)})
        elif obs.t - self._engaged_at >= self.dwell - 1e-9 or \
                (not dipped and obs.t - self._engaged_at >= ENGAGE_RELEASE_TIME - 1e-9):
            self.engagements[-1]["released"] = round(obs.t, 3)
            self._engaged_at = None

    def target(self, obs):
        self.update(obs)
        dt, self._last_t = obs.t - self._last_t, obs.t
        slide = None if self.engaged else self.slide_target(obs)
        if slide is not None:                   # upright while it slides toward the opening
            self.tilt = 0.0
            self.yaw = self.yaw_sweep(obs.t - self.t0)
            return self.track(obs, slide), rot_z(self.yaw), self.k
        if not self.engaged:
            self._sweep_t += dt
            if self.widen_if_due(self._sweep_t):
                self._sweep_t = 0.0
        centre = np.zeros(3)
        if self.engaged:
            self.yaw_offset = follow_torque(self.yaw_offset, obs.torque, self.k, self.gain, axes=(2,))
            self.tilt = self.max_tilt * max(0.0, 1.0 - (obs.t - self._engaged_at) / RIGHTING_TIME)
            centre[:2] = self.centring(obs, dt)
        else:
            self.tilt = self.max_tilt
        self.yaw = self.yaw_sweep(obs.t - self.t0) + self.yaw_offset[2]
        goal = self.track(obs, self.p0 + self.sweep(self._sweep_t) + centre,
                          hold=self.engaged and not self.centres)
        return goal, axis_angle(self.tilt_axis, self.tilt) @ rot_z(self.yaw), self.k

    def centring(self, obs: TaskObservation, dt: float) -> np.ndarray:
        """The engaged search's move toward the opening (default preset, ``centres``): the lead
        edge hangs over the opening and the plate bears the face on the part outside it, so the
        xy target moves away from the centre of pressure (averaged, re-read every tick) at
        ``SLIDE_SPEED``, up to ``MAX_CENTRING`` from where it engaged; 0 on the paper's."""
        if not self.centres:
            return np.zeros(2)
        self._c_support.add(self.cop)
        toward = self._c_support.toward_opening
        if toward is not None:
            self._centre = self._centre + toward * SLIDE_SPEED * dt
            n = float(np.linalg.norm(self._centre))
            if n > MAX_CENTRING:
                self._centre *= MAX_CENTRING / n
        return self._centre

    def resume(self, obs: TaskObservation) -> None:
        """Go on from the sweep point where it stopped (a recovery gave up, :mod:`.recovery`),
        tilted again: an engagement still open ends there."""
        if self.engaged:
            self.engagements[-1]["released"] = round(obs.t, 3)
            self._engaged_at = None
        self._last_t = obs.t

    def exit(self, obs):
        return super().exit(obs) if self.upright else None

    def detail(self) -> dict:
        out = {"lead": [round(float(v), 4) for v in self.lead], "tilt_deg": round(math.degrees(self.max_tilt), 3),
               "engagements": self.engagements}
        if self.slide_length > 0:          # the slide toward the opening (a small error's search)
            out["slid_mm"] = round(self._slid * 1e3, 3)
        return out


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

    @property
    def current_yaw(self) -> float:
        return self.yaw + float(self.offset[2])

    def detail(self) -> dict:
        return {"yaw_alignment_deg": round(math.degrees(self.offset[2]), 3)}
