"""``bag_recorder``: record topics to rosbag2-style MCAP files, raw (serialized) so 1 kHz topics
cost no deserialisation.

``~/start`` (Trigger) opens ``output_dir/file_name`` (a name with a timestamp when
``file_name`` is empty), once every recorded topic with publishers, and each recorded one of
``wait_for_topics`` (default the robot's state and the TCP pose), is matched with its
publishers (up to ``match_timeout`` s, then it records and warns, naming them); ``~/stop`` closes the file and answers with its path and message count.
The node subscribes to ``topics`` as they appear and keeps its subscriptions between recordings:
a subscription created at ``~/start`` would miss the first messages until DDS matches it on the
publisher's side (measured: a demonstration's first 0.5 s lost under load), while one that lives
on records from the instant ``~/start`` answers. While idle nothing takes their messages (they
sit on a second node; DDS keeps the last ``depth``): ~5 % of a core, not the ~0.9 core of
taking 3 kHz of messages in Python. While recording, an ``EventsExecutor`` thread takes them
(~0.2 core, 0.31x the Python executor's; ``benchmarks/recorder.py``). ``~/start`` drops what
queued while idle, except a latched topic's last message (a hole pose published at a reset),
which opens the recording as a new latched subscription would have received it. The file is
complete after ``~/stop`` and after SIGINT/SIGTERM; its content up to the last flush (every
``flush_period`` s) survives a kill -9.
A ``file_name`` that would land outside ``output_dir`` is refused.
"""
from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_srvs.srv import Trigger

from primlafd_ros.recording.bags import BagWriter, message_class
from primlafd_ros.ros import node_main
from primlafd_ros.ros.side_node import SideNode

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
        self.declare_parameter("match_timeout", 2.0)    # s ~/start waits for DDS to match new topics
        self.declare_parameter("wait_for_topics", ["/joint_states", "/ft_sensor/wrench", "/ee_pose"])
        self.create_service(Trigger, "~/start", self.on_start)
        self.create_service(Trigger, "~/stop", self.on_stop)
        self.create_timer(0.2, self.subscribe_new_topics)
        self.writer: BagWriter | None = None
        # the subscriptions' own node: spun only while recording (no remapping: one name per process)
        self.taps = SideNode(self, "_taps")
        self._writing = threading.Lock()        # the writer: the taps thread writes, this one adds topics
        self.subs = {}
        self.types: dict[str, str] = {}
        self.latched: dict[str, bytes | None] = {}     # latched topic -> its last message, kept while idle
        self.recording: set[str] = set()               # the topics of the file being written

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
        self.recording = set(self.get_parameter("topics").value)
        self._wait_until_matched(float(self.get_parameter("match_timeout").value))
        now = self.get_clock().now().nanoseconds
        for topic in sorted(self.subs):
            last = _drain(self.subs[topic])              # queued while idle: before this recording
            if topic in self.latched and last is not None:
                self.latched[topic] = last
            if topic in self.recording:
                self.writer.add_topic(topic, self.types[topic])
                if self.latched.get(topic) is not None:
                    self.writer.write(topic, self.latched[topic], now)
        self.taps.start()          # the recording's messages: in the side node's EventsExecutor thread
        response.success, response.message = True, str(path)
        return response

    def _wait_until_matched(self, timeout: float) -> None:
        """Up to ``timeout`` s until every recorded topic that has publishers, and each of
        ``wait_for_topics`` that is recorded, has a subscription matched with its publishers: in
        a graph just started a topic is found (and then matched) a moment after it appears, and
        its first messages would be lost (measured: a demonstration's first 0.2 s of /ee_pose,
        the first over a fresh graph, the controller then seconds old)."""
        required = set(self.get_parameter("wait_for_topics").value) & self.recording
        end = time.monotonic() + timeout
        while True:
            self.subscribe_new_topics()
            behind = sorted(t for t in self.recording if (t in required or self.count_publishers(t) > 0) and
                            (t not in self.subs or self.subs[t].get_publisher_count() < max(1, self.count_publishers(t))))
            if not behind:
                return
            if time.monotonic() > end:
                self.get_logger().warning(f"recording without a publisher matched on {', '.join(behind)} "
                                          f"after {timeout:g} s")
                return
            time.sleep(0.01)

    def subscribe_new_topics(self) -> None:
        wanted = set(self.get_parameter("topics").value)
        for topic, types in self.get_topic_names_and_types():
            if topic in wanted and topic not in self.subs and types:
                publishers = self.get_publishers_info_by_topic(topic)
                if not publishers:          # known only from subscribers so far: wait for a publisher
                    continue
                type_name = types[0]
                # latched publishers (a hole pose, a fault) are heard only with a latched subscription
                latched = any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in publishers)
                qos = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                                 else DurabilityPolicy.VOLATILE)
                self.types[topic] = type_name
                if latched:
                    self.latched[topic] = None
                with self._writing:
                    if self.writer is not None and topic in self.recording:
                        self.writer.add_topic(topic, type_name)
                self.subs[topic] = self.taps.node.create_subscription(
                    _msg_class(type_name), topic, lambda data, t=topic: self.on_message(t, data), qos, raw=True)

    def on_message(self, topic: str, data: bytes) -> None:
        if topic in self.latched:
            self.latched[topic] = data
        with self._writing:
            if self.writer is not None and topic in self.recording:
                self.writer.write(topic, data, self.get_clock().now().nanoseconds)

    def _close(self) -> dict:
        self.taps.stop()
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
        self.taps.destroy()
        super().destroy_node()


def _drain(sub):
    """Take and drop what queued on ``sub``; the last message taken (raw), or None."""
    last = None
    with sub.handle:
        while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
            last = taken[0]
    return last


def _msg_class(type_name: str):
    return message_class(type_name)


def main(args=None) -> None:
    node_main.run(BagRecorder, "bag_recorder", args)


if __name__ == "__main__":
    main()
