"""`primlafd graph` starts the five training nodes, says how to start training, and stops them all
on Ctrl-C; the launch file names the same executables."""
from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import REPO

pytest.importorskip("rclpy")


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize("inherited_sigint", ["default", "ignored"])
def test_graph_starts_the_training_nodes_and_ctrl_c_stops_them_all(tmp_path, ros_client, inherited_sigint):
    """Also when started with SIGINT ignored (a script's background job): like `ros2 launch`, the
    graph answers SIGINT itself."""
    proc = subprocess.Popen([sys.executable, "-m", "primlafd_ros.cli", "graph", "--task", "rectangle",
                             "--objective", "time", "--out", str(tmp_path / "runs")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
                            preexec_fn=_ignore_sigint if inherited_sigint == "ignored" else None)
    try:
        first = proc.stdout.readline()
        assert first.startswith("graph for task rectangle"), first + proc.stderr.read()
        text = first + "".join(proc.stdout.readline() for _ in range(7))
        assert "primlafd training start" in text and "ros2 service call /optimizer/start_training" in text
        nodes = _children(proc.pid)
        assert len(nodes) == 5
        wanted = {"/optimizer/start_training", "/mujoco_bridge/reset", "/primitive_policy/execute",
                  "/bag_recorder/start"}
        assert ros_client.wait_for_services(wanted, 30), "the graph's services did not appear"
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            code = proc.wait(60)
        except subprocess.TimeoutExpired:      # Ctrl-C failed: still stop everything it started
            code = None
            for pid in _children(proc.pid):
                os.kill(pid, signal.SIGKILL)
            proc.kill()
            proc.wait()
    assert code == 0, "the graph did not stop on SIGINT within 60 s"
    time.sleep(0.5)
    for pid in nodes:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_launch_file_starts_the_packaged_executables():
    tree = ast.parse((REPO / "launch" / "primlafd.launch.py").read_text())
    executables = {kw.value.value for node in ast.walk(tree) if isinstance(node, ast.Call)
                   for kw in node.keywords if kw.arg == "executable"}
    setup = ast.parse((REPO / "setup.py").read_text())
    nodes = next(ast.literal_eval(n.value) for n in setup.body if isinstance(n, ast.Assign)
                 and getattr(n.targets[0], "id", "") == "NODES")
    assert executables == {"mujoco_bridge", "impedance_controller", "primitive_policy", "bag_recorder", "optimizer"}
    assert executables <= set(nodes)
