"""Does a graph episode repeat the in-process one? (issue 32)

The in-process episode (``sim.episode.EpisodeRunner``) is the reference: the same seed and
parameters over the node graph, lock-stepped, must end the same way (termination, ground-truth
success), last as long within one policy tick, and pass through the same TCP positions at every
10 Hz tick. The graph side is read from the episode's bag: ``/ee_pose`` messages whose header
stamp is a tick (a multiple of 0.1 s since the reset), in the true hole frame of
``/mujoco_bridge/hole_pose``.
"""
from __future__ import annotations

import numpy as np

from primlafd_ros.core.transforms import matrix_from_quaternion
from primlafd_ros.recording.bags import BagError, BagReader

TICK_NS = 100_000_000          # the policy's 10 Hz
POSITION_TOLERANCE = 1e-4      # m: 0.1 mm at every tick
DURATION_TOLERANCE = 0.1 + 1e-6  # s: one policy tick


def tick_positions(bag_path, pose_topic: str = "/ee_pose", hole_topic: str = "/mujoco_bridge/hole_pose") -> dict:
    """{stamp ns: TCP position in the true hole frame (m)} for the bag's tick-stamped poses."""
    hole, poses = None, {}
    for m in BagReader(bag_path).messages([pose_topic, hole_topic]):
        msg = m.decode()
        if m.topic == hole_topic:
            hole = msg
            continue
        ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        if ns % TICK_NS == 0:
            p = msg.pose.position
            poses[ns] = np.array([p.x, p.y, p.z])
    if hole is None:
        raise BagError(f"bag {bag_path} has no {hole_topic}: the hole frame is unknown")
    o, c = hole.pose.orientation, hole.pose.position
    r, origin = matrix_from_quaternion([o.w, o.x, o.y, o.z]), np.array([c.x, c.y, c.z])
    return {ns: r.T @ (p - origin) for ns, p in poses.items()}


def compare(reference, graph: dict, positions: dict) -> dict:
    """The graph episode (``run_episode_graph``'s answer and its bag's ``tick_positions``)
    against the in-process ``EpisodeResult``: what differs, and whether it repeats."""
    traj = reference.trajectory
    deviation, compared = [], 0
    for t, p in zip(traj.time, traj.position):
        q = positions.get(int(round(t * 1e9)))
        if q is not None:
            compared += 1
            deviation.append(float(np.linalg.norm(np.asarray(p) - q)))
    worst = max(deviation) if deviation else None
    duration = graph.get("duration_s")
    out = {"termination": [reference.termination, graph.get("termination")],
           "success": [bool(reference.success), graph.get("success")],
           "duration_s": [round(reference.duration_s, 3), None if duration is None else round(duration, 3)],
           "ticks": len(traj), "ticks_compared": compared,
           "max_deviation_mm": None if worst is None else worst * 1e3}
    out["repeats"] = bool(
        reference.termination == graph.get("termination") and bool(reference.success) == graph.get("success")
        and duration is not None and abs(reference.duration_s - duration) <= DURATION_TOLERANCE
        and compared >= len(traj) - 1 and worst is not None and worst <= POSITION_TOLERANCE)
    return out
