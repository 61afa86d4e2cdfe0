"""Cartesian impedance control, paper eq. 2:

    F = -K (x - x_d) - D xdot,    tau = J(q)^T F + g(q)

with K = diag(K_x, K_y, K_z, K_roll, K_pitch, K_yaw) acting along the axes of the target frame
(so a primitive's stiffness follows the task frame), the orientation error on SO(3) (log map),
and D critically damped for the current K and the arm's task-space inertia
Lambda = (J M^-1 J^T)^-1 seen in the target frame: D_i = 2 zeta sqrt(K_i Lambda_ii), zeta = 1.
Pure numpy; the arm's kinematics and dynamics arrive in :class:`ArmState` from whichever model
the robot side uses. :class:`SupervisedController` adds the watchdog and the NaN guard.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from primlafd_ros.core.control.safety import WRENCH_FAULT, TargetFilter, wrench_violation


@dataclass
class ArmState:
    """What the controller needs each cycle, all in the robot base frame."""

    q: np.ndarray              # joint angles (n,)
    qd: np.ndarray             # joint velocities (n,)
    position: np.ndarray       # tool-centre-point position (3,)
    rotation: np.ndarray       # tool-centre-point orientation (3, 3)
    jacobian: np.ndarray       # geometric Jacobian of the TCP, [linear; angular] (6, n)
    gravity: np.ndarray        # joint torques that hold the arm against gravity, g(q) (n,)
    task_inertia: np.ndarray   # task-space inertia Lambda = (J M^-1 J^T)^-1 of the TCP (6, 6)


@dataclass(frozen=True)
class Target:
    position: np.ndarray       # (3,)
    rotation: np.ndarray       # (3, 3)

    def __post_init__(self):
        # float64, contiguous: what the compiled law (primlafd_ros.control.compiled_law) reads directly
        object.__setattr__(self, "position", np.ascontiguousarray(self.position, dtype=float))
        object.__setattr__(self, "rotation", np.ascontiguousarray(self.rotation, dtype=float))

    @cached_property
    def rotation6_t(self) -> np.ndarray:
        """blockdiag(R, R)^T: maps base-frame twists and wrenches into the target frame."""
        r6 = np.zeros((6, 6))
        r6[:3, :3] = r6[3:, 3:] = self.rotation.T
        return r6


#: rad from 180 deg inside which the axis comes from the symmetric part (exact at any angle):
#: outside, angle / (2 sin angle) v loses 1e-16 / gap^2 of its magnitude to acos's rounding
#: (at 1e-6 it was 1e-4 rad off a 180 deg error; at 1e-2 both ways are within 1e-11 rad)
NEAR_HALF_TURN = 1e-2


def orientation_error(rotation: np.ndarray, target: np.ndarray) -> np.ndarray:
    """log(R R_d^T) as an axis-angle vector in the base frame: the 'x - x_d' of orientation."""
    e = rotation @ target.T
    c = max(-1.0, min(1.0, (e[0, 0] + e[1, 1] + e[2, 2] - 1.0) / 2.0))
    angle = math.acos(c)
    v = np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    if angle < 1e-7:
        return 0.5 * v
    if math.pi - angle < NEAR_HALF_TURN:
        # near 180 deg the antisymmetric part v vanishes: the axis from the symmetric part,
        # (E + E^T)/2 = c I + (1 - c) n n^T, through its largest component n_k; the sign from v
        d = np.diag(e)
        k = int(np.argmax(d))
        n_k = math.sqrt(max((d[k] - c) / (1.0 - c), 0.0))
        axis = (e[k] + e[:, k]) / (2.0 * (1.0 - c) * n_k)
        axis[k] = n_k
        return angle * (axis if axis @ v >= 0.0 else -axis)
    return (angle / (2.0 * math.sin(angle))) * v


class ImpedanceController:
    """``update(state, target, stiffness) -> torques`` (eq. 2), with stiffness and torque limits."""

    def __init__(self, stiffness_max, torque_limit, damping_ratio: float = 1.0):
        self.stiffness_max = np.asarray(stiffness_max, dtype=float)
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        self.damping_ratio = float(damping_ratio)
        self._gains_for = (None, None, None)   # (task_inertia, target, stiffness) the gains are for
        self._gains = None

    def gains(self, task_inertia: np.ndarray, target: Target, stiffness) -> tuple[np.ndarray, np.ndarray]:
        """(K clamped to [0, k_max], D = 2 zeta sqrt(K diag(R6^T Lambda R6))) in the target frame.

        Memoised on the identity of its three inputs: they change at the policy's 10 Hz and when
        the arm model refreshes Lambda, not every 1 kHz cycle."""
        f = self._gains_for
        if f[0] is task_inertia and f[1] is target and f[2] is stiffness:
            return self._gains
        k = np.minimum(np.maximum(stiffness, 0.0), self.stiffness_max)
        rt6 = target.rotation6_t
        lam_diag = ((rt6 @ task_inertia) * rt6).sum(axis=1)
        d = (2.0 * self.damping_ratio) * np.sqrt(k * np.maximum(lam_diag, 0.0))
        self._gains_for, self._gains = (task_inertia, target, stiffness), (k, d)
        return k, d

    def _local(self, state: ArmState, target: Target, stiffness) -> tuple[np.ndarray, np.ndarray]:
        """Control wrench in the target frame, and the Jacobian seen in that frame."""
        k, d = self.gains(state.task_inertia, target, stiffness)
        rt6 = target.rotation6_t
        jl = rt6 @ state.jacobian
        err = rt6 @ np.concatenate((state.position - target.position,
                                    orientation_error(state.rotation, target.rotation)))
        return -k * err - d * (jl @ state.qd), jl

    def wrench(self, state: ArmState, target: Target, stiffness) -> np.ndarray:
        """The control wrench F of eq. 2 in the base frame (g acts in joint space)."""
        f, _ = self._local(state, target, stiffness)
        r = target.rotation
        return np.concatenate([r @ f[:3], r @ f[3:]])

    def update(self, state: ArmState, target: Target, stiffness) -> np.ndarray:
        """tau = J^T F + g(q), clipped to the joint torque limits."""
        f, jl = self._local(state, target, stiffness)
        tau = jl.T @ f                       # J^T R F_local == J^T F
        tau += state.gravity
        np.maximum(tau, -self.torque_limit, out=tau)
        return np.minimum(tau, self.torque_limit, out=tau)


#: teach mode's default damping, base frame [N s/m x3, N m s/rad x3]: light, so a hand guides the
#: arm with little effort (5 N moves it at 0.1 m/s) and it comes to rest within ~2 s of being let go
TEACH_DAMPING = (50.0, 50.0, 50.0, 1.0, 1.0, 1.0)


def teach_torques(state: ArmState, anchor: Target, stiffness, damping, torque_limit) -> np.ndarray:
    """Teach mode (kinesthetic teaching): tau = J^T (-K (x - x_anchor) - D xdot) + g(q) in the
    base frame, with K small or 0 (gravity compensation alone) and D a light, fixed damping (not
    eq. 2's critical damping, which vanishes with K): the arm floats and a hand moves it."""
    k, d = np.asarray(stiffness, dtype=float), np.asarray(damping, dtype=float)
    err = np.concatenate((state.position - anchor.position, orientation_error(state.rotation, anchor.rotation)))
    tau = state.jacobian.T @ (-k * err - d * (state.jacobian @ state.qd)) + state.gravity
    np.maximum(tau, -torque_limit, out=tau)
    return np.minimum(tau, torque_limit, out=tau)


def all_finite(*vectors: np.ndarray) -> bool:
    """No element of these 1-D arrays is NaN or +-Inf (their sum as Python floats, which is also
    what an overflow would turn infinite; ~4x cheaper than numpy's reductions on 6-vectors)."""
    return math.isfinite(sum(sum(v.tolist()) for v in vectors))


class SupervisedController:
    """The impedance law plus what keeps a real arm safe around it.

    * watchdog: with no target for ``watchdog_timeout`` s (or none yet), hold the pose the arm
      had when the watchdog fired, at ``hold_stiffness``;
    * NaN guard: a non-finite joint state, target or torque latches a fault; from then on
      :meth:`command` returns ``None`` (stop commanding) until :meth:`reset`;
    * safety limits (:mod:`.safety`, with ``limits`` and the nominal hole pose ``frame``): every
      target is clamped into the workspace box and to the speed limit; an F/T reading over the
      wrench limit latches ``limit`` (= ``"wrench_limit"``, ``limit_detail`` says by how much):
      the tool backs off ``backoff`` along its axis and holds there at ``hold_stiffness``, and
      targets are ignored until one arrives ``hold_time`` after the latch. ``counts`` says how
      often each limit acted since the controller was made;
    * teach mode (:meth:`teach`): gravity compensation with ``teach_stiffness`` (default 0) about
      the pose teaching began at and ``teach_damping`` (:func:`teach_torques`); the policy's
      targets are ignored while it lasts; leaving it (or a wrench limit during it) holds the
      pose the arm is at. The NaN guard and the wrench limit act as always.
    """

    def __init__(self, law: ImpedanceController, hold_stiffness, watchdog_timeout: float = 0.5,
                 limits=None, frame=None):
        self.law = law
        self.hold_stiffness = np.asarray(hold_stiffness, dtype=float)
        self.watchdog_timeout = float(watchdog_timeout)
        self.limits = limits
        self.filter = TargetFilter(limits, frame) if limits is not None and frame is not None else None
        self._wrench_limits = 0
        self.teach_stiffness = np.zeros(6)
        self.teach_damping = np.array(TEACH_DAMPING)
        self.reset()

    @property
    def counts(self) -> dict:
        out = {"wrench_limit": self._wrench_limits}
        out.update(self.filter.counts if self.filter is not None else {"workspace_clamped": 0, "speed_limited": 0})
        return out

    def reset(self) -> None:
        self.target: Target | None = None
        self.stiffness = self.hold_stiffness
        self.target_time = -np.inf
        self.hold: Target | None = None
        self.fault: str | None = None
        self.limit: str | None = None
        self.limit_detail: str | None = None
        self._limit_at = -np.inf
        self._over_since: float | None = None      # since when the reading exceeds the quasi-static limit
        self.teaching = False
        self._anchor: Target | None = None
        if self.filter is not None:
            self.filter.forget()

    def teach(self, on: bool) -> None:
        """Enter (True) or leave (False) teach mode; leaving holds the pose the arm is at."""
        self.teaching, self._anchor = bool(on), None
        self.target, self.hold = None, None          # no policy target survives; a new hold next cycle
        if self.filter is not None:
            self.filter.forget()

    @property
    def holding(self) -> bool:
        return self.hold is not None

    def set_target(self, target: Target, stiffness, now: float) -> None:
        k = np.array(stiffness, dtype=float)     # a copy: the law's gains are memoised on it
        if not (np.all(np.isfinite(target.position)) and np.all(np.isfinite(target.rotation)) and np.all(np.isfinite(k))):
            self.fault = "non-finite target or stiffness"
            return
        if self.teaching:
            return                                 # a hand guides the arm: the policy's targets wait
        if self.limit is not None:
            if now - self._limit_at < self.limits.hold_time - 1e-9:
                return                             # backing off: the policy's targets wait
            self.limit = self.limit_detail = None
        if self.filter is not None and target is not self.target:
            p = self.filter(target.position, now)
            if p is not target.position:
                target = Target(p, target.rotation)
        self.target, self.stiffness, self.target_time, self.hold = target, k, float(now), None

    def _back_off(self, state: ArmState, now: float, detail: str) -> None:
        self.limit, self.limit_detail, self._limit_at = WRENCH_FAULT, detail, float(now)
        self._over_since = None
        self.teaching = False                      # a hand pressing too hard: teaching ends, the arm holds
        self._wrench_limits += 1
        self.target = None
        self.hold = Target(state.position + state.rotation[:, 2] * self.limits.backoff, state.rotation.copy())
        if self.filter is not None:
            self.filter.forget()

    def command(self, state: ArmState, now: float, wrench=None) -> np.ndarray | None:
        """The torques for ``state``; ``wrench`` (the F/T reading, sensor frame) is checked
        against the wrench limit where there are limits."""
        if self.fault is None and not all_finite(state.q, state.qd):
            self.fault = "non-finite joint state"
        if self.fault is not None:
            return None
        if wrench is not None and self.limits is not None and self.limit is None:
            detail = wrench_violation(self.limits, wrench)
            if detail is None:
                self._over_since = None
            else:                       # over the quasi-static limit: a press, or an impact's transient?
                if self._over_since is None:
                    self._over_since = float(now)
                hard = wrench_violation(self.limits, wrench, self.limits.transient_factor)
                if hard is not None:
                    self._back_off(state, now, hard + " (transient limit)")
                elif now - self._over_since >= self.limits.transient_time - 1e-9:
                    self._back_off(state, now, f"{detail} for {1e3 * (now - self._over_since):.0f} ms")
        if self.teaching:
            if self._anchor is None:
                self._anchor = Target(state.position.copy(), state.rotation.copy())
            tau = teach_torques(state, self._anchor, self.teach_stiffness, self.teach_damping, self.law.torque_limit)
            return tau if all_finite(tau) else self._nan_torque()
        if self.target is None or now - self.target_time > self.watchdog_timeout:
            if self.hold is None:
                self.hold = Target(state.position.copy(), state.rotation.copy())
            tau = self.law.update(state, self.hold, self.hold_stiffness)
        else:
            tau = self.law.update(state, self.target, self.stiffness)
        if not all_finite(tau):
            return self._nan_torque()
        return tau

    def _nan_torque(self) -> None:
        self.fault = "non-finite torque"
        return None
