"""The task library: hole shapes, pegs, depths, success conditions, nominal hole poses.

A task is what the paper calls the task information T (§3.2): the peg and hole geometry, the
nominal (estimated) hole pose that defines the primitives' task frame, and the success
condition ||x_tip - x_seated|| < epsilon of the insertion primitive (eq. 7).
"""
from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from primlafd_ros.core.tasks import geometry
from primlafd_ros.core.tasks.geometry import GeometryError
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.transforms import rpy_to_matrix
from primlafd_ros.core.resources import read_yaml

_TASK_KEYS = {"description", "peg", "hole", "clearance", "depth", "success_tolerance",
              "peg_length", "curve_tolerance", "nominal_hole_pose"}


#: the paper's printed peg-hole pairs have 1 mm clearance (§4.1)
DEFAULT_CLEARANCE = 0.001


class TaskError(ValueError):
    """A task that is unknown or badly specified; the message names the task and the field."""


@dataclass(frozen=True)
class Pose:
    """A pose as position (m) and roll-pitch-yaw (rad, extrinsic x-y-z: R = Rz Ry Rx)."""

    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]

    def matrix(self) -> np.ndarray:
        t = np.eye(4)
        t[:3, :3] = rpy_to_matrix(self.rpy)
        t[:3, 3] = self.xyz
        return t

    def as_dict(self) -> dict:
        return {"xyz": list(self.xyz), "rpy_deg": [math.degrees(a) for a in self.rpy]}


#: where a trial starts, relative to the nominal hole frame: above and beside it, yawed (the
#: simulator's reset puts the arm there; on a real cell the policy's retraction brings it back)
START_OFFSET = Pose(xyz=(-0.04, 0.03, 0.08), rpy=(0.0, 0.0, math.radians(15.0)))


@dataclass(frozen=True)
class Task:
    name: str
    description: str
    peg: np.ndarray = field(repr=False)        # (N, 2) CCW outline in the hole frame, m
    hole: np.ndarray = field(repr=False)       # (M, 2) CCW outline in the hole frame, m
    depth: float                               # insertion depth to the seat, m
    success_tolerance: float                   # m
    peg_length: float                          # m
    nominal_hole_pose: Pose

    @property
    def clearance(self) -> float:
        """Diametral clearance measured on the outlines (m)."""
        return geometry.clearance(self.peg, self.hole)

    def seated_tip_in_hole(self) -> np.ndarray:
        """Peg-tip position of the seated peg, in the hole frame."""
        return np.array([0.0, 0.0, -self.depth])

    def is_seated(self, tip_in_hole: np.ndarray) -> bool:
        """The success condition: the peg tip within ``success_tolerance`` of the seat."""
        return bool(np.linalg.norm(np.asarray(tip_in_hole) - self.seated_tip_in_hole()) < self.success_tolerance)

    def summary(self) -> dict:
        return {"name": self.name, "description": self.description,
                "peg": self.peg.tolist(), "hole": self.hole.tolist(),
                "clearance_mm": round(self.clearance * 1e3, 4), "depth": self.depth,
                "success_tolerance": self.success_tolerance,
                "nominal_hole_pose": self.nominal_hole_pose.as_dict()}


def _number(spec: dict, key: str, where: str, positive: bool = True) -> float:
    if key not in spec:
        raise TaskError(f"{where}: missing field '{key}'")
    try:
        v = float(spec[key])
    except (TypeError, ValueError):
        raise TaskError(f"{where}: '{key}' must be a number, got {spec[key]!r}") from None
    if not math.isfinite(v) or (positive and v <= 0):
        raise TaskError(f"{where}: '{key}' must be a finite positive number, got {spec[key]!r}")
    return v


def _pose(spec, where: str) -> Pose:
    try:
        xyz = tuple(float(v) for v in spec["xyz"])
        rpy = tuple(math.radians(float(v)) for v in spec.get("rpy_deg", (0, 0, 0)))
    except (TypeError, KeyError, ValueError):
        raise TaskError(f"{where}: 'nominal_hole_pose' needs xyz: [x, y, z] and rpy_deg: [r, p, y]") from None
    if len(xyz) != 3 or len(rpy) != 3 or not all(map(math.isfinite, xyz + rpy)):
        raise TaskError(f"{where}: 'nominal_hole_pose' needs 3 finite xyz and 3 finite rpy_deg values")
    return Pose(xyz, rpy)


