"""The ``pose_error_translation`` (m) / ``pose_error_rotation`` (rad) parameters of
``mujoco_bridge`` (the simulated hole's error bound) and ``primitive_policy`` (the bound the
policy is told): declared, read and checked alike (:class:`.core.skills.error_bound.ErrorBound`;
the command line's ``--pose-error MM,DEG``)."""
from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

from primlafd_ros.core.robot.pose_error import Perturbation
from primlafd_ros.core.skills.error_bound import ErrorBound

NAMES = ("pose_error_translation", "pose_error_rotation")


def declare(node, what: str, default: ErrorBound = ErrorBound()) -> None:
    """Declare both on ``node``; ``what`` says what the bound bounds (the descriptions)."""
    node.declare_parameter(NAMES[0], float(default.translation), ParameterDescriptor(
        description=f"m: +- bound per axis (x, y, z) on {what} (--pose-error MM,DEG)"))
    node.declare_parameter(NAMES[1], float(default.rotation), ParameterDescriptor(
        description=f"rad: +- bound per axis (roll, pitch, yaw) on {what}"))


def bound(node, changed: dict | None = None) -> ErrorBound:
    """The bound of the node's parameters (``changed``: values being set); ValueError naming a bad one."""
    changed = changed or {}
    values = [changed.get(k, node.get_parameter(k).value) for k in NAMES]
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
        raise ValueError(f"{NAMES[0]} / {NAMES[1]} must be numbers, got {values}")
    return ErrorBound(float(values[0]), float(values[1]))


def perturbation(node) -> Perturbation:
    """The simulated hole's per-seed error, drawn inside the node's bound (``mujoco_bridge``)."""
    return Perturbation.of(bound(node))


def check(node, params) -> SetParametersResult:
    """An ``on_set_parameters`` callback: a bound that is not finite and >= 0 is refused by name."""
    changed = {p.name: p.value for p in params}
    if any(k in changed for k in NAMES):
        try:
            bound(node, changed)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
    return SetParametersResult(successful=True)
