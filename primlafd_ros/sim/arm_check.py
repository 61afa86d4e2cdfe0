"""What to check before trusting a new arm (``primlafd robot``): its model at a task's start pose
— joint angles against their ranges, the TCP, the Jacobian's condition, gravity torques against
the limits, the task-space inertia."""
from __future__ import annotations

import math

import numpy as np

from primlafd_ros.core.robot.description import RobotDescription
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.sim.arm_model import MujocoArmModel
from primlafd_ros.sim.simulator import Simulator


def arm_report(robot: RobotDescription, library: TaskLibrary, task: str) -> dict:
    """The arm model of ``robot`` holding ``task``'s peg at its start pose, as JSON-ready numbers.
    A start pose out of reach raises :class:`sim.simulator.SimulationError` naming the robot."""
    t = library[task]
    q = Simulator(library, description=robot).start_q(task)
    s = MujocoArmModel.for_task(t, robot).state(q, np.zeros(len(q)))
    sv = np.linalg.svd(s.jacobian, compute_uv=False)
    return {"robot": robot.name, "source": robot.source, "kind": robot.kind, "task": t.name,
            "joints": [{"name": link.name, "lower_deg": round(math.degrees(link.lower), 2),
                        "upper_deg": round(math.degrees(link.upper), 2), "effort": link.effort,
                        "mass": link.mass} for link in robot.links],
            "tool": {"ft_sensor_mass": robot.ft_sensor["mass"], "gripper_mass": robot.gripper["mass"],
                     "control_timestep": robot.control["timestep"]},
            "start_q_deg": np.round(np.degrees(q), 3).tolist(),
            "tcp_position": np.round(s.position, 6).tolist(),
            "tcp_z_axis": np.round(s.rotation[:, 2], 6).tolist(),
            "jacobian_condition": round(float(sv[0] / sv[-1]), 2),
            "gravity_torques": np.round(s.gravity, 4).tolist(),
            "gravity_share_of_limit": np.round(np.abs(s.gravity) / robot.torque_limits, 3).tolist(),
            "task_inertia_diagonal": np.round(np.diag(s.task_inertia), 4).tolist()}
