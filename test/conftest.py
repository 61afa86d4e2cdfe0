"""Shared fixtures: DDS kept on loopback with a per-run domain, nodes started as their own
processes through the ament index (as ``ros2 run`` does) and always stopped by PID."""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

# Every test run: discovery on localhost only, and its own ROS domain (inherited by the nodes).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid() ^ int(time.time())).randint(1, 100)))
# `ros2 run` finds packages through AMENT_PREFIX_PATH; the venv is this package's prefix.
os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(
    p for p in [sys.prefix, os.environ.get("AMENT_PREFIX_PATH", "")] if p)

REPO = Path(__file__).resolve().parent.parent


def executable(name: str, package: str = "primlafd_ros") -> str:
    """Resolve ``<prefix>/lib/<package>/<name>`` through the ament index, as ``ros2 run`` does."""
    from ament_index_python.packages import get_package_prefix
    path = Path(get_package_prefix(package)) / "lib" / package / name
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"{path} is not an executable: install the package (./bootstrap.sh)")
    return str(path)


class NodeProcess:
    def __init__(self, name: str, params: dict, log_dir: Path):
        args = [executable(name), "--ros-args"]
        for k, v in params.items():
            args += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
        self.log_path = log_dir / f"{name}.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, cwd=REPO)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text()

    def stop(self, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        return self.proc.returncode


@pytest.fixture
def start_node(tmp_path):
    """Start package nodes as processes; every one is stopped at teardown, pass or fail."""
    started: list[NodeProcess] = []

    def start(name: str, **params) -> NodeProcess:
        p = NodeProcess(name, params, tmp_path)
        started.append(p)
        return p

    yield start
    for p in reversed(started):
        p.stop()


@pytest.fixture
def ros_client():
    """An rclpy context + node + executor in the test process (the 'second process')."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(f"test_client_{os.getpid()}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    client = RosClient(node, ex)
    try:
        yield client
    finally:
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)


class RosClient:
    def __init__(self, node, executor):
        self.node, self.executor = node, executor

    def spin_until(self, condition, timeout: float, what: str = "condition") -> None:
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.01)

    def call(self, srv_type, name: str, request=None, timeout: float = 10.0):
        cli = self.node.create_client(srv_type, name)
        try:
            self.spin_until(cli.service_is_ready, timeout, f"service {name}")
            fut = cli.call_async(request or srv_type.Request())
            self.spin_until(fut.done, timeout, f"answer from {name}")
            return fut.result()
        finally:
            self.node.destroy_client(cli)

    def set_parameters(self, node_name: str, **params):
        from rcl_interfaces.msg import Parameter, ParameterValue, ParameterType
        from rcl_interfaces.srv import SetParameters
        req = SetParameters.Request()
        for k, v in params.items():
            val = ParameterValue()
            if isinstance(v, bool):
                val.type, val.bool_value = ParameterType.PARAMETER_BOOL, v
            elif isinstance(v, int):
                val.type, val.integer_value = ParameterType.PARAMETER_INTEGER, v
            elif isinstance(v, float):
                val.type, val.double_value = ParameterType.PARAMETER_DOUBLE, v
            else:
                val.type, val.string_value = ParameterType.PARAMETER_STRING, str(v)
            req.parameters.append(Parameter(name=k, value=val))
        return self.call(SetParameters, f"/{node_name}/set_parameters", req).results
