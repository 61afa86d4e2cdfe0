"""Primitive parameters read off the demonstrations: where a demonstration-informed BO starts.

A person's demonstrations are not primitive executions, but several Table-1 parameters have a
direct counterpart in what the demonstration bags record (pose, contact force, the controller's
target and stiffness, all in the hole frame at 10 Hz). Each demonstration is segmented without
its phase labels (a real kinesthetic demonstration has none):

* *touch* — the first tick whose contact force along the hole's z exceeds ``TOUCH_FORCE``;
* *entry* — the first later tick at least ``ENTRY_DROP`` below the touch height (the peg in);
* the end — the last tick.

Then, as medians over the demonstrations (maxima for the search extent):

| parameter                      | read as |
|--------------------------------|---------|
| contact_force_threshold (eta)  | the largest contact force in the ``TOUCH_WINDOW`` after touch |
| search_amplitude_x, _y (A, B)  | both ``COVERAGE`` x the largest horizontal offset (|x| or |y|) of where the demonstrations entered the hole, in the robot's *nominal* hole frame: the hole-pose uncertainty the search must cover (the margin covers poses beyond the demonstrations' and the search's lag behind its target under friction). Pooled over x and y: a fixture's position tolerance is one bound in every horizontal direction, and 20 samples of it estimate that bound better than 10 per axis (per axis, 10 demonstrations put B at 4.9 mm for the connectors, inside the 5 mm error: 15 -> 19 and 19 -> 23 of 40 dev poses pooled, printed shapes -2 of 240; measured 2026-12-14, commit 73bb581). ``COVERAGE`` 1.75 (was 1.5; measured 2026-12-15, commit dd27d7a): with k_xy <= 600 N/m the friction of the press lags the peg ~3 mm behind its target, and a grid search found both connectors best at 8-9 mm; the start alone on 40 dev poses, same run: 250 -> 263 of 320, 7 of 8 tasks up |
| search_depth (gamma)           | how far below the peg the target was at the person's firmest press while feeling for the hole (the largest gap, touch to entry): their typical press (the median gap, ~1.2 N) is enough for a hand that stays over the opening, not for a Lissajous sweep that passes over it |
| search_stiffness_*             | the commanded stiffness from touch to entry |
| insertion_depth (lambda)       | how far below the touch height the target went after entry |
| insertion_stiffness_x, _y, _z, _yaw | the commanded stiffness after entry |
| insertion_stiffness_roll, _pitch | the same torque as the person's at the robot's misalignment: k_demo x (the largest angle between the person's target and the peg after entry) / (the largest tilt of the seated peg in the robot's nominal hole frame). The person aims along the hole; the robot aims along its nominal frame and must yield to the hole's tilt, so it may press on the walls no harder than they did |
| recovery_attempts (n_retry)    | how many times, after entry, the person lifted the peg ``RETRY_RISE`` back up and pushed again (median): retries in place before the search goes on (:mod:`.recovery`) |
| search_exit_depth (zeta)       | how far the peg had dropped below the touch height when the person stopped feeling and began to push it in (the first tick from entry on at which their target goes down faster than ``PUSH_RATE``; ``search_depth / 2`` if it never does): the drop at which they decided it was in |
| search_frequency (n1/T)        | the slowest sweep that completes one whole Lissajous figure in the time the episode leaves for the search: 1 / (episode time limit - the person's time to touch - their time from entry to the end). A faster sweep passes over the opening before the peg can drop in (measured: one figure per episode takes the printed shapes' demonstration start from 14-17 to 17-19 of 20) |
| yaw_frequency (n2/T)           | as many yaw oscillations per Lissajous figure as at the middle of the box (n2/n1 = 10) |

The rest has no counterpart: contact_displacement (delta) (how far the robot's own alignment
ends above the plate is not in the data), and the default preset's extension (the guided
search's lead and dip depths and dwell, the torque-following gain, :data:`.params.EXTENSION`):
the person keeps the peg level, slides it over the edge they feel rather than stopping at a dip,
and turns it by hand, so nothing in the bags says how a robot should tilt, when it should stop
or how fast it should yield; nor does anything say how long a stalled robot should wait, how
far it should back off or how far to turn (``stall_time``, ``recovery_lift``, ``recovery_yaw``:
the person does not stall as a position-controlled press does). These take the middle of the optimiser's coordinates
(:mod:`.parameterisation`), 0 for parameters the configuration does not learn (the paper's
primitives). Every value is clipped into its range, and the result says where each came from.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from primlafd_ros.core.params import AXES, HIGH, LOW, NAMES, PrimitiveParams

TOUCH_FORCE = 1.0      # N
ENTRY_DROP = 0.001     # m
TOUCH_WINDOW = 5       # ticks (0.5 s at 10 Hz)
COVERAGE = 1.75        # search amplitude / largest hole offset seen in the demonstrations
PUSH_RATE = 0.005      # m/s: a target going down faster than this, from the entry tick on, is the person pushing in
RATE_HZ = 10.0         # the demonstrations' tick rate
RETRY_RISE = 0.001     # m: the peg lifted this far above its deepest point since entry is the person retrying
FROM_DEMONSTRATIONS = ("contact_force_threshold", "search_amplitude_x", "search_amplitude_y", "search_frequency",
                       "yaw_frequency", "search_depth", "search_exit_depth",
                       *[f"search_stiffness_{a}" for a in AXES], "insertion_depth",
                       *[f"insertion_stiffness_{a}" for a in AXES], "recovery_attempts")


class DemonstrationError(ValueError):
    """Demonstrations from which the parameters cannot be read (no contact, never entered...)."""


@dataclass(frozen=True)
class DemoSignals:
    """One demonstration at 10 Hz in the hole frame (SI units)."""

    position: np.ndarray          # (n, 3) TCP
    force: np.ndarray             # (n, 3) contact force on the tool
    target_position: np.ndarray   # (n, 3) the controller's target
    stiffness: np.ndarray         # (n, 6) commanded
    nominal_position: np.ndarray  # (n, 3) TCP in the robot's *nominal* hole frame (where it believes the hole is)
    rotation: np.ndarray | None = None          # (n, 3, 3) TCP orientation, hole frame
    target_rotation: np.ndarray | None = None   # (n, 3, 3) the controller's target orientation, hole frame
    nominal_rotation: np.ndarray | None = None  # (n, 3, 3) TCP orientation in the nominal hole frame


def segment(d: DemoSignals, name: str = "demonstration") -> tuple[int, int]:
    """(touch, entry) tick indices; DemonstrationError if the demonstration has neither."""
    touching = np.flatnonzero(d.force[:, 2] > TOUCH_FORCE)
    if not len(touching):
        raise DemonstrationError(f"{name}: the contact force never exceeds {TOUCH_FORCE} N (no touch)")
    touch = int(touching[0])
    below = np.flatnonzero(d.position[touch:, 2] < d.position[touch, 2] - ENTRY_DROP)
    if not len(below):
        raise DemonstrationError(f"{name}: the peg never goes {ENTRY_DROP * 1e3:g} mm below where it touched")
    return touch, touch + int(below[0])


def _angle(r: np.ndarray) -> np.ndarray:
    """Rotation angle of each of a stack of rotation matrices, rad."""
    return np.arccos(np.clip((np.trace(r, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))


def in_nominal(position_in_hole: np.ndarray, hole_pose: np.ndarray, nominal_pose: np.ndarray) -> np.ndarray:
    """TCP positions (rows, hole frame) in the robot's nominal hole frame."""
    base = np.asarray(position_in_hole) @ hole_pose[:3, :3].T + hole_pose[:3, 3]
    return (base - nominal_pose[:3, 3]) @ nominal_pose[:3, :3]


