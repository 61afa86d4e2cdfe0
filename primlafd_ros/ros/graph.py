"""Starting and stopping the node graph as separate processes (for machines without ``ros2 launch``).

Executables are found the way ``ros2 run`` finds them: ``<prefix>/lib/<package>/<name>`` under
the prefix that the ament index gives for the package (AMENT_PREFIX_PATH; this interpreter's
prefix is added when it holds the package, so a venv works without sourcing anything).
Every process started here is stopped by its PID: SIGINT, then SIGKILL after a grace period.
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

PACKAGE = "primlafd_ros"


def ros_environment(env: dict | None = None) -> dict:
    """Environment for nodes: DDS on localhost unless told otherwise, the venv in the ament path.

    Without ``env`` this sets the defaults in this process's own environment too, so that an
    rclpy client here and the nodes it starts share one domain.
    """
    if env is None:
        env = os.environ
    else:
        env = dict(env)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(1, 100)))
    prefix = sys.prefix
    if (Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).exists():
        paths = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
        if prefix not in paths:
            env["AMENT_PREFIX_PATH"] = os.pathsep.join([prefix, *paths])
    return dict(env)


def executable(name: str, package: str = PACKAGE, env: dict | None = None) -> str:
    """``<prefix>/lib/<package>/<name>`` through the ament index, as ``ros2 run`` resolves it."""
    saved = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = (env or ros_environment()).get("AMENT_PREFIX_PATH", "")
    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, OSError):
        raise FileNotFoundError(f"package {package} is not in the ament index: install it (./bootstrap.sh)") from None
    finally:
        if saved is None:
            os.environ.pop("AMENT_PREFIX_PATH", None)
        else:
            os.environ["AMENT_PREFIX_PATH"] = saved
    path = Path(prefix) / "lib" / package / name
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"{path} is not an executable: reinstall the package (./bootstrap.sh)")
    return str(path)


def ros_args(params: dict) -> list[str]:
    out = ["--ros-args"]
    for k, v in params.items():
        if isinstance(v, bool):
            text = str(v).lower()
        elif isinstance(v, (int, float)):
            text = repr(v)               # floats keep their '.', so a double stays a double
        elif isinstance(v, (list, tuple)):
            text = "[" + ",".join("'" + str(x).replace("'", "") + "'" for x in v) + "]"   # string array
        else:
            text = "'" + str(v).replace("'", "") + "'"   # always a string, also '' or '123'
        out += ["-p", f"{k}:={text}"]
    return out


class NodeProcess:
    """One node as its own process, logging to a file."""

    def __init__(self, name: str, params: dict | None = None, log_dir: str | Path | None = None,
                 env: dict | None = None, cwd: str | Path | None = None, node_name: str = ""):
        """``name``: the executable; ``node_name``: the node's name if not its own (a second
        ``bag_recorder`` beside the first)."""
        self.name = node_name or name
        env = env or ros_environment()
        args = [executable(name, env=env), *ros_args(params or {})]
        if node_name:
            args += ["-r", f"__node:={node_name}"]
        self.log_path = Path(log_dir) / f"{self.name}.log" if log_dir else None
        # appended: a node restarted under the same name (after a crash) keeps its predecessor's log
        self._log = open(self.log_path, "a") if self.log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, env=env, cwd=cwd)
        self.pid = self.proc.pid
        self._interrupted = False

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log(self) -> str:
        if not self.log_path:
            return ""
        self._log.flush()
        return self.log_path.read_text()

    def interrupt(self) -> None:
        """SIGINT, once: the node shuts down cleanly and its DDS participant goes (a second SIGINT
        would cut that shutdown short)."""
        if self.proc.poll() is None and not self._interrupted:
            self.proc.send_signal(signal.SIGINT)
            self._interrupted = True

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT (the node shuts down cleanly, DDS participants go), SIGKILL if it will not."""
        self.interrupt()
        if self.proc.poll() is None:
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        if self.log_path:
            self._log.close()
        return self.proc.returncode


class Graph:
    """A set of node processes that are stopped together: SIGINT to all at once, as Ctrl-C in a
    terminal or ``ros2 launch`` gives them, then each waited for (SIGKILL if it will not end)."""

    def __init__(self, log_dir: str | Path | None = None, env: dict | None = None, cwd=None):
        self.log_dir, self.env, self.cwd = log_dir, env or ros_environment(), cwd
        self.nodes: list[NodeProcess] = []

    def start(self, name: str, node_name: str = "", **params) -> NodeProcess:
        p = NodeProcess(name, params, self.log_dir, self.env, self.cwd, node_name=node_name)
        self.nodes.append(p)
        return p

    def stop(self) -> None:
        for p in reversed(self.nodes):
            p.interrupt()
        for p in reversed(self.nodes):
            p.stop()

    def dead(self) -> list[str]:
        """Nodes that have exited, each with the last lines of its log."""
        out = []
        for p in self.nodes:
            if not p.alive():
                tail = " | ".join(p.log().strip().splitlines()[-3:])
                out.append(f"{p.name} exited with {p.proc.returncode}: {tail}")
        return out

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
