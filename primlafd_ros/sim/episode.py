"""One insertion episode, in-process: Simulator + impedance controller + primitive policy.

The very objects the ROS nodes wrap (``core.impedance.SupervisedController``,
``core.policy.InsertionPolicy``, ``sim.arm_model.MujocoArmModel``), called in one loop with no
DDS: the controller at 1 kHz on every joint state, the policy at 10 Hz on sim time.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from primlafd_ros.control.compiled_law import make_controller
from primlafd_ros.core.control.impedance import Target
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.policy import InsertionPolicy
from primlafd_ros.core.skills.primitives import Observation, PolicyConfig
from primlafd_ros.core.robot.description import RobotDescription
from primlafd_ros.core.robot.pose_error import Perturbation
from primlafd_ros.core.control.safety import WRENCH_FAULT, SafetyLimits
from primlafd_ros.core.robot.sensor_mounting import sensor_mounting
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.transforms import matrix_from_quaternion, quaternion_from_matrix
from primlafd_ros.sim.arm_model import MujocoArmModel
from primlafd_ros.sim.simulator import RobotState, Simulator


@dataclass
class Trajectory:
    """The episode at the policy's 10 Hz: time, TCP pose in the true hole frame, wrench, primitive."""

    time: list = field(default_factory=list)
    position: list = field(default_factory=list)     # TCP position in the hole frame, m
    quaternion: list = field(default_factory=list)   # TCP orientation in the hole frame, wxyz
    wrench: list = field(default_factory=list)       # sensor frame, N / N m
    primitive: list = field(default_factory=list)

    def append(self, t: float, hole: np.ndarray, state_pose: tuple, wrench: np.ndarray, primitive: str):
        p, r = state_pose
        rh, ph = hole[:3, :3], hole[:3, 3]
        q = quaternion_from_matrix(rh.T @ r)
        self.time.append(float(t))
        self.position.append((rh.T @ (p - ph)).tolist())
        self.quaternion.append(q.tolist())
        self.wrench.append(np.asarray(wrench, dtype=float).tolist())
        self.primitive.append(primitive)

    def __len__(self) -> int:
        return len(self.time)

    def rotations(self) -> np.ndarray:
        return np.array([matrix_from_quaternion(q) for q in self.quaternion])


