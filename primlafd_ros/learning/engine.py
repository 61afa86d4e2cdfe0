"""Where jobs run: a process pool on this machine (the default) or tasks on a Ray cluster.

Both hand back :class:`concurrent.futures.Future` objects, so the experiment's scheduler, the
in-process trials of ``train`` / ``adapt`` and ``evaluate`` use either without knowing which:

* :class:`LocalEngine` -- spawned processes on this machine, nothing to set up;
* :class:`RayEngine` -- each job a Ray task (``--engine ray [--address HOST:PORT]``). Without an
  address it starts a Ray instance of its own on 127.0.0.1 and stops it when closed; with one it
  joins that cluster. A task whose worker process dies is retried (``retries``); the work a
  job had recorded is on disk and the retry resumes from it (the jobs here are written to
  resume). Every worker writes into the same output directory: the cluster contract is a
  filesystem that every node sees at the same path (docs/experiment.md).

Ray is told to stay on loopback where it is local: the node IP 127.0.0.1, no dashboard, no usage
statistics (``RAY_USAGE_STATS_ENABLED=0``).
"""
from __future__ import annotations

import ipaddress
import multiprocessing as mp
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path

ENGINES = ("local", "ray")
#: how often Ray reruns a task whose worker process died (an error raised by the job is not retried)
RAY_RETRIES = 3


class EngineError(RuntimeError):
    """An engine that cannot start: unknown name, Ray not installed, no cluster at the address."""


def open_engine(name: str = "local", address: str | None = None, workers: int = 0):
    """The engine called ``name``; ``workers`` = 0 is one process per core (local) or every CPU
    of the cluster (Ray). Raises :class:`EngineError` naming what is wrong before anything starts."""
    if name not in ENGINES:
        raise EngineError(f"unknown engine {name!r}; use {' or '.join(ENGINES)}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise EngineError(f"workers must be an integer >= 0 (0: every core), got {workers!r}")
    if name == "local":
        if address:
            raise EngineError(f"--address {address} is for --engine ray; the local engine runs on this machine")
        return LocalEngine(workers)
    return RayEngine(address, workers)


class _Engine:
    """What both engines share: ``map`` on top of ``submit``, and closing as a context manager
    (an exception inside cancels what runs)."""

    def map(self, fn, items) -> list:
        """``[fn(x) for x in items]``, in parallel, in order."""
        return _ordered(self, fn, items)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *_):
        self.close(cancel=exc_type is not None)


