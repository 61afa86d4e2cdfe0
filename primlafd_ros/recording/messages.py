"""Conversion between ROS messages and the core/sim objects, in one place.

The 1 kHz messages (joint states, wrench, torque command) can be filled into a message the
caller keeps (``out=``): a publisher serialises the message when it publishes, so one object
serves every cycle and the loop allocates no message (issue 36). Their double arrays are set as
``array('d')``, which the generated setters take without checking each element."""
from __future__ import annotations

from array import array

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from primlafd_ros.core.transforms import matrix_from_quaternion, quaternion_from_matrix


def stamp(seconds: float, out: Time | None = None) -> Time:
    ns = int(round(seconds * 1e9))
    if out is None:
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
    out.sec, out.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return out


def doubles(values) -> array:
    """``values`` (a numpy vector or a sequence of numbers) as the ``array('d')`` a message field takes."""
    return array("d", np.ascontiguousarray(values, dtype=float).tobytes())


def stamp_to_seconds(t: Time) -> float:
    return t.sec + t.nanosec * 1e-9


def joint_state(state, names, out: JointState | None = None) -> JointState:
    """The joint state message of ``state``; ``out``: fill that message (its names are kept
    once set)."""
    msg = out if out is not None else JointState()
    stamp(state.time, msg.header.stamp)
    if out is None or len(msg.name) != len(names):
        msg.name = list(names)
    msg.position, msg.velocity, msg.effort = doubles(state.q), doubles(state.qd), doubles(state.effort)
    return msg


def wrench(state, frame_id: str, out: WrenchStamped | None = None) -> WrenchStamped:
    msg = out if out is not None else WrenchStamped()
    stamp(state.time, msg.header.stamp)
    if msg.header.frame_id != frame_id:
        msg.header.frame_id = frame_id
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = state.wrench.tolist()
    return msg


def clock(seconds: float) -> Clock:
    return Clock(clock=stamp(seconds))


def torques(msg: Float64MultiArray, n: int) -> np.ndarray:
    """Joint torques from a command; ValueError naming what is wrong with it."""
    return vector(msg, n, "effort command")


ANSWERS = "answers_stamp_ns="
TARGET = "target_stamp_ns="


def _labels(n: int, **stamps) -> list:
    """Layout dimensions that carry stamps (``<name>=<ns>`` labels; size and stride = n)."""
    return [MultiArrayDimension(label=f"{label}{ns}", size=n, stride=n) for label, ns in stamps.items()]


def torque_command(tau, answers=None, target_ns: int | None = None,
                   out: Float64MultiArray | None = None) -> Float64MultiArray:
    """A torque command; ``answers`` (a joint_states header stamp) labels the state it was
    computed from, so a lock-step simulator can tell an answer to its latest state from a late
    one (std_msgs/MultiArrayDimension label ``answers_stamp_ns=<ns>``; size and stride = n);
    ``target_ns`` labels the policy target it was computed with (``target_stamp_ns=<ns>``, the
    second dimension: the stamp of the tick that target answers). ``out``: fill that message."""
    msg = out if out is not None else Float64MultiArray()
    msg.data = doubles(tau)
    n = len(msg.data)
    stamps = {} if answers is None else {ANSWERS: stamp_ns(answers)}
    if answers is not None and target_ns is not None:
        stamps[TARGET] = int(target_ns)
    dims = msg.layout.dim
    if len(dims) != len(stamps):
        msg.layout.dim = dims = _labels(n, **stamps)
    else:
        for dim, (label, ns) in zip(dims, stamps.items()):
            dim.label, dim.size, dim.stride = f"{label}{ns}", n, n
    return msg


def stiffness_command(stiffness, stamp_ns_: int | None = None) -> Float64MultiArray:
    """A target stiffness (6 values); ``stamp_ns_`` labels the tick it belongs to (the stamp of
    the target pose published with it: ``target_stamp_ns=<ns>``), so a controller can tell when
    both halves of a tick's target have arrived (they travel on two topics, in no set order)."""
    msg = Float64MultiArray(data=[float(v) for v in stiffness])
    if stamp_ns_ is not None:
        msg.layout.dim = _labels(len(msg.data), **{TARGET: int(stamp_ns_)})
    return msg


def stamp_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def labelled_stamp_ns(msg: Float64MultiArray, label: str) -> int | None:
    """The stamp a command's layout carries under ``label``, or None."""
    for dim in msg.layout.dim:
        if dim.label.startswith(label):
            try:
                return int(dim.label[len(label):])
            except ValueError:
                return None
    return None


def answered_stamp_ns(msg: Float64MultiArray) -> int | None:
    """The joint-state stamp a command says it answers, or None for an unlabelled command."""
    return labelled_stamp_ns(msg, ANSWERS)


def target_stamp_ns(msg: Float64MultiArray) -> int | None:
    """The tick stamp of the target a torque was computed with (or a stiffness belongs to), or None."""
    return labelled_stamp_ns(msg, TARGET)


def pose_stamped(position, rotation, seconds: float, frame_id: str = "base_link") -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = stamp(seconds)
    msg.header.frame_id = frame_id
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    o.w, o.x, o.y, o.z = (float(v) for v in quaternion_from_matrix(np.asarray(rotation)))
    return msg


def pose_from_msg(msg: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
    """(position, rotation); ValueError for a non-finite or zero quaternion."""
    p, o = msg.pose.position, msg.pose.orientation
    pos = np.array([p.x, p.y, p.z])
    quat = np.array([o.w, o.x, o.y, o.z])
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(quat))) or np.linalg.norm(quat) < 1e-9:
        raise ValueError(f"pose is not finite or has a zero quaternion: {pos.tolist()} {quat.tolist()}")
    return pos, matrix_from_quaternion(quat)


def pose_vector(pose) -> list:
    """[x, y, z, qw, qx, qy, qz] of a 4x4 pose (a pose as a ROS double-array parameter)."""
    m = np.asarray(pose, dtype=float)
    return [float(v) for v in m[:3, 3]] + [float(v) for v in quaternion_from_matrix(m[:3, :3])]


def pose_from_vector(vector, what: str) -> np.ndarray:
    """The 4x4 pose of [x, y, z, qw, qx, qy, qz]; ValueError naming ``what`` if it is not one."""
    v = [float(x) for x in vector]
    if len(v) != 7 or not all(np.isfinite(v)) or abs(np.linalg.norm(v[3:]) - 1.0) > 1e-3:
        raise ValueError(f"{what} must be [x, y, z, qw, qx, qy, qz] with a unit quaternion, got {v}")
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = matrix_from_quaternion(np.array(v[3:]) / np.linalg.norm(v[3:])), v[:3]
    return m


def wrench_from_msg(msg: WrenchStamped) -> np.ndarray:
    f, t = msg.wrench.force, msg.wrench.torque
    return np.array([f.x, f.y, f.z, t.x, t.y, t.z])


def vector(msg: Float64MultiArray, n: int, what: str) -> np.ndarray:
    v = np.asarray(msg.data, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"{what} has {v.size} values, expected {n}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{what} is not finite: {v.tolist()}")
    return v