def build_task(name: str, spec: dict, defaults: dict | None = None) -> Task:
    """Make a :class:`Task` from its YAML mapping (merged over ``defaults``)."""
    where = f"task '{name}'"
    if not isinstance(spec, dict):
        raise TaskError(f"{where}: expected a mapping of fields")
    unknown = set(spec) - _TASK_KEYS
    if unknown:
        raise TaskError(f"{where}: unknown field(s) {sorted(unknown)}; known: {sorted(_TASK_KEYS)}")
    s = {**(defaults or {}), **spec}
    for key in ("peg", "depth", "success_tolerance", "peg_length", "nominal_hole_pose"):
        if key not in s:
            raise TaskError(f"{where}: missing field '{key}'")
    tol = _number(s, "curve_tolerance", where) if "curve_tolerance" in s else geometry.DEFAULT_CURVE_TOLERANCE
    try:
        peg_spec = dict(s["peg"])
        if "generator" in peg_spec and "tolerance" in _accepts(peg_spec["generator"]):
            peg_spec.setdefault("tolerance", tol)
        peg = geometry.generate(peg_spec, f"{where} peg")
        if "hole" in s:
            hole = geometry.generate(dict(s["hole"]), f"{where} hole")
        else:
            hole = geometry.offset_outline(peg, _number({"clearance": DEFAULT_CLEARANCE, **s}, "clearance", where) / 2)
    except GeometryError as exc:
        raise TaskError(str(exc)) from None
    except (TypeError, ValueError) as exc:
        raise TaskError(f"{where}: {exc}") from None
    task = Task(name=name, description=str(s.get("description", "")), peg=peg, hole=hole,
                depth=_number(s, "depth", where), success_tolerance=_number(s, "success_tolerance", where),
                peg_length=_number(s, "peg_length", where), nominal_hole_pose=_pose(s["nominal_hole_pose"], where))
    if task.clearance <= 0:
        raise TaskError(f"{where}: the peg does not fit inside the hole")
    if task.peg_length <= task.depth:
        raise TaskError(f"{where}: peg_length ({task.peg_length}) must exceed depth ({task.depth})")
    return task


def _tasks_document(path: Path) -> dict:
    doc = read_yaml(path, "tasks file", TaskError)
    if not isinstance(doc, dict) or not isinstance(doc.get("tasks"), dict) or not doc["tasks"]:
        raise TaskError(f"tasks file {path}: expected a 'tasks:' mapping of name -> task")
    if not isinstance(doc.get("defaults") or {}, dict):
        raise TaskError(f"tasks file {path}: 'defaults:' must be a mapping of field -> value")
    return doc


def _accepts(generator: str) -> set[str]:
    fn = geometry.GENERATORS.get(generator)
    return set(inspect.signature(fn).parameters) if fn else set()


class TaskLibrary:
    """Tasks by name, loaded from a YAML file of the ``config/tasks.yaml`` format."""

    def __init__(self, tasks: dict[str, Task], source: str = "<memory>"):
        self._tasks = dict(tasks)
        self.source = source

    @classmethod
    def load(cls, path: str | Path | None = None) -> "TaskLibrary":
        """The tasks of ``path`` (default: the package's ``config/tasks.yaml``). A user's file
        inherits the package's ``defaults:`` (depth, clearance, nominal hole pose, ...): its own
        ``defaults:`` and each task's fields override them key by key."""
        package = config_path("tasks.yaml")
        path = Path(path) if path else package
        doc = _tasks_document(path)
        defaults = doc.get("defaults") or {}
        if path.resolve() != package.resolve():
            defaults = {**(_tasks_document(package).get("defaults") or {}), **defaults}
        return cls({str(n): build_task(str(n), spec, defaults) for n, spec in doc["tasks"].items()}, str(path))

    def __getitem__(self, name: str) -> Task:
        try:
            return self._tasks[name]
        except KeyError:
            raise TaskError(f"unknown task {name!r}; known tasks: {', '.join(self._tasks)}") from None

    def __contains__(self, name) -> bool:
        return name in self._tasks

    def __iter__(self) -> Iterator[str]:
        return iter(self._tasks)

    def __len__(self) -> int:
        return len(self._tasks)

    def names(self) -> list[str]:
        return list(self._tasks)