def push_start(d: DemoSignals, entry: int) -> int | None:
    """The first tick at or after entry at which the target goes down faster than ``PUSH_RATE``
    (the person pushing the peg in), or None if it never does."""
    down = np.flatnonzero(np.diff(d.target_position[entry:, 2]) < -PUSH_RATE / RATE_HZ)
    return entry + int(down[0]) + 1 if len(down) else None


def retries(z: np.ndarray) -> int:
    """How many times a peg's height ``z`` (from entry on) rose ``RETRY_RISE`` above its deepest
    point so far and went down again: the person backing off and trying again in place."""
    n, low, up = 0, float(z[0]), False
    for v in z:
        if not up and v > low + RETRY_RISE:
            n, up = n + 1, True
        elif up and v < low + RETRY_RISE / 2:
            up = False
        low = min(low, float(v))
    return n


def estimate(demos: Sequence[DemoSignals], coords, names: Sequence[str] | None = None,
             episode_time_limit: float = 20.0) -> tuple[PrimitiveParams, dict]:
    """(parameters, {name: "demonstrations" | "middle"}) from the demonstrations; ``coords`` is
    the optimiser's :class:`~.parameterisation.Parameterisation` (its middle fills the rest);
    ``episode_time_limit`` (s) is the trials' (it sets the search frequency)."""
    if not demos:
        raise DemonstrationError("no demonstrations to read parameters from")
    names = names or [f"demonstration {i + 1}" for i in range(len(demos))]
    rows = {"eta": [], "ax": [], "ay": [], "gamma": [], "k_search": [], "lam": [], "k_ins": [], "lag": [], "tilt": [],
            "zeta": [], "t_touch": [], "t_push": [], "retries": []}
    for d, name in zip(demos, names):
        touch, entry = segment(d, name)
        z_touch = d.position[touch, 2]
        rows["eta"].append(d.force[touch:touch + TOUCH_WINDOW, 2].max())
        rows["ax"].append(abs(d.nominal_position[entry, 0]))
        rows["ay"].append(abs(d.nominal_position[entry, 1]))
        rows["gamma"].append(np.max(d.position[touch:entry, 2] - d.target_position[touch:entry, 2]))
        rows["k_search"].append(np.median(d.stiffness[touch:entry], axis=0))
        rows["lam"].append(np.max(z_touch - d.target_position[entry:, 2]))
        rows["k_ins"].append(np.median(d.stiffness[entry:], axis=0))
        rows["t_touch"].append(touch / RATE_HZ)
        rows["t_push"].append((len(d.position) - 1 - entry) / RATE_HZ)
        rows["retries"].append(retries(d.position[entry:, 2]))
        push = push_start(d, entry)
        if push is not None:
            rows["zeta"].append(z_touch - d.position[push - 1, 2])
        if d.rotation is not None:
            rows["lag"].append(_angle(np.einsum("nji,njk->nik", d.target_rotation[entry:], d.rotation[entry:])).max())
            rows["tilt"].append(float(np.arccos(np.clip(abs(d.nominal_rotation[-1][2, 2]), 0.0, 1.0))))
    values = dict(zip(NAMES, coords.from_unit(np.full(coords.dim, 0.5)).vector()))
    amplitude = COVERAGE * max(np.max(rows["ax"]), np.max(rows["ay"]))     # one horizontal bound
    read = {"contact_force_threshold": np.median(rows["eta"]), "search_amplitude_x": amplitude,
            "search_amplitude_y": amplitude, "search_depth": np.median(rows["gamma"]),
            "insertion_depth": np.median(rows["lam"]), "recovery_attempts": np.median(rows["retries"])}
    k_s, k_i = np.median(rows["k_search"], axis=0), np.median(rows["k_ins"], axis=0)
    for i, a in enumerate(AXES):
        read[f"search_stiffness_{a}"], read[f"insertion_stiffness_{a}"] = k_s[i], k_i[i]
    if rows["lag"] and max(rows["tilt"]) > 0:
        scale = max(rows["lag"]) / max(rows["tilt"])
        read["insertion_stiffness_roll"] = k_i[3] * min(1.0, scale)
        read["insertion_stiffness_pitch"] = k_i[4] * min(1.0, scale)
    # one whole Lissajous figure in what the episode leaves after the person's approach and push
    search_time = episode_time_limit - np.median(rows["t_touch"]) - np.median(rows["t_push"])
    middle_ratio = values["yaw_frequency"] / values["search_frequency"]      # the box middle's n2/n1 (> 0)
    read["search_frequency"] = 1.0 / max(search_time, 1.0 / HIGH[NAMES.index("search_frequency")])
    read["yaw_frequency"] = middle_ratio * read["search_frequency"]
    values.update({n: float(v) for n, v in read.items()})
    values["search_exit_depth"] = float(np.median(rows["zeta"])) if rows["zeta"] else values["search_depth"] / 2
    box_lo, box_hi = np.array(coords.lo), np.array(coords.hi)
    clipped = {n: float(np.clip(values[n], max(LOW[i], box_lo[i]), min(HIGH[i], box_hi[i])))
               if n in coords.names else 0.0 for i, n in enumerate(NAMES)}
    if clipped["search_exit_depth"] > clipped["search_depth"]:
        clipped["search_exit_depth"] = clipped["search_depth"]
    source = {n: ("demonstrations" if n in FROM_DEMONSTRATIONS else "middle") for n in coords.names}
    if not rows["zeta"]:
        source["search_exit_depth"] = "middle"       # nobody pushed: gamma / 2
    return PrimitiveParams(clipped), source
