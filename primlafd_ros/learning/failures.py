"""Why an evaluated episode failed (issue 33): one class per episode, from its record and the
simulator's ground truth (the tip in the *true* hole frame) — a diagnosis for benchmarks, never
something the policy sees.

| class              | the episode                                                           |
|--------------------|-----------------------------------------------------------------------|
| ``seated``         | succeeded                                                             |
| ``wrench_fault``   | ended by the controller's wrench limit                                |
| ``found_stalled``  | ended with the tip inside the hole's opening, partly in (deeper than ``PARTLY_IN``), not seated |
| ``jammed``         | felt an opening (an engagement, a search exit or a recovery) but ended outside it: caught on an edge or a wrong drop |
| ``never_engaged``  | the search ran and never felt the opening                             |
| ``never_touched``  | eq. 5's move never felt eta: ``no_contact``, or (paper exits) held x_enter - delta to the end |
| ``time``           | anything else (the alignment never reached sigma, ...)                 |
"""
from __future__ import annotations

from collections import Counter

PARTLY_IN = 0.001          # m below the true top face: the tip is in the opening
CLASSES = ("seated", "never_engaged", "found_stalled", "jammed", "wrench_fault", "never_touched", "time")


def felt_opening(primitives: list[dict]) -> bool:
    """Whether the search ever felt the opening: an engagement, a ``hole_found`` exit, or an insertion."""
    for p in primitives:
        if p["name"] == "search" and (p.get("reason") == "hole_found" or (p.get("detail") or {}).get("engagements")):
            return True
        if p["name"] in ("insertion", "recovery"):
            return True
    return False


def classify(row: dict) -> str:
    """The class of one :func:`~primlafd_ros.learning.evaluation.evaluate` row."""
    if row["success"]:
        return "seated"
    if str(row["termination"]).startswith("fault"):
        return "wrench_fault"
    tip = row.get("final_tip_in_hole") or [0.0, 0.0, 0.0]
    if tip[2] < -PARTLY_IN:
        return "found_stalled"
    prims = row.get("primitives") or []
    if felt_opening(prims):
        return "jammed"
    if any(p["name"] == "search" for p in prims):
        return "never_engaged"
    if any(p["name"] == "contact" for p in prims) and not any(p.get("reason") == "contact" for p in prims):
        return "never_touched"
    return "time"


def summary(rows: list[dict]) -> dict[str, int]:
    """Counts per class, every class present (0 where none)."""
    c = Counter(classify(r) for r in rows)
    return {k: c.get(k, 0) for k in CLASSES}