@dataclass
class EpisodeResult:
    task: str
    seed: int
    success: bool            # ground truth: the peg seated in the true hole at the end
    duration_s: float        # sim time from the start to the end of the episode
    termination: str         # why the policy ended: seated | no_contact | time_limit | ...
    primitives: list         # [{name, t_enter, t_exit, reason}]
    wall_s: float
    sim_s: float
    trajectory: Trajectory = field(repr=False, default_factory=Trajectory)
    final_tip_in_hole: list = field(default_factory=list)
    safety: dict = field(default_factory=dict)   # how often each safety limit acted; the wrench limit's detail

    @property
    def rtf(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")

    def summary(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if k != "trajectory"}
        d["rtf"] = round(self.rtf, 2)
        d["duration_s"] = round(self.duration_s, 3)
        d["wall_s"] = round(self.wall_s, 3)
        return d


class EpisodeRunner:
    """Runs episodes on one Simulator, keeping compiled worlds and arm models between them."""

    def __init__(self, sim: Simulator | None = None, config: PolicyConfig | None = None,
                 limits: SafetyLimits | None = SafetyLimits()):
        self.config = config or PolicyConfig()
        # the trials' hole-pose error is the bound the policy is told (``--pose-error``)
        self.sim = sim or Simulator(perturbation=Perturbation.of(self.config.pose_error))
        self.limits = limits       # the cell's safety limits (None: none, for benchmarks of the bare law)
        self._arms: dict[str, MujocoArmModel] = {}

    def arm(self, task: str) -> MujocoArmModel:
        """The controller's model of the arm: from the robot description and the tool, as on a
        real cell (the same numbers as the simulated scene's arm, bit for bit: test_robot.py)."""
        if task not in self._arms:
            self._arms[task] = MujocoArmModel.for_task(self.sim.world_for(task).task, self.sim.description)
        return self._arms[task]

    def run(self, task: str, params: PrimitiveParams | None, seed: int, record: bool = True,
            on_step=None, skill=None, hand=None) -> EpisodeResult:
        """One episode. ``on_step(state, arm_state, command, active)`` is called every 1 ms step
        (``command`` only on the policy's 10 Hz ticks, else None): a hook for recording; if it has
        ``begin(true_hole_pose)``, that is called once after the reset.
        ``skill(task_info, true_hole_pose)`` may supply another skill than the primitive policy
        with the same ``step`` interface (the simulated demonstrator). With ``hand`` (a
        :class:`~.core.demonstrator.HandModel`) the skill's commands are where a hand pulls the
        tool, with the controller in teach mode (kinesthetic teaching), not controller targets."""
        sim, cfg = self.sim, self.config
        info = sim.reset(task, seed)
        arm = self.arm(task)
        controller = make_controller(sim.world.torque_limit, limits=self.limits,
                                     frame=info.task.nominal_hole_pose.matrix())
        policy = skill(info, sim.true_hole_pose()) if skill else InsertionPolicy(
            params, info.task, cfg, sensor=sensor_mounting(info.task, sim.description))
        hole = sim.true_hole_pose()
        if hasattr(on_step, "begin"):
            on_step.begin(hole)
        traj = Trajectory()
        every = int(round(1.0 / (cfg.rate * sim.dt)))
        max_steps = int(round((cfg.time_limit + 1.0) / sim.dt))
        state: RobotState = sim.state()
        t_wall = time.perf_counter()
        t0 = state.time
        termination = None
        ended = None                     # when the wrench limit ended the episode (then backing off)
        if hand is not None:
            controller.teach(True)
        for k in range(max_steps):
            arm_state = arm.state(state.q, state.qd)
            cmd = None
            if ended is None and k % every == 0:
                cmd = policy.step(Observation(arm_state.position, arm_state.rotation, state.wrench), state.time)
                if record:
                    traj.append(state.time, hole, (arm_state.position, arm_state.rotation), state.wrench, policy.active)
                if policy.done:
                    termination = policy.termination
                    break
                if hand is None:
                    controller.set_target(Target(cmd.position, cmd.rotation), cmd.stiffness, state.time)
                else:                        # the hand pulls every step, toward the person's latest aim
                    sim.hold_hand(cmd, hand)
            if on_step is not None:
                on_step(state, arm_state, cmd, policy.active)
            tau = controller.command(arm_state, state.time, state.wrench)
            if tau is None:
                termination = f"fault: {controller.fault}"
                break
            if controller.limit is not None and ended is None:
                # the controller backs off and holds; the policy's episode ends with the fault
                termination, ended = f"fault: {WRENCH_FAULT}", state.time
                if hasattr(policy, "abort"):
                    policy.abort(termination, state.time)
            if ended is not None and state.time - ended >= self.limits.hold_time - 1e-9:
                break
            state = sim.step(tau)
        else:
            termination = "time_limit"
        wall = time.perf_counter() - t_wall
        end = ended if ended is not None else state.time
        safety = dict(controller.counts, **({"detail": controller.limit_detail} if ended is not None else {}))
        return EpisodeResult(task=task, seed=int(seed), success=sim.success() and ended is None, duration_s=end - t0,
                             termination=termination or "time_limit",
                             primitives=[asdict(r) for r in getattr(policy, "records", [])], wall_s=wall,
                             sim_s=state.time - t0,
                             trajectory=traj, final_tip_in_hole=sim.tip_in_true_hole().tolist(), safety=safety)


def run_episode(task: str, params: PrimitiveParams, seed: int, sim: Simulator | None = None,
                config: PolicyConfig | None = None) -> EpisodeResult:
    """``run_episode(task, params, seed) -> EpisodeResult`` (a one-off runner)."""
    return EpisodeRunner(sim, config).run(task, params, seed)


_RUNNERS: dict = {}


def worker_runner(tasks_file=None, robot: RobotDescription | None = None,
                  policy: PolicyConfig | None = None) -> EpisodeRunner:
    """One runner per (task library, robot description, policy settings) in this process, kept
    between jobs (a worker process is handed the description; its file names it). ``policy``: the
    primitives' fixed settings (the episode's time limit, which exits end a primitive, the
    pose-error bound: also the simulated trials' error); default :class:`PolicyConfig`."""
    policy = policy or PolicyConfig()
    key = (tasks_file, None if robot is None else robot.source, policy)
    if key not in _RUNNERS:
        _RUNNERS[key] = EpisodeRunner(Simulator(TaskLibrary.load(tasks_file), description=robot,
                                                perturbation=Perturbation.of(policy.pose_error)), policy)
    return _RUNNERS[key]
