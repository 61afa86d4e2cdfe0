"""Real time (issue 36): the driver's view of its controller on the wall clock, the scheduling
parameters, and a real-time episode over the graph (bridge, controller and policy as three
processes; the bridge does not wait)."""
from __future__ import annotations

import os
import time

import pytest

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.resources import config_path
from primlafd_ros.ros.realtime import LoopTiming, check_priority, parse_cpus
from primlafd_ros.sim.episode import EpisodeRunner

#: the stale share a real-time episode must stay under in this test, with SCHED_FIFO granted
#: (measured: 0.2-1 % typically, BENCHMARKS "Real time"; 8.7 % once, just after a bootstrap on a
#: busy host; 33-77 % before issue 36) ...
STALE_BOUND_FIFO = 0.10
#: ... and while the hypervisor takes more than STEAL_QUIET s of the VM's CPUs (11.7 % measured
#: with 0.91 s of steal in an 8 s episode: the gaps follow the steal, BENCHMARKS "Real time")
STALE_BOUND_FIFO_STOLEN, STEAL_QUIET = 0.25, 0.2
#: and without it (no root, no rtprio: normal scheduling, measured 25 %; 40-47 % before)
STALE_BOUND_NORMAL = 0.6


def test_loop_timing_counts_stale_steps_gaps_and_the_period():
    t = LoopTiming()
    now = 100.0
    for _ in range(1000):                      # 1 kHz, on time
        now += 0.001
        assert t.command(now) is None
    assert t.command(now + 0.0031) is None     # a 3.1 ms gap: over 2 ms, not worth a warning
    assert t.command(now + 0.0031 + 0.0072) == pytest.approx(0.0072)      # 7.2 ms: warned
    t.stale += 3
    t.overruns += 1
    out = t.trial(steps=1010)
    assert out["steps"] == 1010 and out["stale"] == 3 and out["overruns"] == 1 and out["commands"] == 1002
    assert out["gaps_over_2ms"] == 2 and out["gaps_over_5ms"] == 1
    assert out["command_period_ms_max"] == pytest.approx(7.2)
    assert out["command_period_ms_p50"] == pytest.approx(1.0, abs=0.011)
    assert out["command_period_ms_p99"] == pytest.approx(1.0, abs=0.011)
    # a reset starts the next trial's counts; the running totals stay
    t.reset(steps=1010)
    assert t.trial(steps=1010) == {"steps": 0, "stale": 0, "overruns": 0, "commands": 0}
    assert t.stale == 3


def test_scheduling_parameters_refused_by_name():
    assert parse_cpus("") == [] and parse_cpus(str(min(os.sched_getaffinity(0)))) == [min(os.sched_getaffinity(0))]
    for bad, words in [("x", "not a CPU list"), ("1-0", "names no CPU"), ("4096", "may not use")]:
        with pytest.raises(ValueError, match=words):
            parse_cpus(bad)
    assert check_priority(0) == 0 and check_priority(50) == 50
    for bad in (-1, 100):
        with pytest.raises(ValueError, match="realtime_priority"):
            check_priority(bad)


def test_a_bad_scheduling_parameter_stops_the_controller_in_one_line(start_node):
    node = start_node("impedance_controller", task="round", realtime_priority=120)
    end = time.monotonic() + 30
    while node.alive() and time.monotonic() < end:
        time.sleep(0.1)
    assert not node.alive() and node.proc.returncode == 2, node.log()
    assert "realtime_priority must be 0" in node.log() and "Traceback" not in node.log()


def _steal_s() -> float:
    return int(open("/proc/stat").readline().split()[8]) / os.sysconf("SC_CLK_TCK")


@pytest.mark.slow
def test_a_real_time_episode_seats_and_the_controller_keeps_its_deadline(capsys):
    """Bridge in real-time mode (the arm does not wait), controller and policy as their own
    processes, the expert on round: it seats as in lock-step, and the driver held a stale torque
    on under STALE_BOUND_* of its steps."""
    from primlafd_ros.ros.episode_client import run_episode_ros

    params = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")
    seed = 16000
    reference = EpisodeRunner().run("round", params, seed)
    steal = _steal_s()
    r = run_episode_ros("round", params, seed, real_time=True, realtime_priority=50)
    loop, scheduling = r["loop"], r["scheduling"]
    steal = _steal_s() - steal            # the hypervisor's share meanwhile: the gaps follow it
    with capsys.disabled():
        print(f"\n  real time, round {seed}: {r['termination']}; {loop}; {scheduling}; steal {steal:.2f} s")
    assert (r["termination"], r["success"]) == (reference.termination, bool(reference.success)) == ("seated", True), r
    assert loop["steps"] > 5000 and loop["commands"] > 0.9 * loop["steps"], loop
    fifo = scheduling["policy"] == "SCHED_FIFO"
    bound = (STALE_BOUND_FIFO if steal < STEAL_QUIET else STALE_BOUND_FIFO_STOLEN) if fifo else STALE_BOUND_NORMAL
    assert loop["stale"] / loop["steps"] < bound, (scheduling, loop, f"steal {steal:.2f} s")
    if not fifo:
        pytest.skip(f"SCHED_FIFO not allowed here: only the normal-scheduling bound was checked ({loop})")
