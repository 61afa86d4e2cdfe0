"""A learned skill as a file a cell loads (issue 34): ``skill.yaml`` (what training writes: task,
hole outline, parameters, provenance), ``best_params.yaml`` (the parameters alone) or the ROS
parameters file training writes beside them (``skill_params.yaml``: ``primitive_policy:
ros__parameters:``, so ``ros2 run ... --ros-args --params-file`` takes it).

``read_skill(path, task, robot)`` gives the parameters and what the file says about where they
fit and how they were trained (the policy's time limit and exits, ``SkillFile.policy``: a skill
learned under the paper's primitives ends its primitives only by eq. 4-7's exits); a missing or
unreadable file, a parameter that is unknown or out of its range (Table 1 and the extension), a
skill of another task or one trained on another arm is refused by name (:class:`SkillFileError`),
and :func:`check_exits` refuses one learned with other exits than a policy's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from primlafd_ros.core.params import ParameterError, PrimitiveParams, named_params
from primlafd_ros.core.skills.error_bound import PAPER_ROTATION, PAPER_TRANSLATION, ErrorBound
from primlafd_ros.core.skills.primitives import PolicyConfig
from primlafd_ros.core.learning.training_config import ends_by_paper_exits
from primlafd_ros.core.resources import read_yaml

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
    policy: PolicyConfig | None = None   # the settings it was trained under, where the file says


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
        trained = {k: values.pop(k) for k in POLICY_PARAMETERS if k in values}
        for other in ("skill", "use_sim_time", "lockstep"):
            values.pop(other, None)
    elif "params" in doc:                                   # skill.yaml
        values = doc["params"]
        file_task = doc.get("task")
        file_robot = (doc.get("provenance") or {}).get("robot")
        config = (doc.get("provenance") or {}).get("config") or {}
        trained = {} if not isinstance(config, dict) else {
            **({"time_limit": config["episode_time_limit"]} if "episode_time_limit" in config else {}),
            **({"paper_exits": ends_by_paper_exits(config["primitives"])} if "primitives" in config else {}),
            **({"pose_error": (config.get("pose_error_mm"), config.get("pose_error_deg"))}
               if "pose_error_mm" in config or "pose_error_deg" in config else {})}
    else:                                                   # best_params.yaml
        values, file_task, file_robot, trained = doc, None, None, {}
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
    return SkillFile(params, None if file_task is None else str(file_task), file_robot, str(path),
                     _policy(trained, path))


def named_skill(spec: str, task: str) -> SkillFile:
    """What ``--params`` names (``primlafd episode``, ``evaluate``): ``expert``, ``mid`` or a file of
    :func:`.params.named_params`; a skill file (``skill.yaml``, the ROS parameters file) is read as
    :func:`read_skill` reads it, its policy settings with it."""
    if spec not in ("expert", "mid") and Path(spec).is_file():
        doc = read_yaml(spec, "parameter file", SkillFileError)
        if isinstance(doc, dict) and ("params" in doc or NODE in doc):
            return read_skill(spec, task)
    return SkillFile(named_params(spec, task), None, None, str(spec))


#: primitive_policy's parameters that set its PolicyConfig
POLICY_PARAMETERS = ("time_limit", "paper_exits", "pose_error_translation", "pose_error_rotation")


def _policy(trained: dict, path) -> PolicyConfig | None:
    if not trained:
        return None
    limit = trained.get("time_limit", PolicyConfig.time_limit)
    exits = trained.get("paper_exits", PolicyConfig.paper_exits)
    if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit > 0:
        raise SkillFileError(f"skill file {path}: its episode time limit must be a positive number of seconds, "
                             f"got {limit!r}")
    if not isinstance(exits, bool):
        raise SkillFileError(f"skill file {path}: paper_exits must be true or false, got {exits!r}")
    try:
        if "pose_error" in trained:                    # skill.yaml: the training's mm and deg
            mm, deg = trained["pose_error"]
            bound = ErrorBound.from_units(PAPER_TRANSLATION * 1e3 if mm is None else mm,
                                          math.degrees(PAPER_ROTATION) if deg is None else deg)
        else:                                          # the ROS parameters file: m and rad
            bound = ErrorBound(trained.get("pose_error_translation", PAPER_TRANSLATION),
                               trained.get("pose_error_rotation", PAPER_ROTATION))
    except (TypeError, ValueError) as exc:
        raise SkillFileError(f"skill file {path}: the pose error it was learned for: {exc}") from None
    return PolicyConfig(time_limit=float(limit), paper_exits=exits, pose_error=bound)


def check_exits(skill: SkillFile, policy: PolicyConfig) -> None:
    """Refuse (by name) a skill learned with other exits than ``policy``'s: a skill of the paper's
    primitives run with the default's early exits (or the reverse) is not the skill that was learned."""
    if skill.policy is not None and skill.policy.paper_exits != policy.paper_exits:
        want = str(skill.policy.paper_exits).lower()
        raise SkillFileError(f"skill file {skill.source} was learned with paper_exits {want}, this policy runs "
                             f"paper_exits {str(policy.paper_exits).lower()}: start primitive_policy with "
                             f"paper_exits:={want}")


def policy_parameters(policy: PolicyConfig) -> dict:
    """``primitive_policy``'s parameters for ``policy`` (those of :data:`POLICY_PARAMETERS`)."""
    return {"time_limit": float(policy.time_limit), "paper_exits": bool(policy.paper_exits),
            "pose_error_translation": float(policy.pose_error.translation),
            "pose_error_rotation": float(policy.pose_error.rotation)}


def write_ros_parameters(path: str | Path, params: PrimitiveParams, task: str,
                         policy: PolicyConfig | None = None) -> Path:
    """``params`` as a ROS 2 parameters file for ``primitive_policy`` (``--params-file``); with
    ``policy`` (the training's), also the time limit and exits it was learned under."""
    values = {"task": task, **(policy_parameters(policy) if policy else {}), **{n: float(v) for n, v in params.items()}}
    path = Path(path)
    path.write_text(yaml.safe_dump({NODE: {"ros__parameters": values}}, sort_keys=False))
    return path
