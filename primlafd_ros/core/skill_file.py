"""A learned skill as a file a cell loads (issue 34): ``skill.yaml`` (what training writes: task,
hole outline, parameters, provenance), ``best_params.yaml`` (the parameters alone) or the ROS
parameters file training writes beside them (``skill_params.yaml``: ``primitive_policy:
ros__parameters:``, so ``ros2 run ... --ros-args --params-file`` takes it).

``read_skill(path, task, robot)`` gives the parameters and what the file says about where they
fit; a missing or unreadable file, a parameter that is unknown or out of its range (Table 1 and
the extension), a skill of another task or one trained on another arm is refused by name
(:class:`SkillFileError`).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from primlafd_ros.core.params import ParameterError, PrimitiveParams
from primlafd_ros.core.yamlio import read_yaml

NODE = "primitive_policy"
ROS_PARAMETERS_FILE = "skill_params.yaml"


class SkillFileError(ValueError):
    """A skill file that cannot be used by this node, and why."""


@dataclass(frozen=True)
class SkillFile:
    params: PrimitiveParams
    task: str | None          # the task it was learned on, where the file says
    robot: str | None         # the robot description it was trained with, where the file says
    source: str


def _robot_name(source: str | None) -> str | None:
    return None if not source else Path(str(source)).name


def read_skill(path: str | Path, task: str | None = None, robot: str | None = None) -> SkillFile:
    """The skill in ``path``, checked against the node's ``task`` and ``robot`` (its description
    file) where both it and the file name one."""
    if not str(path):
        raise SkillFileError("no skill file given")
    if not Path(path).is_file():
        raise SkillFileError(f"skill file {path} does not exist")
    doc = read_yaml(path, "skill file", SkillFileError)
    if not isinstance(doc, dict):
        raise SkillFileError(f"skill file {path}: expected a mapping (skill.yaml, best_params.yaml or a "
                             f"ROS parameters file), got {type(doc).__name__}")
    if NODE in doc and isinstance(doc[NODE], dict) and "ros__parameters" in doc[NODE]:
        values = dict(doc[NODE]["ros__parameters"] or {})
        file_task, file_robot = values.pop("task", None), None
        for other in ("skill", "use_sim_time", "lockstep"):
            values.pop(other, None)
    elif "params" in doc:                                   # skill.yaml
        values = doc["params"]
        file_task = doc.get("task")
        file_robot = (doc.get("provenance") or {}).get("robot")
    else:                                                   # best_params.yaml
        values, file_task, file_robot = doc, None, None
    if not isinstance(values, dict):
        raise SkillFileError(f"skill file {path}: its parameters are not a mapping of names to values")
    try:
        params = PrimitiveParams(values)
    except ParameterError as exc:
        raise SkillFileError(f"skill file {path}: {exc}") from None
    if task is not None and file_task is not None and str(file_task) != task:
        raise SkillFileError(f"skill file {path} is a skill of task {file_task!r}, this node runs {task!r}")
    if robot is not None and file_robot is not None and _robot_name(file_robot) != _robot_name(robot):
        raise SkillFileError(f"skill file {path} was trained on the arm {_robot_name(file_robot)!r}, this node "
                             f"drives {_robot_name(robot)!r}")
    return SkillFile(params, None if file_task is None else str(file_task), file_robot, str(path))


def write_ros_parameters(path: str | Path, params: PrimitiveParams, task: str) -> Path:
    """``params`` as a ROS 2 parameters file for ``primitive_policy`` (``--params-file``)."""
    values = {"task": task, **{n: float(v) for n, v in params.items()}}
    path = Path(path)
    path.write_text(yaml.safe_dump({NODE: {"ros__parameters": values}}, sort_keys=False))
    return path
