"""Demonstration and trial bags -> trajectories at 10 Hz in the frame of the actual hole.

In simulation the hole's frame is its true pose (the bridge's latched ``~/hole_pose``); on a
real robot, the fixture's, which demonstrations and trials share. Topics, rate and the state
vector come from ``config/demonstrations.yaml``; the same :func:`states` turns an in-process
episode's trajectory into the same vectors, so demonstrations and trials are compared alike.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from primlafd_ros.core.resources import config_path
from primlafd_ros.core.robot.sensor_mounting import SENSOR_AXES_IN_TCP
from primlafd_ros.core.transforms import matrix_from_quaternion
from primlafd_ros.core.resources import read_yaml
from primlafd_ros.recording.bags import BagError, BagReader

COLUMNS = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class IngestionConfig:
    pose_topic: str = "/ee_pose"
    hole_pose_topic: str = "/mujoco_bridge/hole_pose"
    phase_topics: tuple = ("/demonstrator/state", "/primitive_policy/state")
    wrench_topic: str = "/ft_sensor/wrench"
    target_pose_topic: str = "/impedance_controller/target_pose"
    target_stiffness_topic: str = "/impedance_controller/target_stiffness"
    rate_hz: float = 10.0
    state: tuple = ("x", "y", "z", "yaw")

    @classmethod
    def load(cls, path: str | Path | None = None) -> "IngestionConfig":
        d = read_yaml(path or config_path("demonstrations.yaml"), "ingestion config", ValueError) or {}
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"ingestion config: unknown key(s) {sorted(unknown)}")
        bad = [c for c in d.get("state", ()) if c not in COLUMNS]
        if bad:
            raise ValueError(f"ingestion config: unknown state column(s) {bad}; use {COLUMNS}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def states(positions_in_hole: np.ndarray, rotations_in_hole: np.ndarray, columns) -> np.ndarray:
    """Rows of the configured state vector: positions in mm, roll/pitch/yaw in degrees."""
    p = np.asarray(positions_in_hole, dtype=float) * 1e3
    r = np.asarray(rotations_in_hole, dtype=float)
    angles = {"roll": np.degrees(np.arctan2(r[:, 2, 1], r[:, 2, 2])),
              "pitch": np.degrees(np.arcsin(np.clip(-r[:, 2, 0], -1, 1))),
              "yaw": np.degrees(np.arctan2(r[:, 1, 0], r[:, 0, 0]))}
    cols = {"x": p[:, 0], "y": p[:, 1], "z": p[:, 2], **angles}
    return np.stack([cols[c] for c in columns], axis=1)


@dataclass
class BagTrajectory:
    time: np.ndarray                      # s, from the first sample
    position: np.ndarray                  # TCP in the hole frame, m
    rotation: np.ndarray                  # TCP in the hole frame
    config: IngestionConfig = field(repr=False)
    phase: list = field(default_factory=list)   # the active primitive (or demonstration phase) per tick
    # with ``signals=True`` (else None): per tick, in the hole frame
    force: np.ndarray | None = None             # contact force on the tool, N (z up: pressing on the plate > 0)
    target_position: np.ndarray | None = None   # the impedance controller's target, m
    target_rotation: np.ndarray | None = None   # and its orientation
    stiffness: np.ndarray | None = None         # the commanded 6 stiffnesses
    hole_pose: np.ndarray | None = None         # 4x4, the hole frame in the robot base frame

    def states(self) -> np.ndarray:
        return states(self.position, self.rotation, self.config.state)

    def __len__(self) -> int:
        return len(self.time)


def load_trajectory(path: str | Path, config: IngestionConfig | None = None, signals: bool = False) -> BagTrajectory:
    """The bag's pose at the policy's rate in the hole frame; with ``signals``, also the contact
    force, the controller's target and its stiffness (what :mod:`.core.demo_prior` reads)."""
    cfg = config or IngestionConfig.load()
    reader = BagReader(path)
    topics = reader.topics()
    for need in (cfg.pose_topic, cfg.hole_pose_topic):
        if need not in topics:
            raise BagError(f"bag {path} has no {need} (it has {', '.join(sorted(topics))})")
    phase = next((t for t in cfg.phase_topics if t in topics), None)
    poses, hole, span, phases = [], None, [], []
    for m in reader.messages([cfg.pose_topic, cfg.hole_pose_topic] + ([phase] if phase else [])):
        if m.topic == cfg.hole_pose_topic:
            hole = m.decode()
        elif m.topic == cfg.pose_topic:
            msg = m.decode()
            poses.append((m.log_time_ns, msg.pose.position, msg.pose.orientation))
        else:
            span.append(m.log_time_ns)
            phases.append(m.decode().data)
    if not poses:
        raise BagError(f"bag {path} has no {cfg.pose_topic} messages")
    if hole is None:
        raise BagError(f"bag {path} has no {cfg.hole_pose_topic} message: its hole frame is unknown")
    t_pose = np.array([t for t, _, _ in poses], dtype=np.int64)
    t0, t1 = (span[0], span[-1]) if span else (t_pose[0], t_pose[-1])
    # ticks at the policy's rate, aligned to the end: the final state is the one that matters
    step = int(round(1e9 / cfg.rate_hz))
    ticks = (t1 - step * np.arange((t1 - t0) // step + 1, dtype=np.int64))[::-1]
    idx = np.clip(np.searchsorted(t_pose, ticks, side="right") - 1, 0, len(poses) - 1)
    hp, ho = hole.pose.position, hole.pose.orientation
    r_h = matrix_from_quaternion([ho.w, ho.x, ho.y, ho.z])
    p_h = np.array([hp.x, hp.y, hp.z])
    pos = np.array([[poses[i][1].x, poses[i][1].y, poses[i][1].z] for i in idx])
    rot = np.array([matrix_from_quaternion([poses[i][2].w, poses[i][2].x, poses[i][2].y, poses[i][2].z]) for i in idx])
    phase = []
    if phases:
        k = np.clip(np.searchsorted(np.array(span, dtype=np.int64), ticks, side="right") - 1, 0, len(phases) - 1)
        phase = [phases[i] for i in k]
    traj = BagTrajectory(time=(ticks - ticks[0]) * 1e-9, position=(pos - p_h) @ r_h,
                         rotation=np.einsum("ji,njk->nik", r_h, rot), config=cfg, phase=phase)
    if signals:
        _add_signals(traj, reader, cfg, ticks, r_h, p_h, path)
        traj.hole_pose = np.eye(4)
        traj.hole_pose[:3, :3], traj.hole_pose[:3, 3] = r_h, p_h
    return traj


def _at_ticks(stamps: list, ticks: np.ndarray) -> np.ndarray:
    return np.clip(np.searchsorted(np.array(stamps, dtype=np.int64), ticks, side="right") - 1, 0, len(stamps) - 1)


def _add_signals(traj: BagTrajectory, reader: BagReader, cfg: IngestionConfig, ticks, r_h, p_h, path) -> None:
    topics = reader.topics()
    need = (cfg.wrench_topic, cfg.target_pose_topic, cfg.target_stiffness_topic)
    missing = [t for t in need if t not in topics]
    if missing:
        raise BagError(f"bag {path} has no {', '.join(missing)}: its contact force, target or stiffness is unknown")
    got = {t: ([], []) for t in need}
    for m in reader.messages(list(need)):
        got[m.topic][0].append(m.log_time_ns)
        got[m.topic][1].append(m.decode())
    # the force on the tool in the base frame needs the tool's orientation at that tick
    sensor_in_tcp = SENSOR_AXES_IN_TCP        # the robot description's tool (core/robot/sensor_mounting.py)
    base_rot = np.einsum("ij,njk->nik", r_h, traj.rotation)
    w_t, w = got[cfg.wrench_topic]
    iw = _at_ticks(w_t, ticks)
    f_sensor = np.array([[w[i].wrench.force.x, w[i].wrench.force.y, w[i].wrench.force.z] for i in iw])
    f_base = np.einsum("nij,jk,nk->ni", base_rot, sensor_in_tcp, f_sensor)
    traj.force = f_base @ r_h
    p_t, p = got[cfg.target_pose_topic]
    ip = _at_ticks(p_t, ticks)
    tp = np.array([[p[i].pose.position.x, p[i].pose.position.y, p[i].pose.position.z] for i in ip])
    traj.target_position = (tp - p_h) @ r_h
    q = [p[i].pose.orientation for i in ip]
    traj.target_rotation = np.einsum("ji,njk->nik", r_h, np.array([matrix_from_quaternion([o.w, o.x, o.y, o.z])
                                                                  for o in q]))
    k_t, k = got[cfg.target_stiffness_topic]
    traj.stiffness = np.array([list(k[i].data) for i in _at_ticks(k_t, ticks)], dtype=float)


def load_demonstrations(directory: str | Path, config: IngestionConfig | None = None) -> list[np.ndarray]:
    files = sorted(Path(directory).glob("*.mcap"))
    if not files:
        raise BagError(f"no .mcap demonstrations in {directory}")
    return [load_trajectory(f, config).states() for f in files]
