"""The one ``main`` every node shares: init, spin a SingleThreadedExecutor, shut down cleanly on
SIGINT/SIGTERM, and turn a bad startup parameter into one clear line instead of a traceback."""
from __future__ import annotations

import gc
import signal
import sys
import threading
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from primlafd_ros.core.tasks.geometry import GeometryError
from primlafd_ros.core.params import ParameterError
from primlafd_ros.core.tasks.library import TaskError

STARTUP_ERRORS = (TaskError, GeometryError, ParameterError, FileNotFoundError)


_SIGTERM = threading.Event()


def _interrupt(*_):
    _SIGTERM.set()
    raise KeyboardInterrupt


def _stopping() -> bool:
    """A stop signal arrived: SIGTERM (ours), or SIGINT (rclpy's handler shuts the context down)."""
    return _SIGTERM.is_set() or not rclpy.ok()


def run(make_node: Callable[[], Node], name: str, args=None) -> None:
    rclpy.init(args=args)
    # SIGTERM ends the node like Ctrl-C does (files flushed, DDS participant destroyed)
    signal.signal(signal.SIGTERM, _interrupt)
    # nodes on the 1 kHz loop (no timers) use the C++ EventsExecutor: a fraction of the Python
    # executor's cost per message; nodes with timers keep the SingleThreadedExecutor, since
    # EventsExecutor.spin() does not fire timers in this release (ARCHITECTURE.md, "Measured facts")
    executor = EventsExecutor() if getattr(make_node, "EVENTS_EXECUTOR", False) else SingleThreadedExecutor()
    node = None
    code = 0
    try:
        node = make_node()
        executor.add_node(node)
        if getattr(make_node, "EVENTS_EXECUTOR", False):
            # the 1 kHz loop: what exists after start-up is never collected again, so a full
            # collection walks only what the loop made since (issue 36: milliseconds otherwise)
            gc.collect()
            gc.freeze()
        spin = getattr(node, "spin", None)
        if callable(spin):
            spin(executor)
        else:
            while rclpy.ok():       # spin_once loops work with both executors (ARCHITECTURE.md, "Measured facts")
                executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except STARTUP_ERRORS as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        code = 2
    except Exception:
        # the signal can land inside a callback (a publish into the context being shut down, or
        # the KeyboardInterrupt raised inside pybind11's argument conversion): part of the stop
        if not _stopping():
            raise
    finally:
        if node is not None:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        if rclpy.ok():
            rclpy.shutdown()
    if code:
        raise SystemExit(code)
