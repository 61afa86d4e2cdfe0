"""The insertion policy of paper §3.2: the state machine of the four motion primitives
(:mod:`.primitives`, and the default preset's :mod:`.guided`), run at 10 Hz:
``step(observation, t) -> Command`` and records why each primitive
ended (:class:`PrimitiveRecord`). The episode also ends on a time limit, or when a primitive
cannot finish (no contact within delta, alignment not reached).
"""
from __future__ import annotations

import numpy as np
from shapely.geometry import Point, Polygon

from primlafd_ros.core.skills.guided import AligningInsertion, GuidedSearch
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.plate import PlateEstimate, center_of_pressure
from primlafd_ros.core.skills.primitives import (
    FACE_MARGIN,
    Command,
    CompliantInsertion,
    FreeSpaceAlignment,
    LissajousSearch,
    MoveUntilContact,
    Observation,
    PolicyConfig,
    PrimitiveRecord,
    TaskObservation,
)
from primlafd_ros.core.skills.recovery import Recovery, StallDetector
from primlafd_ros.core.robot.sensor_mounting import SensorMounting
from primlafd_ros.core.tasks.library import Task


class InsertionPolicy:
    """The primitive state machine; ``step(observation, t) -> Command`` at 10 Hz."""

    SEQUENCE = ("alignment", "contact", "search", "insertion")
    #: which primitive an exit hands to (any other exit ends the episode); ``stalled``,
    #: ``retry`` and ``search_again`` only with the recovery on (:mod:`.recovery`)
    #: ``entered`` (the default preset): the move until contact passed below every plate the
    #: pose-error bound allows without feeling one, so the peg is in the hole (:mod:`.error_bound`)
    NEXT = {"aligned": "contact", "contact": "search", "entered": "insertion", "hole_found": "insertion",
            "stalled": "recovery", "retry": "insertion", "search_again": "search"}

    def __init__(self, params: PrimitiveParams, task: Task, config: PolicyConfig | None = None, *,
                 sensor: SensorMounting, hole_pose: np.ndarray | None = None):
        self.params, self.task, self.config = params, task, config or PolicyConfig()
        # the robot knows only the nominal pose, or an estimate of it (a real cell's pose estimator)
        self.hole = task.nominal_hole_pose.matrix() if hole_pose is None else np.asarray(hole_pose, dtype=float)
        self.sensor = sensor       # the F/T sensor in the TCP frame (the robot's description)
        # the peg's end face, tip frame (a corner touching can read just outside it)
        self._face = Polygon(task.peg).convex_hull.buffer(FACE_MARGIN)
        self._face_inradius = float(Polygon(task.peg).exterior.distance(Point(0.0, 0.0)))
        self._radius = float(np.max(np.linalg.norm(np.asarray(task.peg), axis=1)))
        self.reset()

    def reset(self) -> None:
        c, p = self.config, self.params
        # the extension's parameters at 0 are the paper's primitives, eq. 6-7, exactly
        search = GuidedSearch(p, self.task.peg, c) if p.search_dwell_time > 0 else LissajousSearch(p, c)
        insertion = AligningInsertion(p, self.task, c) if p.alignment_gain > 0 else CompliantInsertion(p, self.task, c)
        if not c.paper_exits and c.pose_error.overlaps(self._radius, self._face_inradius):
            search.narrow(c.pose_error.search_reach(), c.pose_error.slide_length())
        self.primitives = {"alignment": FreeSpaceAlignment(c, self._radius), "contact": MoveUntilContact(p, c),
                           "search": search, "insertion": insertion}
        self.recovering = p.stall_time > 0
        if self.recovering:
            self.primitives["recovery"] = Recovery(p, c)
            self._stall: StallDetector | None = None
        self.current: str | None = None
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
        if self.current is None:
            return "idle"
        name = self.current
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

    def _enter(self, name: str, tobs: TaskObservation) -> None:
        # a recovery that gave up goes back to the sweep where it stopped; after an entry that
        # never touched the plate (``entered``) there is none yet: the search begins there
        resumed = name == "search" and self.current == "recovery" and any(r.name == "search" for r in self.records)
        self.current = name
        prim = self.primitives[name]
        if resumed:                        # a recovery that gave up: the sweep goes on where it stopped
            prim.resume(tobs)
        else:
            if name == "recovery":
                prim.plate, prim.base_yaw = self.plate, self.primitives["insertion"].current_yaw
                self.primitives["search"].avoid.append(tobs.position[:2].copy())
            prim.enter(tobs)
        if prim.name == "search" and not resumed:   # the search begins where the peg touched the plate
            self.plate = PlateEstimate(tobs.position, max(prim.a_x, prim.a_y), self.config.max_slope)
            if isinstance(prim, GuidedSearch):
                prim.plate = self.plate
                cop = None if tobs.torque is None else center_of_pressure(tobs.position, tobs.rotation, tobs.force,
                                                                          tobs.torque, self._face)
                if cop is not None:            # the edge that touched first leads (tip frame)
                    prim.set_lead((tobs.rotation.T @ (cop - tobs.position))[:2])
        if prim.name == "insertion":
            if self.records[-1].reason == "entered":
                # in the hole without touching the plate: depth from the lowest its origin can be
                self.plate = PlateEstimate(self.config.pose_error.seat_reference(), 0.0, self.config.max_slope)
                prim.plate, prim.yaw = self.plate, 0.0
            else:
                came_from = self.primitives["recovery"] if self.records[-1].name == "recovery" \
                    else self.primitives["search"]
                prim.plate, prim.yaw = self.plate, came_from.yaw
            if self.recovering:
                self._stall = StallDetector(self.params.stall_time)
        self.records.append(PrimitiveRecord(prim.name, tobs.t))

    def _close(self, reason: str, t: float) -> None:
        rec = self.records[-1]
        rec.t_exit, rec.reason = t, reason
        prim = self.primitives[self.current]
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
            self._enter(self.SEQUENCE[0], tobs)
        if not self.done:
            prim = self.primitives[self.current]
            if prim.name == "search" and tobs.torque is not None:    # the end face on the plate
                cop = center_of_pressure(tobs.position, tobs.rotation, tobs.force, tobs.torque, self._face)
                self.plate.add(cop, tobs.position)
                prim.felt(None if cop is None else cop - tobs.position)
            reason = prim.exit(tobs)
            if reason is None and prim.name == "insertion" and self.recovering:
                reason = self._stalled(prim, tobs)
            if reason is not None:
                self._close(reason, t)
                if reason in self.NEXT:
                    self._enter(self.NEXT[reason], tobs)
                else:
                    self._finish(reason, t)
            if not self.done and t - self.t_start >= self.config.time_limit - 1e-9:
                self._finish("time_limit", t)
        if self.done and self.last_command is not None:
            return self.last_command                   # hold the last target
        prim = self.primitives[self.current]
        p, r, k = prim.target(tobs)
        r_h, p_h = self.hole[:3, :3], self.hole[:3, 3]
        self.last_command = Command(position=r_h @ p + p_h, rotation=r_h @ r, stiffness=np.asarray(k, dtype=float))
        return self.last_command

    def _stalled(self, insertion: CompliantInsertion, tobs: TaskObservation) -> str | None:
        """``stalled`` when the insertion has stopped gaining depth while pressing (:mod:`.recovery`)."""
        depth = self.plate.depth(tobs.position) if self.plate is not None else 0.0
        at_depth = abs(depth - self.task.depth) <= self.task.success_tolerance
        return "stalled" if self._stall.update(tobs.t, depth, insertion.arrived, at_depth) else None

    def elapsed(self, t: float) -> float:
        return 0.0 if self.t_start is None else t - self.t_start
