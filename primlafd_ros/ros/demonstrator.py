"""``demonstrator``: a simulated person guiding the arm through one insertion
(``core.demonstrator``), for recording demonstrations over the node graph.

``~/demonstrate`` (Trigger) runs one demonstration and answers JSON {success, duration_s,
termination}. The person sees the hole, roughly: ``hole_xyz`` / ``hole_quaternion`` (w, x, y, z)
are its true pose (from the simulation's ``~/evaluate``; on a real cell a person simply looks),
and their estimate of it is off by a few mm, drawn from ``seed`` like their pace and pauses.

``hand:=true``: kinesthetic teaching. The person's hand pulls the tool (the bridge's
``~/hand_target`` + ``~/hand_stiffness``: a spring with their stiffness, applied to the teaching
handle every step) while the controller is in teach mode (``impedance_controller/teach`` is
called on before and off after each demonstration); the controller's targets are not used.
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from primlafd_ros.core.skills.demonstrator import Demonstrator
from primlafd_ros.core.transforms import matrix_from_quaternion
from primlafd_ros.ros import node_main
from primlafd_ros.ros.skill_node import SkillNode


class DemonstratorNode(SkillNode):
    SERVICE = "~/demonstrate"

    def __init__(self, **kwargs):
        super().__init__("demonstrator", **kwargs)
        self.declare_parameter("seed", 0)
        self.declare_parameter("hole_xyz", [0.0, 0.0, 0.0])
        self.declare_parameter("hole_quaternion", [1.0, 0.0, 0.0, 0.0])
        self.declare_parameter("hand", False)
        self.declare_parameter("teach_timeout", 5.0)     # s for impedance_controller/teach to answer
        qos = QoSProfile(depth=10)
        self.targets = (self.pub_pose, self.pub_k)
        self.hand = (self.create_publisher(PoseStamped, "mujoco_bridge/hand_target", qos),
                     self.create_publisher(Float64MultiArray, "mujoco_bridge/hand_stiffness", qos))
        self.teach = self.create_client(SetBool, "impedance_controller/teach",
                                        callback_group=MutuallyExclusiveCallbackGroup())

    async def on_run(self, request, response):
        if not self.get_parameter("hand").value:
            self.pub_pose, self.pub_k = self.targets
            self.tick_kind = "target"
            return await self.run_skill(self.make_skill, response)
        if self.skill is not None:        # before touching teach mode: that episode's hand is on the arm
            return self._refuse(response, "an episode is already running")
        problem = await self._teach(True)
        if problem:
            return self._refuse(response, problem)
        self.pub_pose, self.pub_k = self.hand
        self.tick_kind = "hand"            # the bridge waits for the hand's aim, not a controller target
        try:
            return await self.run_skill(self.make_skill, response)
        finally:
            self.pub_k.publish(Float64MultiArray(data=[0.0] * 6))        # let go
            problem = await self._teach(False)
            if problem:
                self.get_logger().error(problem)

    async def _teach(self, on: bool) -> str:
        """Teach mode on or off; "" or what went wrong."""
        timeout = float(self.get_parameter("teach_timeout").value)
        if not self.teach.wait_for_service(timeout_sec=timeout):
            return f"impedance_controller/teach did not answer within {timeout:g} s: is the controller running?"
        answer = await self.teach.call_async(SetBool.Request(data=on))
        return "" if answer.success else f"impedance_controller/teach refused: {answer.message}"

    def make_skill(self) -> Demonstrator:
        xyz = np.asarray(self.get_parameter("hole_xyz").value, dtype=float)
        quat = np.asarray(self.get_parameter("hole_quaternion").value, dtype=float)
        if xyz.shape != (3,) or quat.shape != (4,) or not np.all(np.isfinite(np.r_[xyz, quat])) \
                or np.linalg.norm(quat) < 1e-9:
            raise ValueError("hole_xyz needs 3 and hole_quaternion 4 finite values")
        hole = np.eye(4)
        hole[:3, :3], hole[:3, 3] = matrix_from_quaternion(quat), xyz
        return Demonstrator(self.task(), hole, int(self.get_parameter("seed").value))


def main(args=None) -> None:
    node_main.run(DemonstratorNode, "demonstrator", args)


if __name__ == "__main__":
    main()
