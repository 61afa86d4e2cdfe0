"""Demonstrations captured from a kinesthetic teaching recording (issue 24).

A real cell's stock recorder writes the arm's ``/joint_states`` and the wrist's
``/ft_sensor/wrench`` (and ``/clock`` in simulation) while a person guides the arm by its
teaching handle in teach mode: no TCP pose, no hole pose, no phase. :func:`capture` reads such
a bag (the same reader ``bag_player`` replays it with), and

* computes the TCP pose from the joint states with the controller's arm model of the robot
  description (``--robot``; joints matched by name, in any order),
* cuts each demonstration from the person's first motion to the peg's rest in the hole: moving
  = the TCP faster than ``MOTION_SPEED``; in the hole = at least half the task's depth below the
  height at which it first touched (contact force along the hole's axis above ``TOUCH_FORCE``),
  at rest (slower than ``REST_SPEED``) for ``REST_TIME``; a jump of the TCP by more than
  ``JUMP`` in one tick (a reset, or messages lost) ends any demonstration under way,
* takes the hole's pose from where the peg came to rest seated (``hole="seated"``, default: a
  seated peg is the hole's pose, at its depth; the fixture may have been placed anywhere within
  its tolerance), from the fixture's configured pose (``hole="nominal"``: the task's nominal
  hole pose, where the robot was told the fixture is), or from the bag's ``/tf`` /
  ``/tf_static`` (``hole="tf"``: the frame ``hole_frame`` in ``base_frame`` when the peg came to
  rest; the frame's origin at the hole's mouth, z along its axis out of the plate, as the
  tasks' hole poses),
* writes one demonstration bag per demonstration with the topics ingestion reads
  (``/ee_pose``, the hole pose topic, ``/ft_sensor/wrench`` and ``/joint_states`` at 10 Hz), so
  ``demos fit`` and ``train --demos`` read them unchanged;
* and, on the controller's target topics, the hand's *equivalent* target: nothing commanded
  the arm (the hand moved it), but at a demonstration's pace the hand's wrench balances the
  contact's, so a spring of ``stiffness`` (default :data:`KINESTHETIC_STIFFNESS`) that exerts
  it has its target at x - F_contact / k, turned by the contact torque about the TCP / k
  (``orientation_error(R, R_target) = tau / k``). The demonstration start
  (``core.demo_prior``) reads its search depth, insertion depth and stiffnesses from these:
  forces are measured; the stiffness that turns them into depths is a choice, stated here.

A truncated bag is captured as far as it can be read, and the report says how much was lost.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from primlafd_ros.core.robot.description import resolve_robot
from primlafd_ros.core.robot.sensor_mounting import sensor_mounting
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.transforms import rotation_from_vector
from primlafd_ros.recording import messages
from primlafd_ros.recording.bag_tf import TransformTree
from primlafd_ros.recording.bags import BagError, BagReader, BagWriter
from primlafd_ros.recording.ingestion import IngestionConfig
from primlafd_ros.sim.arm_model import MujocoArmModel

MOTION_SPEED = 0.002   # m/s: the TCP faster than this is the person moving it
REST_SPEED = 0.001     # m/s: slower than this is at rest
REST_TIME = 0.3        # s at rest in the hole: the demonstration's end (the direct demonstrator's rule)
TOUCH_FORCE = 1.0      # N along the hole's axis: touching the plate
JUMP = 0.02            # m in one tick: not a hand's motion (a reset, or a gap in the recording)
RATE_HZ = 10.0
#: the stiffness the hand is read as [x y z N/m, roll pitch yaw N m/rad]: the controller's
#: demonstration stiffness (the simulated person guides with it: core.demonstrator.HumanModel)
KINESTHETIC_STIFFNESS = (600.0, 600.0, 400.0, 5.0, 5.0, 5.0)


class CaptureError(BagError):
    """A teaching recording from which no demonstration can be captured (named in the message)."""


@dataclass
class Captured:
    """What :func:`capture` made of its bags."""
    demonstrations: list = field(default_factory=list)   # one dict per demonstration bag written
    warnings: list = field(default_factory=list)         # lost or skipped parts, one line each


def _joint_samples(reader: BagReader, path, joint_names, topic: str):
    """(stamps ns, positions in the description's order) of the joint states at 10 Hz ticks."""
    msgs = list(reader.messages([topic]))
    if not msgs:
        raise CaptureError(f"bag {path} has no {topic} (it has {', '.join(sorted(reader.topics())) or 'nothing'}): "
                           "a teaching recording needs the arm's joint states")
    stamps = np.array([m.log_time_ns for m in msgs], dtype=np.int64)
    step = int(round(1e9 / RATE_HZ))
    ticks = stamps[0] + step * np.arange((stamps[-1] - stamps[0]) // step + 1, dtype=np.int64)
    idx = np.clip(np.searchsorted(stamps, ticks, side="right") - 1, 0, len(msgs) - 1)
    order, names_seen, q = None, None, []
    for i in idx:
        js = msgs[i].decode()
        if order is None or list(js.name) != names_seen:
            names_seen = list(js.name)
            missing = [n for n in joint_names if n not in names_seen]
            if missing or len(js.position) != len(names_seen):
                raise CaptureError(f"bag {path}: its joint states name {names_seen} ({len(js.position)} positions); "
                                   f"the robot has {list(joint_names)} (missing {missing}): is --robot this arm?")
            order = [names_seen.index(n) for n in joint_names]
        q.append(np.asarray(js.position, dtype=float)[order])
    q = np.array(q)
    if not np.all(np.isfinite(q)):
        raise CaptureError(f"bag {path}: its joint states are not all finite")
    return ticks, q


def _wrenches(reader: BagReader, ticks, topic: str):
    msgs = list(reader.messages([topic]))
    if not msgs:
        return None
    stamps = np.array([m.log_time_ns for m in msgs], dtype=np.int64)
    idx = np.clip(np.searchsorted(stamps, ticks, side="right") - 1, 0, len(msgs) - 1)
    return [msgs[i].decode() for i in idx]


def segments(position, force_z, depth: float) -> list[tuple[int, int]]:
    """(first, last) tick of each demonstration: from the tick before the first motion to the
    ``REST_TIME`` at rest in the hole. After one, the next begins with the first motion after
    the peg was taken out and held still for ``REST_TIME`` (or after a jump: a reset).
    ``position`` (n, 3) in any frame whose z is the hole's axis (m), ``force_z`` (n,) the
    contact force along it (pressing > 0)."""
    step = np.r_[0.0, np.linalg.norm(np.diff(position, axis=0), axis=1)]
    speed = step * RATE_HZ
    n_rest = int(round(REST_TIME * RATE_HZ))

    def still(i: int) -> bool:
        return i >= n_rest and bool(np.all(speed[i - n_rest + 1:i + 1] < REST_SPEED))
    out, start, touch_z, after, out_z = [], None, None, None, 0.0
    for i in range(1, len(position)):
        if step[i] > JUMP:                               # not a hand: whatever was under way ends
            start, touch_z, after = None, None, None
            continue
        if after == "seated":                            # until the peg is out of the hole ...
            after = "seated" if position[i, 2] < out_z else "out"
            continue
        if after == "out":                               # ... and held still
            after = None if still(i) else "out"
            continue
        if start is None:
            if speed[i] > MOTION_SPEED:
                start, touch_z = i - 1, None
            continue
        if touch_z is None and force_z[i] > TOUCH_FORCE:
            touch_z = position[i, 2]
        if touch_z is not None and i - start >= n_rest and position[i, 2] < touch_z - depth / 2 and still(i):
            out.append((start, i))
            start, after, out_z = None, "seated", touch_z
    return out


HOLE_SOURCES = ("seated", "nominal", "tf")


def capture(bags, task: str, out_dir, description=None, library: TaskLibrary | None = None,
            hole: str = "seated", config: IngestionConfig | None = None, progress=None,
            stiffness=KINESTHETIC_STIFFNESS, hole_frame: str = "hole", base_frame: str = "base_link") -> Captured:
    """Demonstration bags in ``out_dir`` from the teaching recordings ``bags`` of ``task``."""
    if hole not in HOLE_SOURCES:
        raise ValueError(f"hole must be one of {', '.join(HOLE_SOURCES)}, got {hole!r}")
    k = np.asarray(stiffness, dtype=float)
    if k.shape != (6,) or not np.all(np.isfinite(k)) or not np.all(k > 0):
        raise ValueError(f"stiffness needs 6 finite values > 0 [x y z roll pitch yaw], got {np.ravel(k).tolist()}")
    cfg = config or IngestionConfig.load()
    lib = library or TaskLibrary.load()
    t = lib[task]
    description = description or resolve_robot()
    arm = MujocoArmModel.for_task(t, description)
    mounting = sensor_mounting(t, description)
    nominal = t.nominal_hole_pose.matrix()
    out = Path(out_dir).expanduser().resolve()
    result = Captured()
    bags = [Path(b) for b in bags]
    if not bags:
        raise CaptureError("no teaching recordings given")
    recordings = []            # every bag is read and cut before anything is written
    for path in bags:
        reader = BagReader(path, allow_truncated=True)
        ticks, q = _joint_samples(reader, path, description.joint_names, "/joint_states")
        wrench = _wrenches(reader, ticks, cfg.wrench_topic)
        if wrench is None:
            raise CaptureError(f"bag {path} has no {cfg.wrench_topic}: a teaching recording needs the wrist's wrench")
        zero = np.zeros_like(q[0])
        states = [arm.state(qi, zero) for qi in q]
        pos = np.array([s.position for s in states])
        rot = np.array([s.rotation.copy() for s in states])
        w6 = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
                        m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for m in wrench])
        if not np.all(np.isfinite(w6)):
            raise CaptureError(f"bag {path}: its {cfg.wrench_topic} is not all finite")
        force_base = np.einsum("nij,nj->ni", rot, np.array([mounting.force(w) for w in w6]))
        torque_base = np.einsum("nij,nj->ni", rot, np.array([mounting.torque(w) for w in w6]))
        in_nominal = (pos - nominal[:3, 3]) @ nominal[:3, :3]
        pressing = force_base @ nominal[:3, 2]
        cuts = segments(in_nominal, pressing, t.depth)
        span = ticks_s(ticks, len(ticks) - 1)
        if reader.truncated:
            lost = (f"bag {path} is truncated: {span:.1f} s of recording read, the last {reader.unread_bytes} of "
                    f"{path.stat().st_size} bytes could not be read; {len(cuts)} complete demonstration(s) captured")
            if not cuts or _moving_after(pos, cuts[-1][1]):
                start = ticks_s(ticks, cuts[-1][1]) if cuts else 0.0
                lost += f", the one under way when it breaks off ({start:.1f}-{span:.1f} s) is lost"
            result.warnings.append(lost)
        elif not cuts:
            deepest = _deepest_drop(in_nominal, pressing)
            raise CaptureError(f"bag {path}: the peg never comes to rest in the hole ({deepest}; in the hole = at "
                               f"least {t.depth / 2 * 1e3:g} mm, half the depth of {task}, below where it touched, "
                               f"still for {REST_TIME:g} s)")
        if hole == "tf":
            tree = TransformTree.from_bag(reader)
            holes = [tree.lookup(base_frame, hole_frame, int(ticks[last])) for _, last in cuts]
        else:
            holes = [_seated_hole(pos[last], rot[last], t.depth) if hole == "seated" else nominal for _, last in cuts]
        target_pos, target_rot = equivalent_targets(pos, rot, force_base, torque_base, k)
        recordings.append((path, ticks, q, pos, rot, wrench, target_pos, target_rot, list(zip(cuts, holes))))
    if not any(r[-1] for r in recordings):
        raise CaptureError(f"no complete demonstration in {', '.join(str(b) for b in bags)}: "
                           + "; ".join(result.warnings))
    found = 0
    for path, ticks, q, pos, rot, wrench, target_pos, target_rot, cuts in recordings:
        for (first, last), hole_pose in cuts:
            name = out / f"{task}_demo_{found:02d}.mcap"
            out.mkdir(parents=True, exist_ok=True)
            cut = slice(first, last + 1)
            _write(name, ticks[cut], pos[cut], rot[cut], wrench[cut], q[cut], description.joint_names, hole_pose,
                   target_pos[cut], target_rot[cut], k, cfg)
            row = {"bag": str(name), "source": str(path), "from_s": round(ticks_s(ticks, first), 2),
                   "duration_s": round((last - first) / RATE_HZ, 2), "steps": last - first + 1,
                   "hole_xyz": np.round(hole_pose[:3, 3], 5).tolist()}
            result.demonstrations.append(row)
            found += 1
            if progress:
                progress(row)
    return result


