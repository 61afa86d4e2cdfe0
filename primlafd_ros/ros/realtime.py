"""Real time (issue 36): how a driver times its controller (:class:`LoopTiming`), and the
scheduling of a node's process where the OS allows it: SCHED_FIFO at a
priority and a CPU set, for every thread of the process (the DDS threads that take and send its
messages included; threads started later inherit it from the thread that starts them).

As ros2_control's controller manager does: asked for and not allowed (no CAP_SYS_NICE, no
``rtprio`` in /etc/security/limits.conf, a container without it), the node says so once and
runs on with normal scheduling. The measured budget (BENCHMARKS "Real time"): on this 2-core
machine the controller's deadline is kept with priority, not without.

Only for the real-time loop: a lock-stepped simulation runs as fast as it can, and at a FIFO
priority that loop would starve every other process of its core.
"""
from __future__ import annotations

import os

import numpy as np

from primlafd_ros.core.params import ParameterError

PRIORITY_RANGE = (0, 99)      # 0: normal scheduling; 1-99: SCHED_FIFO priority (ros2_control's default: 50)


def parse_cpus(text: str) -> list[int]:
    """``"1"``, ``"0,1"``, ``"0-3"`` -> CPU numbers; ``""`` -> [] (any CPU). ValueError naming it."""
    text = str(text).strip()
    if not text:
        return []
    cpus = []
    try:
        for part in text.split(","):
            first, _, last = part.strip().partition("-")
            cpus += list(range(int(first), int(last or first) + 1))
    except ValueError:
        raise ValueError(f"cpu_affinity {text!r} is not a CPU list such as '1', '0,1' or '0-3'") from None
    if not cpus:
        raise ValueError(f"cpu_affinity {text!r} names no CPU")
    available = sorted(os.sched_getaffinity(0))
    unknown = [c for c in cpus if c not in available]
    if unknown:
        raise ValueError(f"cpu_affinity {text!r} names CPUs {unknown} this process may not use "
                         f"(it may use {available})")
    return cpus


def check_priority(priority) -> int:
    p = int(priority)
    if not PRIORITY_RANGE[0] <= p <= PRIORITY_RANGE[1]:
        raise ValueError(f"realtime_priority must be 0 (normal scheduling) or a SCHED_FIFO priority 1-99, got {p}")
    return p


def apply(priority: int, cpus: list[int]) -> list[str]:
    """SCHED_FIFO at ``priority`` (0: leave the scheduling) and the CPU set ``cpus`` ([]: leave
    it) for every thread of this process. Returns what could not be done, one line each."""
    problems = []
    tids = [int(t) for t in os.listdir("/proc/self/task")]
    if cpus:
        try:
            for tid in tids:
                os.sched_setaffinity(tid, cpus)
        except OSError as exc:
            problems.append(f"cpu_affinity {cpus} not set: {exc.strerror}")
    if priority > 0:
        try:
            for tid in tids:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            problems.append(f"SCHED_FIFO priority {priority} not allowed ({exc.strerror}): running with normal "
                            f"scheduling; give the user rtprio (limits.conf) or CAP_SYS_NICE (docs/real-cell.md)")
    return problems


def scheduling() -> dict:
    """This thread's policy, priority and CPUs (for a node's ``~/stats``)."""
    policy = os.sched_getscheduler(0)
    return {"policy": {os.SCHED_FIFO: "SCHED_FIFO", os.SCHED_RR: "SCHED_RR"}.get(policy, "SCHED_OTHER"),
            "priority": os.sched_getparam(0).sched_priority, "cpus": sorted(os.sched_getaffinity(0))}


