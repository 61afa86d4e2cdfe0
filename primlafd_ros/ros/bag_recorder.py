"""``bag_recorder``: record topics to rosbag2-style MCAP files, raw (serialized) so 1 kHz topics
cost no deserialisation.

``~/start`` (Trigger) opens ``output_dir/file_name`` (a name with a timestamp when
``file_name`` is empty) and subscribes to ``topics`` as they appear; ``~/stop`` closes the file
and answers with its path and message count. The file is complete after ``~/stop`` and after
SIGINT/SIGTERM; its content up to the last flush (every ``flush_period`` s) survives a kill -9.
A ``file_name`` that would land outside ``output_dir`` is refused.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_srvs.srv import Trigger

from ..bags import BagWriter
from . import node_main

DEFAULT_TOPICS = ["/joint_states", "/ft_sensor/wrench", "/ee_pose", "/impedance_controller/target_pose",
                  "/impedance_controller/target_stiffness", "/primitive_policy/state", "/demonstrator/state",
                  "/mujoco_bridge/hole_pose", "/primitive_policy/hole_estimate", "/clock"]


class BagRecorder(Node):
    def __init__(self, **kwargs):
        super().__init__("bag_recorder", **kwargs)
        self.declare_parameter("output_dir", "bags")
        self.declare_parameter("file_name", "")
        self.declare_parameter("topics", DEFAULT_TOPICS)
        self.declare_parameter("flush_period", 0.5)
        self.create_service(Trigger, "~/start", self.on_start)
        self.create_service(Trigger, "~/stop", self.on_stop)
        self.create_timer(0.2, self.subscribe_new_topics)
        self.writer: BagWriter | None = None
        self.subs = {}

    def _target(self) -> Path:
        out = Path(self.get_parameter("output_dir").value).expanduser().resolve()
        name = self.get_parameter("file_name").value or time.strftime("trial_%Y%m%d_%H%M%S.mcap")
        path = (out / name).resolve()
        if not path.is_relative_to(out):
            raise ValueError(f"refusing to write {path}: outside output_dir {out}")
        if path.suffix != ".mcap":
            raise ValueError(f"file_name must end in .mcap, got {name!r}")
        return path

    def on_start(self, request, response):
        if self.writer is not None:
            response.success, response.message = False, f"already recording {self.writer.path}"
            return response
        try:
            path = self._target()
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = BagWriter(path, flush_period=float(self.get_parameter("flush_period").value))
        except (OSError, ValueError) as exc:
            response.success, response.message = False, f"not recording: {exc}"
            self.get_logger().error(response.message)
            return response
        self.subscribe_new_topics()
        response.success, response.message = True, str(path)
        return response

    def subscribe_new_topics(self) -> None:
        if self.writer is None:
            return
        wanted = set(self.get_parameter("topics").value)
        for topic, types in self.get_topic_names_and_types():
            if topic in wanted and topic not in self.subs and types:
                publishers = self.get_publishers_info_by_topic(topic)
                if not publishers:          # known only from subscribers so far: wait for a publisher
                    continue
                type_name = types[0]
                self.writer.add_topic(topic, type_name)
                # latched publishers (a hole pose, a fault) are heard only with a latched subscription
                latched = any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in publishers)
                qos = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                                 else DurabilityPolicy.VOLATILE)
                self.subs[topic] = self.create_subscription(
                    _msg_class(type_name), topic, lambda data, t=topic: self.on_message(t, data), qos, raw=True)

    def on_message(self, topic: str, data: bytes) -> None:
        if self.writer is not None:
            self.writer.write(topic, data, self.get_clock().now().nanoseconds)

    def _close(self) -> dict:
        for sub in self.subs.values():
            self.destroy_subscription(sub)
        self.subs = {}
        info = {"path": str(self.writer.path), "messages": self.writer.count}
        self.writer.close()
        self.writer = None
        return info

    def on_stop(self, request, response):
        if self.writer is None:
            response.success, response.message = False, "not recording"
            return response
        response.success, response.message = True, json.dumps(self._close())
        return response

    def destroy_node(self):
        if self.writer is not None:    # SIGINT / SIGTERM: finish the file
            self._close()
        super().destroy_node()


def _msg_class(type_name: str):
    from ..bags import message_class
    return message_class(type_name)


def main(args=None) -> None:
    node_main.run(BagRecorder, "bag_recorder", args)


if __name__ == "__main__":
    main()
