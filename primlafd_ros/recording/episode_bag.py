"""An in-process episode written to MCAP with the topics, types and rates the node graph uses,
so one reader (and Foxglove) serves both: 1 kHz ``/joint_states``, ``/ft_sensor/wrench``,
``/clock``; 10 Hz ``/ee_pose``, the controller targets and ``/primitive_policy/state``; and the
true hole pose on ``/mujoco_bridge/hole_pose`` at the start, as the bridge latches it.

``full_rate=False`` keeps only the 10 Hz topics (and the wrench at 10 Hz): what ingestion and
the plots read, at a fraction of the cost (training writes one bag per trial). ``stock=True``
keeps only what a stock recorder on a real cell writes: 1 kHz ``/joint_states``,
``/ft_sensor/wrench`` and ``/clock`` (a kinesthetic teaching recording for ``demos capture``)."""
from __future__ import annotations

from std_msgs.msg import Float64MultiArray, String

from primlafd_ros.recording import messages
from primlafd_ros.recording.bags import BagWriter


class EpisodeBag:
    def __init__(self, path, joint_names, ft_frame_id: str = "ft_sensor", hole_pose=None, full_rate: bool = True,
                 stock: bool = False):
        self.writer = BagWriter(path)
        self.names, self.frame, self.full_rate, self.stock = list(joint_names), ft_frame_id, full_rate or stock, stock
        self.hole_pose = hole_pose          # 4x4 true hole pose, written with the first sample

    def begin(self, hole_pose) -> None:
        """Called by the runner after the reset with the trial's true hole pose."""
        self.hole_pose = hole_pose

    def __call__(self, state, arm_state, command, active) -> None:
        t = int(round(state.time * 1e9))
        w = self.writer
        if self.hole_pose is not None and not self.stock:
            h, self.hole_pose = self.hole_pose, None
            w.write("/mujoco_bridge/hole_pose", messages.pose_stamped(h[:3, 3], h[:3, :3], state.time), t)
        if self.full_rate:
            w.write("/clock", messages.clock(state.time), t)
            w.write("/joint_states", messages.joint_state(state, self.names), t)
        if self.full_rate or command is not None:
            w.write("/ft_sensor/wrench", messages.wrench(state, self.frame), t)
        if command is not None and not self.stock:
            w.write("/ee_pose", messages.pose_stamped(arm_state.position, arm_state.rotation, state.time), t)
            w.write("/impedance_controller/target_pose",
                    messages.pose_stamped(command.position, command.rotation, state.time), t)
            w.write("/impedance_controller/target_stiffness", Float64MultiArray(data=command.stiffness.tolist()), t)
            w.write("/primitive_policy/state", String(data=active), t)

    def close(self) -> dict:
        self.writer.close()
        return {"path": str(self.writer.path), "messages": self.writer.count}