class LocalEngine(_Engine):
    """Spawned processes on this machine (``spawn``: no state of the caller is inherited)."""

    name = "local"

    def __init__(self, workers: int = 0):
        self.slots = workers or os.cpu_count() or 1
        self._pool = None

    def submit(self, fn, *args) -> Future:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.slots, mp_context=mp.get_context("spawn"))
        return self._pool.submit(fn, *args)

    def close(self, cancel: bool = False) -> None:
        """Wait for what runs (or, with ``cancel``, stop the worker processes now)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if cancel:
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
        else:
            pool.shutdown()

    def describe(self) -> str:
        return f"{self.slots} local process(es)"


class RayEngine(_Engine):
    """Each job a Ray task of one CPU; a dead worker's task is retried ``retries`` times."""

    name = "ray"

    def __init__(self, address: str | None = None, workers: int = 0, retries: int = RAY_RETRIES):
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        if address:
            check_reachable(address)
        local = not address or _is_loopback(address.rpartition(":")[0])
        if local:
            os.environ[LOOPBACK_DRIVER_ENV] = "0"
        try:
            import ray  # lazy: the optional ray extra, 0.7 s to import
        except ImportError:
            raise EngineError("--engine ray needs Ray: pip install -c constraints.txt '.[ray]' "
                              "(./bootstrap.sh installs it)") from None
        if local:
            _keep_driver_on_loopback()
        self._ray, self.address, self.retries = ray, address, int(retries)
        kwargs = dict(logging_level="WARNING", log_to_driver=False, configure_logging=False)
        if local:
            kwargs["_node_ip_address"] = "127.0.0.1"
        if not address:                                   # a Ray of our own, on loopback only; its
            here = str(Path(__file__).resolve().parent.parent)    # workers import this very package
            path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH", "")) if p)
            kwargs.update(include_dashboard=False, num_cpus=workers or os.cpu_count() or 1,
                          runtime_env={"env_vars": {"PYTHONPATH": path}})
        self._owns = not ray.is_initialized()
        self._remote, self._refs = {}, {}
        try:
            if self._owns:
                ray.init(address=address, **kwargs)
        except Exception as exc:                          # one line: what failed, and where
            raise EngineError(f"Ray did not start{f' at {address}' if address else ''}: "
                              f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from None
        cpus = int(ray.cluster_resources().get("CPU", 0))
        if cpus < 1:
            self.close()
            raise EngineError(f"the Ray cluster{f' at {address}' if address else ''} has no CPU to run a job on")
        self.slots = min(workers, cpus) if workers else cpus

    def submit(self, fn, *args) -> Future:
        ray = self._ray
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._remote[fn] = ray.remote(num_cpus=1, max_retries=self.retries,
                                                   retry_exceptions=False)(fn)
        ref = remote.remote(*args)
        future = ref.future()
        self._refs[future] = ref
        future.add_done_callback(lambda f: self._refs.pop(f, None))
        return future

    def close(self, cancel: bool = False) -> None:
        ray = self._ray
        if cancel:
            for ref in list(self._refs.values()):
                try:
                    ray.cancel(ref, force=True)
                except Exception:                         # already finished or gone
                    pass
        self._refs = {}
        if self._owns and ray.is_initialized():
            ray.shutdown()
            self._owns = False

    def describe(self) -> str:
        return f"Ray {'at ' + self.address if self.address else 'on this machine'} ({self.slots} CPU)"


#: Ray's switch for "this machine's IP is 127.0.0.1" (named for Windows/macOS, read on Linux too):
#: without it a driver given a loopback address looks for the machine's outward IP (a UDP socket
#: "connected" to 8.8.8.8) and connects to the head there. Set for the driver only: ``ray start``
#: of a second node refuses to run with it.
LOOPBACK_DRIVER_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def _keep_driver_on_loopback() -> None:
    """The same switch where Ray was imported before the environment said so (read at import)."""
    try:
        from ray._private import ray_constants  # lazy: the optional ray extra
        ray_constants.ENABLE_RAY_CLUSTER = False
    except (ImportError, AttributeError):
        pass


def check_reachable(address: str, timeout: float = 3.0) -> None:
    """A Ray cluster's address (``HOST:PORT`` of its head) must answer before anything starts."""
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise EngineError(f"Ray address {address!r}: expected HOST:PORT of the head node (e.g. 127.0.0.1:6379)")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        raise EngineError(f"no Ray cluster answers at {address} ({exc.strerror or exc}); start one with "
                          f"`ray start --head --node-ip-address=127.0.0.1 --port={port} --include-dashboard=false`"
                          " or leave --address out to run Ray on this machine") from None


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _ordered(engine, fn, items) -> list:
    futures = [engine.submit(fn, x) for x in items]
    try:
        return [f.result() for f in futures]
    except BaseException:
        for f in futures:
            f.cancel()
        raise


class LoopbackRayCluster:
    """A Ray cluster of ``nodes`` node processes on 127.0.0.1 (a head and ``nodes - 1`` more, each
    ``cpus_per_node`` CPUs), for tests and benchmarks: ``ray start --block`` processes that this
    object started and stops by PID (each takes its gcs/raylet/worker processes with it).
    ``env`` is added to the nodes' environment (e.g. ``PYTHONPATH`` of a checkout). The cluster
    authenticates with a token of its own (Ray's token mode, ``RAY_AUTH_TOKEN``), whatever a
    ``~/.ray/auth_token`` left by another Ray says; a driver joins it with :attr:`driver_env` in
    its environment."""

    def __init__(self, nodes: int = 2, cpus_per_node: int = 1, env: dict | None = None,
                 object_store_bytes: int = 100_000_000, start_timeout: float = 90.0):
        self.nodes, self.cpus_per_node = int(nodes), int(cpus_per_node)
        self.driver_env = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
        self.env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", **self.driver_env, **(env or {})}
        self.env.pop(LOOPBACK_DRIVER_ENV, None)          # the driver's switch stops `ray start` of a node
        self.object_store_bytes, self.start_timeout = int(object_store_bytes), float(start_timeout)
        self.procs, self.address, self.temp_dir = [], None, None

    def start(self) -> "LoopbackRayCluster":
        self.temp_dir = tempfile.mkdtemp(prefix="ray", dir="/tmp")      # short: Ray's socket paths
        port = free_port()
        self.address = f"127.0.0.1:{port}"
        ray_cli = [sys.executable, "-c", "import sys; from ray.scripts.scripts import main; sys.exit(main())"]
        common = ["--block", "--node-ip-address=127.0.0.1", f"--num-cpus={self.cpus_per_node}",
                  f"--object-store-memory={self.object_store_bytes}", "--disable-usage-stats"]
        try:
            for k in range(self.nodes):
                args = (["start", "--head", f"--port={port}", "--include-dashboard=false",
                         f"--temp-dir={self.temp_dir}"] if k == 0 else ["start", f"--address={self.address}"])
                log = open(os.path.join(self.temp_dir, f"node{k}.log"), "w")
                self.procs.append(subprocess.Popen(ray_cli + args + common, env=self.env, stdout=log,
                                                   stderr=subprocess.STDOUT, start_new_session=True))
                log.close()
                if k == 0:
                    self._wait(lambda: _answers(self.address), "the head node")
            self._wait(lambda: self.alive_nodes() >= self.nodes, f"{self.nodes} nodes")
        except BaseException:
            self.stop()
            raise
        return self

    def alive_nodes(self) -> int:
        code = ("import ray, os; ray.init(address=%r, _node_ip_address='127.0.0.1', logging_level='ERROR', "
                "log_to_driver=False); print(sum(n['Alive'] for n in ray.nodes()))" % self.address)
        try:
            out = subprocess.run([sys.executable, "-c", code], env={**self.env, LOOPBACK_DRIVER_ENV: "0"},
                                 capture_output=True, text=True,
                                 timeout=60).stdout.strip().splitlines()
            return int(out[-1]) if out else 0
        except (subprocess.TimeoutExpired, ValueError):
            return 0

    def _wait(self, ready, what: str) -> None:
        deadline = time.monotonic() + self.start_timeout
        while time.monotonic() < deadline:
            dead = [k for k, p in enumerate(self.procs) if p.poll() is not None]
            if dead:
                log = os.path.join(self.temp_dir, f"node{dead[0]}.log")
                tail = " | ".join(open(log).read().strip().splitlines()[-3:]) if os.path.exists(log) else ""
                raise EngineError(f"Ray node {dead[0]} exited while starting: {tail}")
            if ready():
                return
            time.sleep(0.5)
        raise EngineError(f"Ray: {what} not up in {self.start_timeout:.0f} s; logs in {self.temp_dir}")

    def stop(self) -> None:
        """SIGTERM each node process this object started (the others first, the head last)."""
        for p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        self.procs = []
        if self.temp_dir:
            shutil.rmtree(self.temp_dir, ignore_errors=True)
            self.temp_dir = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _answers(address: str) -> bool:
    host, _, port = address.rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=1.0).close()
        return True
    except OSError:
        return False