def ticks_s(ticks, i: int) -> float:
    return float(ticks[i] - ticks[0]) * 1e-9


def _moving_after(pos, last: int) -> bool:
    return len(pos) > last + 1 and np.ptp(pos[last + 1:], axis=0).max() > JUMP / 4


def _deepest_drop(in_nominal, force_z) -> str:
    touching = np.flatnonzero(force_z > TOUCH_FORCE)
    if not len(touching):
        return f"it never touches: the contact force never exceeds {TOUCH_FORCE:g} N"
    drop = in_nominal[touching[0], 2] - in_nominal[touching[0]:, 2].min()
    return f"it goes at most {drop * 1e3:.1f} mm below where it touched"


def _seated_hole(position, rotation, depth: float) -> np.ndarray:
    """The hole pose of a seated peg: the TCP's orientation (aligned with the hole), its origin
    ``depth`` above the tip along the hole's axis (the seat is at (0, 0, -depth))."""
    h = np.eye(4)
    h[:3, :3] = rotation
    h[:3, 3] = position + rotation @ np.array([0.0, 0.0, depth])
    return h


def equivalent_targets(position, rotation, force, torque, stiffness):
    """The hand's equivalent spring target per tick (base frame): x - F / k and exp(-tau / k) R,
    with F, tau the contact's force and torque about the TCP (base frame)."""
    k = np.asarray(stiffness, dtype=float)
    target_pos = np.asarray(position) - np.asarray(force) / k[:3]
    target_rot = np.array([rotation_from_vector(-tq / k[3:]) @ r for tq, r in zip(torque, rotation)])
    return target_pos, target_rot


def _write(path: Path, ticks, pos, rot, wrench, q, joint_names, hole_pose, target_pos, target_rot, stiffness,
           cfg: IngestionConfig) -> None:
    part = path.with_name(path.name + ".part")
    w = BagWriter(part)
    try:
        t0 = int(ticks[0])
        w.write(cfg.hole_pose_topic, messages.pose_stamped(hole_pose[:3, 3], hole_pose[:3, :3], t0 * 1e-9), t0)
        for k, tk in enumerate(ticks):
            tk = int(tk)
            w.write(cfg.pose_topic, messages.pose_stamped(pos[k], rot[k], tk * 1e-9), tk)
            w.write(cfg.wrench_topic, wrench[k], tk)
            js = JointState(name=list(joint_names), position=q[k].tolist())
            js.header.stamp = wrench[k].header.stamp
            w.write("/joint_states", js, tk)
            w.write(cfg.target_pose_topic, messages.pose_stamped(target_pos[k], target_rot[k], tk * 1e-9), tk)
            w.write(cfg.target_stiffness_topic, Float64MultiArray(data=[float(v) for v in stiffness]), tk)
    finally:
        w.close()
    os.replace(part, path)