def configure(node, enabled: bool = True) -> None:
    """Declare ``realtime_priority`` (0) and ``cpu_affinity`` ("") on ``node`` and apply them
    (where ``enabled``: the real-time loop). A bad value stops the node's start naming it
    (ParameterError); what the OS does not allow is a warning."""
    priority = node.declare_parameter("realtime_priority", 0).value
    cpus = node.declare_parameter("cpu_affinity", "").value
    try:
        priority, cpus = check_priority(priority), parse_cpus(cpus)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    if not (priority or cpus):
        return
    if not enabled:
        node.get_logger().info("realtime_priority / cpu_affinity apply to the real-time loop only (lockstep:=false)")
        return
    for problem in apply(priority, cpus):
        node.get_logger().warning(problem)
    node.get_logger().info(f"scheduling: {scheduling()}")


GAP_WARNING = 0.005          # s: a torque this late after the last one is worth a (throttled) warning


class Durations:
    """Durations kept for the 1 kHz loop's statistics: O(1) per value, no allocation (a histogram
    of 10 us bins up to 20 ms, longer ones in the last bin, and the maximum), so that reading
    them in the loop's own thread costs it no deadline."""
    BIN, BINS = 1e-5, 2000

    def __init__(self):
        self.histogram = [0] * self.BINS
        self.reset()

    def reset(self) -> None:
        self.histogram[:] = [0] * self.BINS
        self.count, self.max = 0, 0.0

    def add(self, seconds: float) -> None:
        self.histogram[min(self.BINS - 1, int(seconds / self.BIN))] += 1
        self.count += 1
        if seconds > self.max:
            self.max = seconds

    def percentile(self, q: float) -> float:
        """The q-th percentile, s (to its bin's upper edge; the maximum beyond the last bin)."""
        if not self.count:
            return float("nan")
        i = int(np.searchsorted(np.cumsum(self.histogram), q / 100.0 * self.count))
        return self.max if i >= self.BINS - 1 else min((i + 1) * self.BIN, self.max)

    def summary_ms(self, prefix: str) -> dict:
        """``{prefix}_ms_p50``, ``_p99``, ``_max`` (empty while nothing was added)."""
        if not self.count:
            return {}
        return {f"{prefix}_ms_p50": 1e3 * self.percentile(50), f"{prefix}_ms_p99": 1e3 * self.percentile(99),
                f"{prefix}_ms_max": 1e3 * float(self.max)}


class LoopTiming:
    """A driver's view of its controller on the wall clock (``mujoco_bridge`` in real-time mode):
    ``stale`` steps (taken with no new torque since the last: a missed deadline), ``overruns``
    (steps begun more than a period after their tick: the driver's own loop too slow), and the
    period between torques (:class:`Durations`) with the gaps over 2 and 5 ms, since the last
    :meth:`reset` (a trial)."""

    def __init__(self):
        self.stale = self.overruns = 0
        self.periods = Durations()
        self.reset(0)

    def reset(self, steps: int) -> None:
        self.periods.reset()
        self.commands = self.gaps_over_2ms = self.gaps_over_5ms = 0
        self.last = None
        self._start = (steps, self.stale, self.overruns)    # steps, stale, overruns at the reset

    def command(self, now: float) -> float | None:
        """A torque arrived at wall time ``now``: the gap since the last one if over GAP_WARNING."""
        last, self.last = self.last, now
        self.commands += 1
        if last is None:
            return None
        period = now - last
        self.periods.add(period)
        if period > 0.002:
            self.gaps_over_2ms += 1
            if period > GAP_WARNING:
                self.gaps_over_5ms += 1
                return period
        return None

    def trial(self, steps: int) -> dict:
        """Since the reset: steps, stale, overruns, and the period p50 / p99 / max in ms with the
        gaps over 2 and 5 ms."""
        steps0, stale0, overruns0 = self._start
        out = {"steps": steps - steps0, "stale": self.stale - stale0, "overruns": self.overruns - overruns0,
               "commands": self.commands}
        if self.commands > 2:
            out.update(self.periods.summary_ms("command_period"), gaps_over_2ms=self.gaps_over_2ms,
                       gaps_over_5ms=self.gaps_over_5ms)
        return out
