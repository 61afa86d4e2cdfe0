"""The simulated robot cell, in-process (no ROS): reset a trial, step torques at 1 kHz.

``reset(task, seed)`` returns only what the robot may know (:class:`TaskInfo`: the nominal hole
pose, geometry, success tolerance); the true, perturbed hole pose is available for evaluation
through :meth:`Simulator.true_hole_pose` and :meth:`Simulator.success`.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from primlafd_ros.core.skills.demonstrator import HandModel
from primlafd_ros.core.control.impedance import orientation_error
from primlafd_ros.core.robot.pose_error import Perturbation
from primlafd_ros.core.skills.retraction import start_pose
from primlafd_ros.core.robot.description import RobotDescription, resolve_robot
from primlafd_ros.core.tasks.library import START_OFFSET, Pose, Task, TaskLibrary
from primlafd_ros.core.transforms import quaternion_from_matrix
from primlafd_ros.sim import compiled_cycle
from primlafd_ros.sim.ft_sensor import ForceTorqueSensor
from primlafd_ros.sim.scene import SceneInfo, build_scene

DEFAULT_START_OFFSET = START_OFFSET


@dataclass(frozen=True)
class TaskInfo:
    """What the robot side knows about a trial (never the true hole pose)."""

    task: Task
    seed: int
    joint_names: tuple[str, ...]
    start_q: np.ndarray = field(repr=False)

    @property
    def nominal_hole_pose(self) -> Pose:
        return self.task.nominal_hole_pose


@dataclass
class RobotState:
    """One sample of the robot's sensors: what a driver publishes every 1 ms."""

    time: float
    q: np.ndarray
    qd: np.ndarray
    effort: np.ndarray        # torque applied this step (after limits)
    wrench: np.ndarray        # filtered contact wrench on the tool, sensor frame (ft_sensor.py)


class SimulationError(RuntimeError):
    """The physics went bad (NaN state) or a command was unusable."""


class _World:
    """One compiled task: model, data and the ids used every step."""

    def __init__(self, task: Task, description: RobotDescription):
        self.task = task
        self.scene: SceneInfo = build_scene(task, description)
        self.model = mujoco.MjModel.from_xml_string(self.scene.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        name = lambda kind, n: mujoco.mj_name2id(m, kind, n)  # noqa: E731
        self.tip_site = name(mujoco.mjtObj.mjOBJ_SITE, "peg_tip")
        self.sensor_site = name(mujoco.mjtObj.mjOBJ_SITE, "ft_sensor")
        self.hole_mocap = m.body_mocapid[name(mujoco.mjtObj.mjOBJ_BODY, "hole")]
        tool = name(mujoco.mjtObj.mjOBJ_BODY, "tool")
        self.tool_body = tool
        self.handle_body = name(mujoco.mjtObj.mjOBJ_BODY, "flange")     # where a teaching handle is held
        self.tool_mass = float(m.body_subtreemass[tool])
        self.torque_limit = m.actuator_ctrlrange[:, 1].copy()
        self.torque_min = -self.torque_limit
        self.nq = m.nq
        self.plate_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == name(mujoco.mjtObj.mjOBJ_BODY, "hole")]
        fs = name(mujoco.mjtObj.mjOBJ_SENSOR, "ft_force")
        ts = name(mujoco.mjtObj.mjOBJ_SENSOR, "ft_torque")
        if m.sensor_adr[ts] != m.sensor_adr[fs] + 3:
            raise SimulationError("the F/T sensor's force and torque must be adjacent in sensordata")
        self.ft_adr = slice(m.sensor_adr[fs], m.sensor_adr[fs] + 6)
        # tool centre of mass in the sensor frame (tool body frame == sensor site frame)
        mujoco.mj_forward(m, self.data)
        r = self.data.site_xmat[self.sensor_site].reshape(3, 3)
        self.tool_com = r.T @ (self.data.subtree_com[tool] - self.data.site_xpos[self.sensor_site])
        # views onto the MjData's memory, taken once (each attribute access builds a new view)
        d = self.data
        self.qpos, self.qvel, self.ctrl = d.qpos, d.qvel, d.ctrl
        self.ft_reading = d.sensordata[self.ft_adr]
        self.sensor_rotation = d.site_xmat[self.sensor_site].reshape(3, 3)
        self.address = (m._address, d._address)


