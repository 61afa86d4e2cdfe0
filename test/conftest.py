"""Shared fixtures: DDS kept on loopback with a per-run domain, nodes started as their own
processes through the ament index (as ``ros2 run`` does) and always stopped by PID."""
from __future__ import annotations

import fcntl
import os
import random
import signal
import sys
import tempfile
import time
from pathlib import Path

import pytest

from primlafd_ros.ros.graph import Graph, ros_environment

#: one lock file per ROS domain id: a test run holds the domains it is using, so that two runs on
#: one machine (CI beside a developer's suite) never share one
DOMAIN_LOCKS = Path(tempfile.gettempdir()) / "primlafd_ros_domains"


def hold_domain(start: int) -> tuple[int, object]:
    """The first ROS domain id from ``start`` on (1-100, wrapping) that no other test run holds,
    and its lock file, held until closed (or the process ends)."""
    DOMAIN_LOCKS.mkdir(exist_ok=True)
    for k in range(100):
        domain = 1 + (start - 1 + k) % 100
        lock = open(DOMAIN_LOCKS / f"{domain}.lock", "w")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return domain, lock
        except OSError:
            lock.close()
    raise RuntimeError(f"every ROS domain 1-100 is held by another test run ({DOMAIN_LOCKS})")


# Every test run: discovery on localhost only, and its own ROS domain (inherited by the nodes),
# held for the whole run (module-scoped fixtures start their processes in it).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
_RUN_DOMAIN, _RUN_DOMAIN_LOCK = hold_domain(
    int(os.environ.get("ROS_DOMAIN_ID") or random.Random(os.getpid() ^ int(time.time())).randint(1, 100)))
os.environ["ROS_DOMAIN_ID"] = str(_RUN_DOMAIN)
# `ros2 run` finds packages through AMENT_PREFIX_PATH; the venv is this package's prefix.
os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(
    p for p in [sys.prefix, os.environ.get("AMENT_PREFIX_PATH", "")] if p)

# The tests send SIGINT as a terminal's Ctrl-C would. A suite started as a script's background job
# inherits SIGINT *ignored*, and so would every CLI it starts (Python keeps an ignored SIGINT):
# restore the terminal's disposition, so the children see Ctrl-C as a user's shell delivers it.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _terminated(signum, frame):
    """SIGTERM (a CI timeout, a user's ``kill``) ends the run as Ctrl-C does, so that every
    fixture's teardown still stops what it started: Python's default would exit at once, and the
    nodes and Ray processes started in sessions of their own would outlive the suite."""
    raise KeyboardInterrupt(f"pytest received signal {signum}")


signal.signal(signal.SIGTERM, _terminated)

REPO = Path(__file__).resolve().parent.parent
_NEXT_DOMAIN = 1 + _RUN_DOMAIN % 100

#: a test that uses one of these starts processes that take seconds to come up (nodes over DDS, a
#: Ray cluster, a whole quick experiment): it is ``slow`` without saying so itself
SLOW_FIXTURES = {"start_node", "ros_client", "ray_cluster", "experiment"}


def pytest_collection_modifyitems(config, items):
    """``pytest -m "not slow"`` is the quick check (docs/developing.md): the tests that start
    node graphs, Ray clusters or experiments are marked here; long in-process ones carry
    ``@pytest.mark.slow`` themselves."""
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True)
def own_ros_domain(monkeypatch):
    """Each test in a ROS domain of its own (from the run's random one on): a node a previous test
    had to SIGKILL stays listed by DDS until its lease ends (~20 s), and a request that a test's
    client sends to that ghost instead of the new node is lost. Each domain is held by its lock
    while the test runs, so a concurrent run takes another."""
    global _NEXT_DOMAIN
    domain, lock = hold_domain(_NEXT_DOMAIN)
    _NEXT_DOMAIN = 1 + domain % 100
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    try:
        yield domain
    finally:
        lock.close()


@pytest.fixture
def start_node(tmp_path):
    """Start package nodes as processes (found through the ament index, as ``ros2 run`` does);
    every one is stopped by PID at teardown, pass or fail."""
    graph = Graph(log_dir=tmp_path, env=ros_environment(), cwd=REPO)
    try:
        yield graph.start
    finally:
        graph.stop()


@pytest.fixture
def ros_client():
    """An rclpy context + node + executor in the test process (the 'second process')."""
    from primlafd_ros.ros.client import RosClient
    client = RosClient(f"test_client_{os.getpid()}")
    try:
        yield client
    finally:
        client.close()


@pytest.fixture(scope="module")
def ray_cluster():
    """A Ray cluster on 127.0.0.1 started by the test: a head and a second node process (one CPU
    each), their workers importing this checkout; stopped by PID at teardown, pass or fail."""
    from primlafd_ros.learning.engine import LoopbackRayCluster
    cluster = LoopbackRayCluster(nodes=2, cpus_per_node=1, env={"PYTHONPATH": str(REPO)})
    saved = {k: os.environ.get(k) for k in cluster.driver_env}
    os.environ.update(cluster.driver_env)              # this process is the cluster's driver
    try:
        with cluster:
            yield cluster
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
