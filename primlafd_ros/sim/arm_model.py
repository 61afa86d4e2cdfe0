"""The arm's kinematic/dynamic model for the controller: TCP pose, Jacobian, g(q), M(q).

On a real robot this is the controller's own model of the arm (as a URDF + Pinocchio would be);
here it is a MuJoCo model of the same arm and tool, evaluated on its own MjData at the joint
state the controller received, so it sees only what a robot driver publishes.

The task-space inertia Lambda(q) (which only sets the damping, eq. 2) depends on q alone and
changes slowly; it is recomputed when the joints have moved more than ``inertia_tolerance`` rad
(Euclidean norm over the joints) since the last computation (2 mrad: Lambda changes by well
under 1 % over that), which takes the mass-matrix factorisation and the 6x6 inverse off most
1 kHz cycles.
"""
from __future__ import annotations

import mujoco
import numpy as np

from primlafd_ros.core.control.impedance import ArmState
from primlafd_ros.sim import compiled_cycle
from primlafd_ros.sim.scene import build_arm


class MujocoArmModel:
    @classmethod
    def for_task(cls, task, description=None) -> "MujocoArmModel":
        """The arm of ``description`` (default: the FANUC) holding this task's peg, the TCP at the
        peg tip: built from the robot description and the tool alone (``scene.build_arm``), as a
        real cell's controller must, not from the simulated scene."""
        return cls(mujoco.MjModel.from_xml_string(build_arm(task, description)))

    def __init__(self, model: mujoco.MjModel, tcp_site: str = "peg_tip", inertia_tolerance: float = 2e-3):
        self.model = model
        self.inertia_tolerance = float(inertia_tolerance)
        self._lambda = np.zeros((6, 6))
        self._tolerance_sq = self.inertia_tolerance ** 2
        self._lambda_q = np.full(model.nq, 1e150)     # q at which _lambda was computed (none yet)
        self.data = mujoco.MjData(model)
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, tcp_site)
        self._jac = np.zeros((6, model.nv))     # [linear; angular], filled in place
        self._minv = np.zeros((model.nv, model.nv))
        self._eye = np.eye(model.nv)
        # gravity torques come from mj_rne at zero velocity; keep a zero-velocity buffer
        self._g = np.zeros(model.nv)
        fns = compiled_cycle.functions()     # the C cycle (compiled_cycle), or None: Python below
        self._compiled = None if fns is None else (
            compiled_cycle.module().arm_state,
            (fns["mj_kinematics"], fns["mj_comPos"], fns["mj_jacSite"], fns["mj_rne"], model._address,
             self.data._address),
            (self.data.qpos, self.data.site_xpos, self.data.site_xmat))     # views onto its MjData

    def state(self, q: np.ndarray, qd: np.ndarray) -> ArmState:
        if self._compiled is not None:
            return self._compiled_state(q, qd)
        m, d = self.model, self.data
        d.qpos[:] = q                        # qvel stays zero (set once): mj_rne then gives g(q)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, self._jac[:3], self._jac[3:], self.site)
        dq = d.qpos - self._lambda_q
        if dq @ dq > self._tolerance_sq:        # moved more than inertia_tolerance (2-norm)
            self._lambda = self.task_inertia()
            self._lambda_q[:] = d.qpos
        mujoco.mj_rne(m, d, 0, self._g)      # bias at zero velocity = gravity torques
        # q, qd as given (no copy when already float64: every caller passes fresh arrays)
        return ArmState(q=np.asarray(q, dtype=float), qd=np.asarray(qd, dtype=float),
                        position=d.site_xpos[self.site].copy(),
                        rotation=d.site_xmat[self.site].reshape(3, 3).copy(),
                        jacobian=self._jac.copy(),
                        # a new array at each refresh, never written in place: the impedance law
                        # memoises its gains on this object's identity
                        gravity=self._g.copy(), task_inertia=self._lambda)

    def _compiled_state(self, q: np.ndarray, qd: np.ndarray) -> ArmState:
        """:meth:`state` with the MuJoCo calls and copies in one C call (same numbers)."""
        arm_state, pointers, views = self._compiled
        q = np.ascontiguousarray(q, dtype=float)
        nv = self.model.nv
        position, rotation, jacobian, gravity = np.empty(3), np.empty((3, 3)), np.empty((6, nv)), np.empty(nv)
        if arm_state(*pointers, q, *views, position, rotation, jacobian, gravity, self._lambda_q, self.site,
                     self._tolerance_sq):
            self._jac[:] = jacobian
            self._lambda = self.task_inertia()
            self._lambda_q[:] = q
        return ArmState(q=q, qd=np.asarray(qd, dtype=float), position=position, rotation=rotation,
                        jacobian=jacobian, gravity=gravity, task_inertia=self._lambda)

    def task_inertia(self) -> np.ndarray:
        """Lambda = (J M^-1 J^T)^-1 at the current kinematics (after mj_kinematics, mj_comPos and
        mj_jacSite on ``self.data``)."""
        m, d = self.model, self.data
        mujoco.mj_crb(m, d)
        mujoco.mj_factorM(m, d)
        mujoco.mj_solveM(m, d, self._minv, self._eye)   # M^-1 from the sparse LDL factor
        return np.linalg.inv(self._jac @ self._minv @ self._jac.T)