class Simulator:
    """The insertion cell: a FANUC LR Mate 200iD with an ATI Mini45, a peg, a hole plate."""

    def __init__(self, library: TaskLibrary | None = None, perturbation: Perturbation | None = None,
                 start_offset: Pose = DEFAULT_START_OFFSET, description: RobotDescription | None = None):
        self.library = library or TaskLibrary.load()
        self.perturbation = perturbation or Perturbation()
        self.start_offset = start_offset
        self.description = description or resolve_robot()
        self.joint_names = self.description.joint_names
        d = self.description
        self.dt = float(d.control["timestep"])
        self._cutoff = float(d.ft_sensor["cutoff_hz"])
        self._worlds: dict[str, _World] = {}
        self._start_q: dict[str, np.ndarray] = {}
        self.world: _World | None = None
        self.info: TaskInfo | None = None
        self._true_hole = np.eye(4)
        self._delta = np.zeros(6)
        self._hand = None                 # (aim, HandModel) while the simulated person's hand pulls

    # ------------------------------------------------------------------ trial
    def world_for(self, task_name: str) -> _World:
        task = self.library[task_name]       # TaskError for an unknown task, before anything changes
        if task_name not in self._worlds:
            self._worlds[task_name] = _World(task, self.description)
        return self._worlds[task_name]

    def reset(self, task: str, seed: int, hole_error: bool = True) -> TaskInfo:
        """Start a new trial: arm at its start pose (brakes on), hole at a perturbed pose (at its
        nominal pose with ``hole_error=False``: a real cell's fixture, whose error is the estimate's)."""
        w = self.world_for(task)
        m, d = w.model, w.data
        mujoco.mj_resetData(m, d)          # also lets go of any hand (xfrc_applied = 0)
        self._hand = None
        self._delta = self.perturbation.sample(seed) if hole_error else np.zeros(6)
        self._true_hole = Perturbation.apply(w.task.nominal_hole_pose, self._delta)
        d.mocap_pos[w.hole_mocap] = self._true_hole[:3, 3]
        mujoco.mju_mat2Quat(d.mocap_quat[w.hole_mocap], self._true_hole[:3, :3].ravel())
        d.qpos[:] = self.start_q(task)
        self.world = w
        self._sensor = ForceTorqueSensor(w.tool_mass, w.tool_com, m.opt.gravity, self._cutoff, 1.0 / self.dt)
        self._hold_q = d.qpos.copy()
        fns = compiled_cycle.functions()      # the C cycle, or None: the Python path below
        self._compiled_step = None if fns is None else functools.partial(
            compiled_cycle.module().physics_step, fns["mj_step"], *w.address)
        self._brake(advance=False)
        self._sensor.reset(w.ft_reading, w.sensor_rotation)
        self.info = TaskInfo(task=w.task, seed=int(seed), joint_names=self.joint_names, start_q=d.qpos.copy())
        return self.info

    def apply_hand(self, force, torque=(0.0, 0.0, 0.0)) -> None:
        """A hand on the teaching handle (kinesthetic teaching): ``force`` (N) and ``torque``
        (N m) about the TCP, base frame. The handle sits on the flange, above the F/T sensor, as
        teaching handles are mounted, so the sensor reads the contact alone. It stays until
        changed, :meth:`release_hand` or the next :meth:`reset`; it replaces a :meth:`hold_hand`."""
        w = self._require()
        f, t = np.asarray(force, dtype=float), np.asarray(torque, dtype=float)
        if f.shape != (3,) or t.shape != (3,) or not (np.all(np.isfinite(f)) and np.all(np.isfinite(t))):
            raise SimulationError(f"a hand's force and torque must be 3 finite numbers each, got {force!r}, {torque!r}")
        self._hand = None
        self._put_hand(w, f, t)

    def hold_hand(self, aim, hand=None) -> None:
        """The simulated person's hand pulls the tool toward ``aim`` (a
        :class:`~..core.primitives.Command`: pose and the person's stiffness) every step, with the
        damping of ``hand`` (:class:`~..core.demonstrator.HandModel`), until :meth:`release_hand`."""
        self._require()
        values = np.r_[np.ravel(aim.position), np.ravel(aim.rotation), np.ravel(aim.stiffness)]
        if values.shape != (18,) or not np.all(np.isfinite(values)) or np.any(np.asarray(aim.stiffness) < 0):
            raise SimulationError("a hand's aim needs a finite position, rotation and 6 stiffnesses >= 0")
        self._hand = (aim, hand or HandModel())

    def release_hand(self) -> None:
        """The person lets go."""
        w = self._require()
        self._hand = None
        w.data.xfrc_applied[w.handle_body] = 0.0

    def _put_hand(self, w: _World, force: np.ndarray, torque: np.ndarray) -> None:
        d = w.data
        arm = d.site_xpos[w.tip_site] - d.xipos[w.handle_body]      # a wrench about the TCP, applied at the handle
        d.xfrc_applied[w.handle_body, :3] = force
        d.xfrc_applied[w.handle_body, 3:] = torque + np.cross(arm, force)

    def _pull_hand(self, w: _World) -> None:
        aim, hand = self._hand
        d = w.data
        velocity = np.empty(6)
        mujoco.mj_objectVelocity(w.model, d, mujoco.mjtObj.mjOBJ_SITE, w.tip_site, velocity, 0)
        force, torque = hand.wrench(aim, d.site_xpos[w.tip_site], d.site_xmat[w.tip_site].reshape(3, 3),
                                    np.r_[velocity[3:], velocity[:3]])
        self._put_hand(w, force, torque)

    def jam(self) -> None:
        """Fault injection for tests of a real cell's recovery: the peg is welded to the plate
        where it is now (a jam nothing frees) until the next :meth:`reset`."""
        w = self._require()
        m, d = w.model, w.data
        eq = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, "jam")
        b1, b2 = m.eq_obj1id[eq], m.eq_obj2id[eq]
        r1, r2 = d.xmat[b1].reshape(3, 3), d.xmat[b2].reshape(3, 3)
        rel_pos = r1.T @ (d.xpos[b2] - d.xpos[b1])          # body2 in body1's frame
        rel_quat = np.empty(4)
        mujoco.mju_mat2Quat(rel_quat, (r1.T @ r2).ravel())
        m.eq_data[eq, 0:3] = 0.0
        m.eq_data[eq, 3:6] = rel_pos
        m.eq_data[eq, 6:10] = rel_quat
        m.eq_data[eq, 10] = 1.0
        d.eq_active[eq] = 1

    def start_q(self, task: str) -> np.ndarray:
        """Joint angles of the start pose (nominal hole frame * start offset), by inverse kinematics."""
        if task not in self._start_q:
            w = self.world_for(task)
            target = start_pose(w.task.nominal_hole_pose.matrix(), self.start_offset)
            try:
                self._start_q[task] = solve_ik(w.model, w.tip_site, target, q0=self.description.home)
            except SimulationError as exc:
                raise SimulationError(f"task {task}: the start pose above its nominal hole (at "
                                      f"{np.round(target[:3, 3], 4).tolist()} m) is out of reach of the robot "
                                      f"{self.description.name} ({self.description.source}): {exc}") from None
        return self._start_q[task].copy()

    # ------------------------------------------------------------------ stepping
    def step(self, torques: np.ndarray | None) -> RobotState:
        """Advance 1 ms with joint ``torques`` (clipped to the motors' limits).

        ``None`` keeps the brakes on: the arm holds its pose and time advances.
        """
        w = self._require()
        if self._hand is not None:
            self._pull_hand(w)
        if torques is None:
            self._brake()
        else:
            tau = np.ascontiguousarray(torques, dtype=float)
            if tau.shape != (w.nq,):
                raise SimulationError(f"expected {w.nq} joint torques, got shape {tau.shape}")
            if self._compiled_step is not None:    # the same steps in one C call (compiled_cycle)
                status = self._compiled_step(tau, w.torque_min, w.torque_limit, w.ctrl, w.qpos, self._hold_q)
            else:
                status = self._physics_step(w, tau)
            if status == 1:
                raise SimulationError(f"joint torques must be finite, got {tau.tolist()}")
            if status == 2:
                raise SimulationError("simulation state became NaN; reset the trial")
        self._sensor.update(w.ft_reading, w.sensor_rotation)
        return self.state()

    def _physics_step(self, w: _World, tau: np.ndarray) -> int:
        """ctrl = clip(tau), mj_step, brake pose = the new pose; 1: tau not finite, 2: NaN state."""
        if not math.isfinite(float(tau.sum())):
            return 1
        np.maximum(tau, w.torque_min, out=w.ctrl)
        np.minimum(w.ctrl, w.torque_limit, out=w.ctrl)
        mujoco.mj_step(w.model, w.data)
        if not math.isfinite(float(w.qpos.sum())):
            return 2
        self._hold_q[:] = w.qpos
        return 0

    def state(self) -> RobotState:
        w = self._require()
        return RobotState(time=float(w.data.time), q=w.qpos.copy(), qd=w.qvel.copy(),
                          effort=w.ctrl.copy(), wrench=self._sensor.wrench.copy())

    def _brake(self, advance: bool = True) -> None:
        """Brakes: the arm's pose held, with exactly the torque that keeps it still."""
        w = self.world
        m, d = w.model, w.data
        d.qpos[:] = self._hold_q
        d.qvel[:] = 0.0
        d.ctrl[:] = 0.0
        d.qfrc_applied[:] = 0.0
        mujoco.mj_forward(m, d)
        d.qfrc_applied[:] = d.qfrc_bias
        mujoco.mj_forward(m, d)
        d.qfrc_applied[:] = 0.0
        if advance:
            d.time += self.dt

    def _require(self) -> _World:
        if self.world is None:
            raise SimulationError("no trial: call reset(task, seed) first")
        return self.world

    # ------------------------------------------------------------------ evaluation (ground truth)
    @property
    def time(self) -> float:
        return float(self._require().data.time)

    def true_hole_pose(self) -> np.ndarray:
        """The trial's true hole pose (4x4, base frame). For evaluation only."""
        return self._true_hole.copy()

    def hole_perturbation(self) -> np.ndarray:
        return self._delta.copy()

    def tip_pose(self) -> np.ndarray:
        """Peg-tip pose in the base frame (4x4), ground truth."""
        w = self._require()
        t = np.eye(4)
        t[:3, :3] = w.data.site_xmat[w.tip_site].reshape(3, 3)
        t[:3, 3] = w.data.site_xpos[w.tip_site]
        return t

    def tip_in_true_hole(self) -> np.ndarray:
        """Peg-tip position in the true hole frame."""
        h = self._true_hole
        return h[:3, :3].T @ (self.tip_pose()[:3, 3] - h[:3, 3])

    def success(self) -> bool:
        """The task's success condition, evaluated against the true hole pose."""
        return self._require().task.is_seated(self.tip_in_true_hole())

    def ground_truth(self) -> dict:
        """What only a simulation knows, for evaluation (JSON-ready): seated in the true hole, the
        time, the tip in the true hole frame, the true hole pose."""
        hole = self.true_hole_pose()
        return {"success": self.success(), "time": self.time, "tip_in_hole": self.tip_in_true_hole().tolist(),
                "hole_xyz": hole[:3, 3].tolist(), "hole_quaternion": quaternion_from_matrix(hole[:3, :3]).tolist()}


