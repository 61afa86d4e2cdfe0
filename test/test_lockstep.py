"""The policy in lock-step with simulated time (issue 32): over the node graph the same seed and
parameters give the in-process episode, demonstration and training, also under load."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)

from primlafd_ros.learning.repeatability import tick_positions  # noqa: E402

TASK = "round"


def _trials(out: Path) -> list[dict]:
    h = json.loads((out / "history.json").read_text())
    return [dict(t, params=it["params"]) for it in h["iterations"] for t in it["trials"]]


def _train(out: Path, demos: Path, *extra: str) -> None:
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "train", "--task", TASK, "--objective", "time",
                        "--iterations", "3", "--trials", "2", "--eval-trials", "0", "--time-limit", "8",
                        "--demos", str(demos), "--seed", "7", "--out", str(out), "--quiet", "--json", *extra],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.slow
def test_demonstrations_and_training_over_the_graph_equal_the_in_process_ones(tmp_path):
    """Two demonstrations recorded over the graph are the in-process ones (same duration, TCP
    within 0.1 mm at every tick); a graph training of 3 iterations x 2 trials from them
    (``train --ros``) records the in-process training's parameters, successes and terminations
    per trial, J within 1e-9 (durations are sums of 1 ms steps: the last bits differ), and the
    paired objective it told (time to seat's term too) within 1e-6."""
    from primlafd_ros.recording.demonstrations import record_demonstrations_in_process
    from primlafd_ros.ros.demo_recording import record_demonstrations
    graph_demos, direct = tmp_path / "graph_demos", tmp_path / "direct_demos"
    over_graph = record_demonstrations(TASK, 2, graph_demos, progress=lambda _row: None)
    here = record_demonstrations_in_process(TASK, 2, direct)
    assert [r["seed"] for r in over_graph] == [r["seed"] for r in here]
    for g, d in zip(over_graph, here):
        assert g["duration_s"] == pytest.approx(d["duration_s"], abs=0.1 + 1e-6), (g, d)
        a, b = tick_positions(g["bag"]), tick_positions(d["bag"])
        # the in-process bag holds the ticks that commanded; the graph's also the last one (the
        # skill's "done" state, its pose as the controller published it)
        assert set(b) <= set(a) and len(a) - len(b) <= 1, (g, d, sorted(set(a) ^ set(b)))
        worst = max(float(np.linalg.norm(a[t] - b[t])) for t in b)
        print(f"  demonstration seed {g['seed']}: {len(b)} ticks, worst TCP difference {worst * 1e3:.2g} mm")
        assert worst <= 1e-4

    _train(tmp_path / "in_process", graph_demos)
    _train(tmp_path / "graph", graph_demos, "--ros", "--in-loop-controller")
    here, there = _trials(tmp_path / "in_process"), _trials(tmp_path / "graph")
    assert len(here) == len(there) == 6
    for a, b in zip(here, there):
        assert (a["seed"], a["success"], a["termination"]) == (b["seed"], b["success"], b["termination"]), (a, b)
        assert b["objective"] == pytest.approx(a["objective"], abs=1e-9), (a, b)
        assert a["params"] == pytest.approx(b["params"], abs=1e-12)
    assert any(t["success"] for t in here) and not all(t["success"] for t in here), "a check with both outcomes"
    # the default's paired objective (seats, then time to seat, then time above 20 N) told the same
    told = [[it.get("told") for it in json.loads((tmp_path / d / "history.json").read_text())["iterations"]]
            for d in ("in_process", "graph")]
    assert told[0] == pytest.approx(told[1], abs=1e-6), told
    for a, b in zip(here, there):
        assert (a["force_time_s"] is None) == (b["force_time_s"] is None)
        assert b["force_time_s"] == pytest.approx(a["force_time_s"], abs=0.1 + 1e-9), (a, b)
