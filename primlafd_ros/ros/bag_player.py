"""``bag_player``: MCAP replay for demonstration capture.

``~/play`` (Trigger) replays the ``bag`` parameter's topics (all, or ``topics``) with their
original timing scaled by ``rate``, publishing the recorded CDR bytes as they are; a bag that
holds ``/clock`` (a simulation recording) brings its sim time along, so nodes with
``use_sim_time`` follow it. It answers at once (how many messages, how long) and plays in the
background after ``start_delay`` (time for subscribers to match its new publishers); ``~/stop`` ends a replay. An unreadable or truncated bag is refused with the reason.
"""
from __future__ import annotations

import json
import threading
import time

from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_srvs.srv import Trigger

from primlafd_ros.recording.bags import BagError, BagReader, message_class
from primlafd_ros.ros import node_main


class BagPlayer(Node):
    def __init__(self, **kwargs):
        super().__init__("bag_player", **kwargs)
        self.declare_parameter("bag", "")
        self.declare_parameter("rate", 1.0)
        self.declare_parameter("topics", [""])
        self.declare_parameter("start_delay", 0.5)   # s for subscribers to match new publishers
        self.create_service(Trigger, "~/play", self.on_play)
        self.create_service(Trigger, "~/stop", self.on_stop)
        self.publishers_ = {}
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.played = 0

    def on_play(self, request, response):
        if self._thread is not None and self._thread.is_alive():
            response.success, response.message = False, "already playing"
            return response
        rate = float(self.get_parameter("rate").value)
        try:
            if not rate > 0:
                raise ValueError(f"rate must be > 0, got {rate}")
            reader = BagReader(self.get_parameter("bag").value)
            wanted = [t for t in self.get_parameter("topics").value if t] or None
            types = reader.topics()
            msgs = list(reader.messages(wanted))
            for topic in {m.topic for m in msgs}:
                if topic not in self.publishers_:
                    self.publishers_[topic] = self.create_publisher(message_class(types[topic]), topic, QoSProfile(depth=100))
        except (BagError, ValueError, OSError) as exc:
            response.success, response.message = False, f"cannot play: {exc}"
            self.get_logger().error(response.message)
            return response
        span = (msgs[-1].log_time_ns - msgs[0].log_time_ns) * 1e-9 if msgs else 0.0
        self._stop.clear()
        delay = max(0.0, float(self.get_parameter("start_delay").value))
        self._thread = threading.Thread(target=self._play, args=(msgs, rate, delay), daemon=True)
        self._thread.start()
        response.success = True
        response.message = json.dumps({"messages": len(msgs), "duration_s": span / rate,
                                       "topics": sorted({m.topic for m in msgs})})
        return response

    def _play(self, msgs, rate: float, delay: float) -> None:
        self.played = 0
        if not msgs or self._stop.wait(delay):
            return
        t0_bag, t0_wall = msgs[0].log_time_ns, time.monotonic()
        for m in msgs:
            due = t0_wall + (m.log_time_ns - t0_bag) * 1e-9 / rate
            while not self._stop.is_set():
                wait = due - time.monotonic()
                if wait <= 0:
                    break
                self._stop.wait(min(wait, 0.05))
            if self._stop.is_set():
                return
            self.publishers_[m.topic].publish(m.data)
            self.played += 1

    def on_stop(self, request, response):
        playing = self._thread is not None and self._thread.is_alive()
        self._stop.set()
        if playing:
            self._thread.join(2.0)
        response.success = playing
        response.message = f"stopped after {self.played} messages" if playing else "not playing"
        return response

    def destroy_node(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        super().destroy_node()


def main(args=None) -> None:
    node_main.run(BagPlayer, "bag_player", args)


if __name__ == "__main__":
    main()
