"""``primitive_policy``: the insertion primitives of paper §3.2 at 10 Hz on sim time.

``~/execute`` (std_srvs/Trigger) runs one episode and answers when it ends: ``success`` is the
policy's own success condition, ``message`` is JSON {success, duration_s, termination,
primitives}. The 21 Table-1 parameters and the default preset's extension (the guided search
and aligning insertion: ``search_lead_depth``, ``search_dip_depth``, ``search_dwell_time``,
``alignment_gain``; 0 = eq. 6-7) are declared parameters whose descriptors carry their ranges,
so ROS itself refuses an out-of-range ``ros2 param set``; each episode uses the values at its
start. Subscribes ``ee_pose`` and ``ft_sensor/wrench``; publishes
``impedance_controller/target_pose``, ``impedance_controller/target_stiffness`` and ``~/state``
(the active primitive). If the controller stops sending ``ee_pose`` for ``observation_timeout``
wall-clock seconds mid-episode, the episode ends with termination ``no_observations``.
"""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor

from ..core.params import NAMES, SPECS, ParameterError, PrimitiveParams
from ..core.primitives import InsertionPolicy, PolicyConfig
from ..resources import config_path
from ..sim.scene import sensor_mounting
from . import node_main
from .skill_node import SkillNode


def default_params(task: str) -> PrimitiveParams:
    """The task's hand-found expert set if there is one, else the Table-1 mid-range."""
    try:
        return PrimitiveParams.load(config_path("expert_params.yaml"), key=task)
    except ParameterError:
        return PrimitiveParams.mid_range()


class PrimitivePolicyNode(SkillNode):
    SERVICE = "~/execute"

    def __init__(self, **kwargs):
        super().__init__("primitive_policy", **kwargs)
        self.declare_parameter("time_limit", PolicyConfig.time_limit)
        defaults = default_params(self.get_parameter("task").value)
        for name in NAMES:
            s = SPECS[name]
            where = "Table 1" if s.table_1 else "default preset's extension of Table 1; 0 = eq. 6-7"
            self.declare_parameter(name, defaults[name], ParameterDescriptor(
                description=f"{s.symbol} [{s.unit}]: {s.description} ({where})",
                floating_point_range=[FloatingPointRange(from_value=s.low, to_value=s.high, step=0.0)]))
        self.config = PolicyConfig(time_limit=float(self.get_parameter("time_limit").value))

    def make_skill(self) -> InsertionPolicy:
        params = PrimitiveParams({n: self.get_parameter(n).value for n in NAMES})
        task = self.task()
        return InsertionPolicy(params, task, self.config, sensor=sensor_mounting(task))


def main(args=None) -> None:
    node_main.run(PrimitivePolicyNode, "primitive_policy", args)


if __name__ == "__main__":
    main()
