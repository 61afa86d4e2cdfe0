"""A node's high-rate subscriptions off its Python executor: a second node in the same process,
spun by rclpy's C++ ``EventsExecutor`` in a thread of its own (a fraction of the Python
executor's CPU per message: ARCHITECTURE.md, "Measured facts"). Its callbacks run in that
thread: they should only store what came (an attribute assignment is atomic under the GIL) and
leave the work to the owner's own callbacks.

The side node takes no command-line arguments (a ``__node:=`` remap would give it the owner's
name) and has no parameter services; topics are resolved through the owner (:meth:`resolve`),
so the owner's namespace and remappings apply to its subscriptions too.
"""
from __future__ import annotations

import threading

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node


class SideNode:
    def __init__(self, owner: Node, suffix: str):
        self.owner = owner
        self.node = Node(f"{owner.get_name()}{suffix}", namespace=owner.get_namespace(), context=owner.context,
                         use_global_arguments=False, start_parameter_services=False)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def resolve(self, topic: str) -> str:
        """``topic`` as the owner would resolve it (its namespace, its remappings)."""
        return self.owner.resolve_topic_name(topic)

    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._spin, name=self.node.get_name(), daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop taking messages (what arrives meanwhile queues in DDS, ``depth`` deep)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def destroy(self) -> None:
        self.stop()
        self.node.destroy_node()

    def _spin(self) -> None:
        executor = EventsExecutor(context=self.node.context)
        executor.add_node(self.node)
        try:
            while not self._stop.is_set() and rclpy.ok(context=self.node.context):
                executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            pass                               # the process is stopping (SIGINT): so does this thread
        finally:
            executor.remove_node(self.node)
            executor.shutdown()
