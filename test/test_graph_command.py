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

import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize("inherited_sigint", ["default", "ignored"])
def test_graph_starts_the_training_nodes_and_ctrl_c_stops_them_all(tmp_path, ros_client, inherited_sigint):
    """Also when started with SIGINT ignored (a script's background job): like `ros2 launch`, the
    graph answers SIGINT itself; and a second signal while it stops (SIGTERM 0.3 s after SIGINT, as
    the README's `kill` and then its script's exit trap) still stops every node."""
    # a random initial design: Time then needs no demonstrations, so none are recorded first
    proc = subprocess.Popen([sys.executable, "-m", "primlafd_ros.cli", "graph", "--task", "rectangle",
                             "--objective", "time", "--initial-design", "random", "--out", str(tmp_path / "runs")],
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
        if inherited_sigint == "ignored":        # and a second signal while it stops (a script's exit trap)
            time.sleep(0.3)
            proc.send_signal(signal.SIGTERM)
        try:
            code = proc.wait(60)
        except subprocess.TimeoutExpired:      # Ctrl-C failed: still stop everything it started
            code = None
            for pid in _children(proc.pid):
                os.kill(pid, signal.SIGKILL)
            proc.kill()
            proc.wait()
    assert code == 0, "the graph did not stop on SIGINT within 60 s"
    deadline = time.monotonic() + 10.0           # waited on, not slept: gone as soon as the kernel reaps them
    left = list(nodes)
    while left and time.monotonic() < deadline:
        left = [pid for pid in left if _exists(pid)]
        time.sleep(0.05)
    assert not left, f"nodes still running 10 s after the graph stopped: {left}"


def _stop(proc) -> int | None:
    """SIGINT (as Ctrl-C); what does not stop in 60 s is killed, with the nodes it started."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(60)
    except subprocess.TimeoutExpired:
        for pid in _children(proc.pid):
            os.kill(pid, signal.SIGKILL)
        proc.kill()
        proc.wait()
        return None


@pytest.mark.slow
def test_the_readme_graph_example_records_its_demonstrations_and_trains(tmp_path):
    """README: `primlafd graph --task round --objective time --out runs/round_graph`, then
    `primlafd training start --follow` and `primlafd training cancel` in another shell. The
    default preset starts from the demonstrations: the graph records them first, as `train` does."""
    import json
    out = tmp_path / "runs" / "round_graph"
    cli = [sys.executable, "-m", "primlafd_ros.cli"]
    graph = subprocess.Popen(cli + ["graph", "--task", "round", "--objective", "time", "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    follow = None
    try:
        first = graph.stdout.readline()
        assert first.startswith("recording 10 demonstrations of round over the graph"), first + graph.stderr.read()
        line = graph.stdout.readline()
        assert line.startswith("graph for task round"), line + graph.stderr.read()
        assert len(sorted((out / "demos").glob("*.mcap"))) == 10
        follow = subprocess.Popen(cli + ["training", "start", "--follow", "--json"], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, cwd=REPO)
        # cancelled while the first iteration runs (its first trial's bag is being written): the
        # optimizer stops after that iteration, and the follow sees it finished, then cancelled
        deadline = time.monotonic() + 240
        while not (out / "bags" / "iter_001_trial_1.mcap").exists():
            assert time.monotonic() < deadline and follow.poll() is None, follow.stderr.read() if follow.poll() else ""
            time.sleep(0.2)
        cancel = subprocess.run(cli + ["training", "cancel"], capture_output=True, text=True, cwd=REPO, timeout=60)
        assert cancel.returncode == 0, cancel.stdout + cancel.stderr
        rest, err = follow.communicate(timeout=240)
        events = [json.loads(line) for line in rest.strip().splitlines()]
        states = [e["state"] for e in events]          # each event, then the result line
        assert states[-1] == "cancelled" and "training" in states, (events, err)
        history = json.loads((out / "history.json").read_text())
        assert history["iterations"] and history["provenance"]["n_demonstrations"] == 10
    finally:
        if follow is not None and follow.poll() is None:
            follow.kill()
            follow.wait()
        stopped = _stop(graph)          # always stopped; asserted after, not to hide a first failure
    assert stopped == 0, "the graph did not stop on SIGINT within 60 s"


def test_launch_file_starts_the_packaged_executables():
    tree = ast.parse((REPO / "launch" / "primlafd.launch.py").read_text())
    executables = {kw.value.value for node in ast.walk(tree) if isinstance(node, ast.Call)
                   for kw in node.keywords if kw.arg == "executable"}
    setup = ast.parse((REPO / "setup.py").read_text())
    nodes = next(ast.literal_eval(n.value) for n in setup.body if isinstance(n, ast.Assign)
                 and getattr(n.targets[0], "id", "") == "NODES")
    assert executables == {"mujoco_bridge", "impedance_controller", "primitive_policy", "bag_recorder", "optimizer"}
    assert executables <= set(nodes)


def _exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True
