"""An in-process episode written to MCAP with the topics, types and rates the node graph uses,
so one reader (and Foxglove) serves both: 1 kHz ``/joint_states``, ``/ft_sensor/wrench``,
``/clock``; 10 Hz ``/ee_pose``, the controller targets and ``/primitive_policy/state``."""
from __future__ import annotations

from std_msgs.msg import Float64MultiArray, String

from ..bags import BagWriter
from . import messages


class EpisodeBag:
    def __init__(self, path, joint_names, ft_frame_id: str = "ft_sensor"):
        self.writer = BagWriter(path)
        self.names, self.frame = list(joint_names), ft_frame_id

    def __call__(self, state, arm_state, command, active) -> None:
        t = int(round(state.time * 1e9))
        w = self.writer
        w.write("/clock", messages.clock(state.time), t)
        w.write("/joint_states", messages.joint_state(state, self.names), t)
        w.write("/ft_sensor/wrench", messages.wrench(state, self.frame), t)
        if command is not None:
            w.write("/ee_pose", messages.pose_stamped(arm_state.position, arm_state.rotation, state.time), t)
            w.write("/impedance_controller/target_pose",
                    messages.pose_stamped(command.position, command.rotation, state.time), t)
            w.write("/impedance_controller/target_stiffness", Float64MultiArray(data=command.stiffness.tolist()), t)
            w.write("/primitive_policy/state", String(data=active), t)

    def close(self) -> dict:
        self.writer.close()
        return {"path": str(self.writer.path), "messages": self.writer.count}
