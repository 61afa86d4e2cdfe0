"""The transform tree a bag's ``/tf`` and ``/tf_static`` hold, looked up as tf2 would.

A real cell publishes the fixture's frame on ``/tf_static`` (or a camera's estimate of it on
``/tf``); a stock recorder keeps both. ``tf2_msgs`` is not needed here: the messages decode from
the bag's own schema (:meth:`primlafd_ros.recording.bags.BagMessage.decode`).

:meth:`TransformTree.lookup` composes the chain ``base -> ... -> frame`` through the frames'
common root; each edge takes its latest transform at or before the time asked (a static one at
any time; before an edge's first transform, its first). Frame names are compared without a
leading ``/``.
"""
from __future__ import annotations

import bisect

import numpy as np

from primlafd_ros.core.transforms import matrix_from_quaternion
from primlafd_ros.recording.bags import BagError, BagReader

TF_TOPICS = ("/tf_static", "/tf")


class TransformError(BagError):
    """A frame the bag's transforms do not hold, or do not connect (named in the message)."""


def _frame(name: str) -> str:
    return name[1:] if name.startswith("/") else name


class TransformTree:
    """Child frame -> (parent, [stamps ns], [4x4]) from a bag's tf topics."""

    def __init__(self, source: str = "transforms"):
        self.source = source
        self._edges: dict[str, tuple[str, list, list]] = {}

    @classmethod
    def from_bag(cls, reader: BagReader) -> "TransformTree":
        tree = cls(f"bag {reader.path}")
        topics = set(reader.topics())
        if not topics & set(TF_TOPICS):
            raise TransformError(f"bag {reader.path} has no /tf or /tf_static (it has "
                                 f"{', '.join(sorted(topics)) or 'nothing'})")
        for m in reader.messages(list(TF_TOPICS)):
            static = m.topic == "/tf_static"
            for t in m.decode().transforms:
                tr, q = t.transform.translation, t.transform.rotation
                tree.add(t.header.frame_id, t.child_frame_id, [tr.x, tr.y, tr.z], [q.w, q.x, q.y, q.z],
                         None if static else m.log_time_ns)
        return tree

    def add(self, parent: str, child: str, translation, quaternion_wxyz, stamp_ns: int | None) -> None:
        """One transform parent -> child; ``stamp_ns`` None: static (valid at every time)."""
        parent, child = _frame(parent), _frame(child)
        p, q = np.asarray(translation, dtype=float), np.asarray(quaternion_wxyz, dtype=float)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))) or abs(np.linalg.norm(q) - 1.0) > 1e-3:
            raise TransformError(f"{self.source}: the transform {parent} -> {child} is not a pose "
                                 f"(translation {p.tolist()}, quaternion {q.tolist()})")
        old = self._edges.get(child)
        if old is not None and old[0] != parent:
            raise TransformError(f"{self.source}: frame {child} has two parents, {old[0]} and {parent}")
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = matrix_from_quaternion(q), p
        stamps, poses = old[1:] if old else ([], [])
        at = len(stamps) if stamp_ns is None else bisect.bisect_right(stamps, stamp_ns)
        stamps.insert(at, -1 if stamp_ns is None else int(stamp_ns))
        poses.insert(at, m)
        self._edges[child] = (parent, stamps, poses)

    def frames(self) -> list[str]:
        return sorted(set(self._edges) | {e[0] for e in self._edges.values()})

    def _to_root(self, frame: str, time_ns: int) -> tuple[list[str], np.ndarray]:
        chain, m = [frame], np.eye(4)
        while frame in self._edges:
            parent, stamps, poses = self._edges[frame]
            i = max(bisect.bisect_right(stamps, time_ns) - 1, 0)
            m = poses[i] @ m
            frame = parent
            if frame in chain:
                raise TransformError(f"{self.source}: the transforms form a loop through {frame}")
            chain.append(frame)
        return chain, m

    def lookup(self, base: str, frame: str, time_ns: int) -> np.ndarray:
        """4x4 pose of ``frame`` in ``base`` at ``time_ns``."""
        base, frame = _frame(base), _frame(frame)
        known = self.frames()
        for name in (base, frame):
            if name not in known:
                raise TransformError(f"{self.source}: no frame {name!r} in its transforms "
                                     f"(frames: {', '.join(known) or 'none'})")
        chain_b, root_b = self._to_root(base, time_ns)
        chain_f, root_f = self._to_root(frame, time_ns)
        if chain_b[-1] != chain_f[-1]:
            raise TransformError(f"{self.source}: frame {frame!r} is not connected to {base!r} (their roots: "
                                 f"{chain_f[-1]!r} and {chain_b[-1]!r})")
        return np.linalg.inv(root_b) @ root_f
