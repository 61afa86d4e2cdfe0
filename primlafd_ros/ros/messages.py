"""Conversion between ROS messages and the core/sim objects, in one place."""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


def stamp(seconds: float) -> Time:
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_to_seconds(t: Time) -> float:
    return t.sec + t.nanosec * 1e-9


def joint_state(state, names) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp(state.time)
    msg.name = list(names)
    msg.position = state.q.tolist()
    msg.velocity = state.qd.tolist()
    msg.effort = state.effort.tolist()
    return msg


def wrench(state, frame_id: str) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = stamp(state.time)
    msg.header.frame_id = frame_id
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = (float(v) for v in state.wrench)
    return msg


def clock(seconds: float) -> Clock:
    return Clock(clock=stamp(seconds))


def torques(msg: Float64MultiArray, n: int) -> np.ndarray:
    """Joint torques from a command; ValueError naming what is wrong with it."""
    tau = np.asarray(msg.data, dtype=float)
    if tau.shape != (n,):
        raise ValueError(f"effort command has {tau.size} values, expected {n}")
    if not np.all(np.isfinite(tau)):
        raise ValueError(f"effort command is not finite: {tau.tolist()}")
    return tau


def torque_command(tau) -> Float64MultiArray:
    return Float64MultiArray(data=[float(v) for v in tau])
