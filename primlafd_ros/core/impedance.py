"""Cartesian impedance control, paper eq. 2:

    F = -K (x - x_d) - D xdot,    tau = J(q)^T F + g(q)

with K = diag(K_x, K_y, K_z, K_roll, K_pitch, K_yaw), the orientation error on SO(3) (log map),
and D critically damped for the current K and the arm's task-space inertia
Lambda = (J M^-1 J^T)^-1: D_i = 2 sqrt(K_i Lambda_ii). Pure numpy; the arm's kinematics and
dynamics arrive in :class:`ArmState` from whichever model the robot side uses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class ArmState:
    """What the controller needs each cycle, all in the robot base frame."""

    q: np.ndarray              # joint angles (n,)
    qd: np.ndarray             # joint velocities (n,)
    position: np.ndarray       # tool-centre-point position (3,)
    rotation: np.ndarray       # tool-centre-point orientation (3, 3)
    jacobian: np.ndarray       # geometric Jacobian of the TCP, [linear; angular] (6, n)
    gravity: np.ndarray        # joint torques that hold the arm against gravity, g(q) (n,)
    mass_matrix: np.ndarray    # joint-space inertia M(q) (n, n)


@dataclass(frozen=True)
class Target:
    position: np.ndarray       # (3,)
    rotation: np.ndarray       # (3, 3)


def orientation_error(rotation: np.ndarray, target: np.ndarray) -> np.ndarray:
    """log(R R_d^T) as an axis-angle vector in the base frame: the 'x - x_d' of orientation."""
    e = rotation @ target.T
    c = max(-1.0, min(1.0, (e[0, 0] + e[1, 1] + e[2, 2] - 1.0) / 2.0))
    angle = math.acos(c)
    v = np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    if angle < 1e-7:
        return 0.5 * v
    if math.pi - angle < 1e-6:   # near 180 deg the antisymmetric part vanishes
        axis = np.sqrt(np.maximum((np.diag(e) + 1.0) / 2.0, 0.0))
        return angle * axis
    return (angle / (2.0 * math.sin(angle))) * v


class ImpedanceController:
    """``update(state, target, stiffness) -> torques`` (eq. 2), with stiffness and torque limits."""

    def __init__(self, stiffness_max, torque_limit, damping_ratio: float = 1.0):
        self.stiffness_max = np.asarray(stiffness_max, dtype=float)
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        self.damping_ratio = float(damping_ratio)

    def wrench(self, state: ArmState, target: Target, stiffness: np.ndarray) -> np.ndarray:
        k = np.clip(np.asarray(stiffness, dtype=float), 0.0, self.stiffness_max)
        j = state.jacobian
        err = np.empty(6)
        err[:3] = state.position - target.position
        err[3:] = orientation_error(state.rotation, target.rotation)
        xdot = j @ state.qd
        # task-space inertia Lambda = (J M^-1 J^T)^-1; its diagonal sets the critical damping
        lam = np.linalg.inv(j @ np.linalg.solve(state.mass_matrix, j.T))
        d = 2.0 * self.damping_ratio * np.sqrt(k * np.clip(np.diag(lam), 0.0, None))
        return -k * err - d * xdot

    def update(self, state: ArmState, target: Target, stiffness: np.ndarray) -> np.ndarray:
        tau = state.jacobian.T @ self.wrench(state, target, stiffness) + state.gravity
        return np.clip(tau, -self.torque_limit, self.torque_limit)
