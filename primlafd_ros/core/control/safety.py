"""Safety limits of a cell: what the controller enforces whatever the policy asks for.

* a **wrench limit** on the F/T reading (force and torque norms, in the sensor's frame, about its
  origin: what the sensor itself takes), as ISO/TS 15066 separates contact: ``max_force`` /
  ``max_torque`` are quasi-static limits, exceeded for longer than ``transient_time``; a
  transient (an impact: the peg landing on the seat is a 10-20 ms spike through the sensor's
  50 Hz filter) may reach ``transient_factor`` times them. Either exceeded, the controller backs
  the tool off along its axis by ``backoff`` and holds there; the episode ends with ``fault:
  wrench_limit`` (:data:`WRENCH_FAULT`) and scores as a failure;
* a **workspace box** around the nominal hole (its frame: z up from the plate's top face):
  targets outside are clamped into it, and counted;
* a **Cartesian speed limit** on targets: a target further from the last one than
  ``max_speed`` allows for the time between them is brought closer, and counted.

The defaults protect an ATI Mini45 (SI-145-5 calibration: 145 N in x/y, 290 N in z, 5 N m) and
3D-printed pegs: 80 N is 55 % of the sensor's x/y range, 2.5 N m half its torque range; the
transient factor 1.8 keeps the transient limits (144 N, 4.5 N m) inside the sensor's calibrated
range (145 N, 5 N m); 0.25 m/s is the reduced speed of ISO 10218-1 for collaborative operation.
A first choice of 40 N ended 3 of 12 episodes of the default preset's demonstration start
(development poses) at the impact of the peg on the hole's seat (41-54 N peaks in the
simulation's rigid contact; BENCHMARKS.md); over the graph, where the policy's targets arrive a
few steps later, the same impact on rj45 reached 83 N for a few ms: a transient, not a press.
The same limits act in-process and over the graph (the controller enforces them in both), so
learning in simulation sees what a real cell would allow.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

WRENCH_FAULT = "wrench_limit"


class LimitError(ValueError):
    """A safety limit that is not a finite positive number (names it)."""


@dataclass(frozen=True)
class SafetyLimits:
    max_force: float = 80.0          # N, norm of the F/T force reading
    max_torque: float = 2.5          # N m, norm of the F/T torque reading
    workspace_xy: float = 0.06       # m, half-width of the box around the nominal hole, x and y
    workspace_below: float = 0.06    # m, how far below the nominal top face targets may go
    workspace_above: float = 0.12    # m, how far above it (the start pose is 0.08 m up)
    max_speed: float = 0.25          # m/s, of the commanded target
    backoff: float = 0.003           # m, along the tool's axis away from the tip, after a wrench limit
    hold_time: float = 0.5           # s, the back-off holds at least this long before new targets count
    transient_time: float = 0.05     # s, how long a reading may exceed max_force / max_torque (an impact)
    transient_factor: float = 1.8    # a transient may reach this many times max_force / max_torque

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise LimitError(f"safety limit {f.name} must be a finite number > 0, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        if self.transient_factor < 1.0:
            raise LimitError(f"safety limit transient_factor must be >= 1 (a transient may exceed the quasi-static "
                             f"limits, not stay below them), got {self.transient_factor!r}")

    @classmethod
    def from_mapping(cls, values: dict) -> "SafetyLimits":
        """From node parameters or a config (only the known names; LimitError otherwise)."""
        unknown = set(values) - {f.name for f in fields(cls)}
        if unknown:
            raise LimitError(f"unknown safety limit(s) {sorted(unknown)}; known: {[f.name for f in fields(cls)]}")
        return cls(**values)


def wrench_violation(limits: SafetyLimits, wrench, factor: float = 1.0) -> str | None:
    """What of the F/T reading ``wrench`` (fx fy fz tx ty tz) exceeds ``factor`` times the
    limits, or None."""
    w = wrench.tolist() if isinstance(wrench, np.ndarray) else list(wrench)   # 1 kHz: plain floats
    f2, fmax = w[0] * w[0] + w[1] * w[1] + w[2] * w[2], factor * limits.max_force
    if f2 > fmax * fmax:
        return f"force {math.sqrt(f2):.1f} N > {fmax:g} N"
    t2 = w[3] * w[3] + w[4] * w[4] + w[5] * w[5] if len(w) >= 6 else 0.0
    tmax = factor * limits.max_torque
    if t2 > tmax * tmax:
        return f"torque {math.sqrt(t2):.2f} N m > {tmax:g} N m"
    return None


class TargetFilter:
    """The workspace box and the speed limit applied to each new target (base frame).

    ``frame`` is the nominal hole pose (4x4, base frame). ``counts`` says how often each acted."""

    def __init__(self, limits: SafetyLimits, frame: np.ndarray):
        self.limits, self.frame = limits, np.asarray(frame, dtype=float)
        self.counts = {"workspace_clamped": 0, "speed_limited": 0}
        self.last: tuple[np.ndarray, float] | None = None

    @property
    def low(self) -> np.ndarray:
        return np.array([-self.limits.workspace_xy, -self.limits.workspace_xy, -self.limits.workspace_below])

    @property
    def high(self) -> np.ndarray:
        return np.array([self.limits.workspace_xy, self.limits.workspace_xy, self.limits.workspace_above])

    def forget(self) -> None:
        """A new trial (or a held pose): the next target is not speed-limited against the last."""
        self.last = None

    def __call__(self, position: np.ndarray, now: float) -> np.ndarray:
        """The target position to use: clamped into the box, then no faster than ``max_speed``
        from the last target. A target inside both limits is returned as given (bit for bit:
        limits that do not act change nothing)."""
        p = np.asarray(position, dtype=float)
        r, o = self.frame[:3, :3], self.frame[:3, 3]
        local = r.T @ (p - o)
        low, high = self.low, self.high
        if np.any(local < low) or np.any(local > high):
            p = r @ np.minimum(np.maximum(local, low), high) + o
            self.counts["workspace_clamped"] += 1
        if self.last is not None:
            step = p - self.last[0]
            dist = float(np.linalg.norm(step))
            allowed = self.limits.max_speed * max(now - self.last[1], 0.0)
            if dist > allowed + 1e-9:
                p = self.last[0] + step * (allowed / dist)
                self.counts["speed_limited"] += 1
        self.last = (p, float(now))
        return p
