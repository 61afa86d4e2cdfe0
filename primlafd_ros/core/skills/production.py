"""How a skill is doing at work (issue 34): per skill, the insertions it ran, how many seated,
why the others ended, its time to seat (median, p90) and its wrench-limit faults; a health level
from the success rate over the last ``window`` insertions, as a cell's monitoring alarms on it
(the ``diagnostic_msgs`` levels: OK, WARN, ERROR)."""
from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}


@dataclass
class SkillStats:
    skill: str
    window: int = 20
    insertions: int = 0
    seated: int = 0
    wrench_faults: int = 0
    terminations: Counter = field(default_factory=Counter)
    seat_times: list = field(default_factory=list)
    recent: deque = field(default_factory=deque)

    def record(self, success: bool, termination: str, duration_s: float | None) -> None:
        self.insertions += 1
        self.terminations[str(termination)] += 1
        if termination.startswith("fault: wrench"):
            self.wrench_faults += 1
        if success:
            self.seated += 1
            if duration_s is not None:
                self.seat_times.append(float(duration_s))
        self.recent.append(bool(success))
        while len(self.recent) > self.window:
            self.recent.popleft()

    @property
    def recent_success_rate(self) -> float | None:
        return sum(self.recent) / len(self.recent) if self.recent else None

    def level(self, warn_below: float, error_below: float) -> int:
        """OK until the last ``window`` insertions seat less than ``warn_below`` (WARN) or
        ``error_below`` (ERROR); OK with none yet."""
        rate = self.recent_success_rate
        if rate is None:
            return OK
        return ERROR if rate < error_below else WARN if rate < warn_below else OK

    def summary(self) -> dict:
        t = np.asarray(self.seat_times, dtype=float)
        return {"skill": self.skill, "insertions": self.insertions, "seated": self.seated,
                "success_rate": self.seated / self.insertions if self.insertions else None,
                "recent_success_rate": self.recent_success_rate, "window": self.window,
                "terminations": dict(self.terminations), "wrench_faults": self.wrench_faults,
                "seat_time_median_s": float(np.median(t)) if t.size else None,
                "seat_time_p90_s": float(np.percentile(t, 90)) if t.size else None}
