"""Benchmark of the bare physics: ``mj_step`` of a task's scene with the peg sliding on the plate.

The sliding motion is produced once with the impedance controller (the peg pressed on the plate
with ~5 N, circling the hole at 4 mm radius so it straddles the rim and cannot drop in); its
torques are recorded and then replayed open-loop from the same initial state, so the timed loop
is ``mj_step`` alone on exactly the contact situation of a search.
"""
from __future__ import annotations

import math
import statistics
import time

import mujoco
import numpy as np

from primlafd_ros.control.compiled_law import make_controller
from primlafd_ros.core.control.impedance import ImpedanceController, Target
from primlafd_ros.core.robot.pose_error import Perturbation
from primlafd_ros.sim.arm_model import MujocoArmModel
from primlafd_ros.sim.simulator import Simulator, solve_ik

SLIDE_STIFFNESS = np.array([2000.0, 2000.0, 500.0, 40.0, 40.0, 40.0])


def sliding_torques(sim: Simulator, task: str, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Initial joint state and the torque sequence of a peg sliding on the plate around the hole."""
    info = sim.reset(task, 0)
    w = sim.world
    hole = sim.true_hole_pose()
    radius = 0.004
    start = hole.copy()
    start[:3, 3] = hole[:3, :3] @ np.array([radius, 0.0, 0.0005]) + hole[:3, 3]
    q0 = solve_ik(w.model, w.tip_site, start, info.start_q)
    w.data.qpos[:] = q0
    mujoco.mj_forward(w.model, w.data)
    arm = MujocoArmModel(w.model)
    ctl = ImpedanceController(SLIDE_STIFFNESS, w.torque_limit)
    n = int(round(seconds / sim.dt))
    taus = np.zeros((n, w.nq))
    qpos0, qvel0 = w.data.qpos.copy(), w.data.qvel.copy()
    for i in range(n):
        a = 2 * math.pi * 0.5 * i * sim.dt          # one turn every 2 s
        p = np.array([radius * math.cos(a), radius * math.sin(a), -0.01])   # 10 mm into the plate: ~5 N
        tgt = Target(hole[:3, :3] @ p + hole[:3, 3], hole[:3, :3])
        taus[i] = ctl.update(arm.state(w.data.qpos, w.data.qvel), tgt, SLIDE_STIFFNESS)
        w.data.ctrl[:] = taus[i]
        mujoco.mj_step(w.model, w.data)
    return np.concatenate([qpos0, qvel0]), taus


def bare_physics_rate(task: str, seconds: float = 2.0, repeats: int = 3, sim: Simulator | None = None) -> dict:
    """Median steps/s of ``mj_step`` replaying the sliding torques (no controller, no sensors)."""
    sim = sim or Simulator(perturbation=Perturbation(0.0, 0.0))
    x0, taus = sliding_torques(sim, task, seconds)
    w = sim.world
    m, d = w.model, w.data
    rates, contacts = [], []
    for _ in range(repeats):
        mujoco.mj_resetData(m, d)
        d.mocap_pos[:], d.mocap_quat[:] = sim.true_hole_pose()[:3, 3], _quat(sim.true_hole_pose())
        d.qpos[:], d.qvel[:] = x0[:m.nq], x0[m.nq:]
        ncon = 0
        t0 = time.perf_counter()
        for tau in taus:
            d.ctrl[:] = tau
            mujoco.mj_step(m, d)
            ncon += d.ncon
        rates.append(len(taus) / (time.perf_counter() - t0))
        contacts.append(ncon / len(taus))
    tip = sim.tip_in_true_hole()
    return {"task": task, "pieces": len(w.scene.plate_pieces), "peg_pieces": len(w.scene.peg_pieces),
            "steps_per_s": round(statistics.median(rates)), "steps_per_s_all": [round(r) for r in rates],
            "mean_contacts": round(statistics.mean(contacts), 2), "sim_seconds": seconds,
            "final_tip_z_mm": round(float(tip[2]) * 1e3, 2)}


def _quat(t: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, t[:3, :3].ravel())
    return q


def controller_cost(task: str, seconds: float = 2.0, sim: Simulator | None = None) -> dict:
    """Per-step cost of the controller (arm model + impedance law) next to bare ``mj_step``, on
    the same states: the sliding trajectory's torques are replayed; at each state the controller
    is evaluated (and timed) but the replayed torque is applied, so both see identical physics."""
    sim = sim or Simulator(perturbation=Perturbation(0.0, 0.0))
    x0, taus = sliding_torques(sim, task, seconds)
    w = sim.world
    m, d = w.model, w.data
    arm = MujocoArmModel(m)
    ctl = make_controller(w.torque_limit)
    hole = sim.true_hole_pose()
    target = Target(hole[:3, 3].copy(), hole[:3, :3].copy())
    mujoco.mj_resetData(m, d)
    d.mocap_pos[:], d.mocap_quat[:] = hole[:3, 3], _quat(hole)
    d.qpos[:], d.qvel[:] = x0[:m.nq], x0[m.nq:]
    t_ctl, t_step = np.empty(len(taus)), np.empty(len(taus))
    clock = time.perf_counter
    for i, tau in enumerate(taus):
        if i % 100 == 0:                       # the policy's 10 Hz
            ctl.set_target(target, SLIDE_STIFFNESS, i * sim.dt)
        t0 = clock()
        ctl.command(arm.state(d.qpos, d.qvel), i * sim.dt)
        t1 = clock()
        d.ctrl[:] = tau
        mujoco.mj_step(m, d)
        t2 = clock()
        t_ctl[i], t_step[i] = t1 - t0, t2 - t1
    # medians per step: a step that another process preempted does not move them (shared machines)
    c, p = float(np.median(t_ctl)), float(np.median(t_step))
    return {"task": task, "controller_us": round(1e6 * c, 1), "mj_step_us": round(1e6 * p, 1),
            "ratio": round(c / p, 2), "controller_us_mean": round(1e6 * float(t_ctl.mean()), 1),
            "mj_step_us_mean": round(1e6 * float(t_step.mean()), 1)}


def episode_physics_cap(task: str, params, seed: int, runner) -> dict:
    """The most real time an episode could run at on this machine: the episode is run once, the
    physics state before every 1 ms step (qpos, qvel, warm start) and the torque then applied are
    kept, and each step is replayed through ``mj_step`` alone from that state and timed. The
    episode's simulated time over the summed ``mj_step`` time is the real-time factor of a
    controller, sensor chain and policy that cost nothing. ``runner`` is an
    :class:`~primlafd_ros.sim.episode.EpisodeRunner` (the composition lives above ``sim/``)."""
    w = runner.sim.world_for(task)
    m, d = w.model, w.data
    before, applied = [], []

    def keep(state, arm_state, command, active):
        applied.append(state.effort.copy())          # the torque the previous step applied
        before.append((d.qpos.copy(), d.qvel.copy(), d.qacc_warmstart.copy()))

    result = runner.run(task, params, seed, record=False, on_step=keep)
    clock = time.perf_counter
    total, deviation = 0.0, 0.0
    n = len(before) - 1
    for i in range(n):
        qpos, qvel, warm = before[i]
        d.qpos[:], d.qvel[:], d.qacc_warmstart[:] = qpos, qvel, warm
        d.ctrl[:] = applied[i + 1]
        t0 = clock()
        mujoco.mj_step(m, d)
        total += clock() - t0
        deviation = max(deviation, float(np.abs(d.qpos - before[i + 1][0]).max()))
    return {"task": task, "seed": int(seed), "episode_rtf": round(result.rtf, 2),
            "physics_cap_rtf": round(n * runner.sim.dt / total, 2), "mj_step_us_per_step": round(1e6 * total / n, 1),
            # the replay is the episode's own physics: every replayed step lands on the next kept state
            "replay_max_qpos_deviation": deviation}
