"""A suite stopped by SIGTERM still tears its fixtures down (conftest: SIGTERM ends the run as
Ctrl-C does): what a fixture started in a session of its own does not outlive the run."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

PROBE = "PRIMLAFD_SIGTERM_PROBE"


@pytest.fixture
def own_session_child():
    """A process in a session of its own (as the graph's nodes and Ray's are), stopped by PID."""
    child = subprocess.Popen(["sleep", "600"], start_new_session=True)
    try:
        yield child
    finally:
        child.terminate()
        child.wait(timeout=10)


@pytest.mark.skipif(PROBE not in os.environ, reason="run only by test_sigterm_runs_the_teardown")
def test_probe_waits_to_be_terminated(own_session_child):
    Path(os.environ[PROBE]).write_text(str(own_session_child.pid))
    time.sleep(120)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_sigterm_runs_the_teardown(tmp_path):
    marker = tmp_path / "child.pid"
    run = subprocess.Popen([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", __file__,
                            "-k", "probe"], env={**os.environ, PROBE: str(marker)},
                           cwd=Path(__file__).parent.parent, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    child = None
    try:
        deadline = time.monotonic() + 60
        while not (marker.exists() and marker.read_text()) and time.monotonic() < deadline:
            assert run.poll() is None, run.stdout.read().decode()
            time.sleep(0.1)
        child = int(marker.read_text())
        assert _alive(child)
        run.send_signal(signal.SIGTERM)
        out = run.communicate(timeout=30)[0].decode()
        assert "KeyboardInterrupt" in out, out
        assert not _alive(child), "the fixture's process outlived a SIGTERMed run"
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
        if child is not None and _alive(child):
            os.kill(child, signal.SIGKILL)