def solve_ik(model: mujoco.MjModel, site: int, target: np.ndarray, q0: np.ndarray | None = None,
             iterations: int = 300, tol: float = 1e-9) -> np.ndarray:
    """Damped least-squares inverse kinematics of ``site`` to the 4x4 ``target`` pose."""
    d = mujoco.MjData(model)
    lo, hi = model.jnt_range[:, 0], model.jnt_range[:, 1]
    d.qpos[:] = q0 if q0 is not None else np.radians([0, 20, 20, 0, 60, 0])
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    err = np.zeros(6)
    for _ in range(iterations):
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        r = d.site_xmat[site].reshape(3, 3)
        err[:3] = target[:3, 3] - d.site_xpos[site]
        err[3:] = -orientation_error(r, target[:3, :3])
        if err @ err < tol:
            break
        mujoco.mj_jacSite(model, d, jp, jr, site)
        j = np.vstack([jp, jr])
        dq = j.T @ np.linalg.solve(j @ j.T + 1e-6 * np.eye(6), err)
        d.qpos[:] = np.clip(d.qpos + dq, lo, hi)
    else:
        raise SimulationError(f"start pose out of reach (residual {np.linalg.norm(err):.3g})")
    q = d.qpos.copy()
    # a joint beyond half a turn turned back by a full one where its range allows (the same pose)
    q = np.where((q > np.pi) & (q - 2 * np.pi >= lo), q - 2 * np.pi, q)
    return np.where((q < -np.pi) & (q + 2 * np.pi <= hi), q + 2 * np.pi, q)


__all__ = ["Simulator", "TaskInfo", "RobotState", "SimulationError", "solve_ik"]
