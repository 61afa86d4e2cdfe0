"""Shape similarity of hole contours by their turning functions (paper §3.4; Arkin et al. 1991).

The **turning function** Theta(s) of a simple polygon, listed counter-clockwise and scaled to
perimeter 1, is the angle of its tangent against the x axis as a function of the arc length s
from a reference vertex: a step function that starts at the first edge's direction and steps by
each vertex's turning angle (left turns up, the reflex vertices of a non-convex outline down),
gaining 2 pi over one lap; beyond s = 1 it continues as Theta(s + 1) = Theta(s) + 2 pi.

The **distance** is the L1 distance between two turning functions minimised over a rotation
theta (adding a constant) and over the reference point t (a shift along the contour):

    d(A, B) = min_{t, theta} int_0^1 |Theta_A(s + t) - Theta_B(s) + theta| ds

It is invariant to translation, scale, rotation, the starting vertex and the listing direction
(both are normalised to counter-clockwise), symmetric, and a metric (Arkin et al.).

**Algorithm (exact).** For a fixed shift t the integrand is a step function; its best theta is
the length-weighted median of the steps' values and the cost follows in O((n + m) log(n + m)).
Between two shifts at which a vertex of A meets a vertex of B the steps keep their values and
their lengths change linearly in t, so for each theta the cost is linear in t and the minimum
over theta is concave in t: the minimum over t lies at such a vertex-meets-vertex shift. The
distance is therefore the minimum over the n m shifts t = s_B[j] - s_A[i]: exact up to floating
point rounding (the tests check 1e-9 against invariances and a dense brute-force evaluation).
Cost O(n m (n + m) log(n + m)); 0.1 s for two 40-vertex curves.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from primlafd_ros.core.tasks.geometry import GeometryError, as_polygon

TWO_PI = 2 * math.pi


@dataclass(frozen=True)
class TurningFunction:
    """Theta on [0, 1): ``breaks[k]`` is where the k-th edge starts, ``angles[k]`` its direction."""

    breaks: np.ndarray      # (n,), breaks[0] = 0, increasing, < 1
    angles: np.ndarray      # (n,), cumulative tangent angle of each edge, rad

    def __call__(self, s) -> np.ndarray:
        """Theta(s) for any real s (Theta(s + 1) = Theta(s) + 2 pi)."""
        s = np.asarray(s, dtype=float)
        laps = np.floor(s)
        k = np.searchsorted(self.breaks, s - laps, side="right") - 1
        return self.angles[k] + TWO_PI * laps


def turning_function(vertices: Sequence[Sequence[float]], what: str = "polygon") -> TurningFunction:
    """The turning function of a simple polygon (any orientation; collinear vertices dropped)."""
    pts = as_polygon(vertices, what)                       # counter-clockwise, validated
    edges = np.roll(pts, -1, axis=0) - pts
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    keep = lengths > 1e-12 * lengths.max()
    if keep.sum() < 3:
        raise GeometryError(f"{what}: degenerate (fewer than 3 edges of non-zero length)")
    edges, lengths = edges[keep], lengths[keep]
    direction = np.arctan2(edges[:, 1], edges[:, 0])
    turn = np.angle(np.exp(1j * (np.roll(direction, -1) - direction)))   # at the end of each edge
    # drop zero turns (collinear vertices): merge those edges
    starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]]) / lengths.sum()
    angles = direction[0] + np.concatenate([[0.0], np.cumsum(turn)[:-1]])
    if not math.isclose(float(np.sum(turn)), TWO_PI, abs_tol=1e-6):
        raise GeometryError(f"{what}: turning angles sum to {np.degrees(np.sum(turn)):.3f} deg, not 360 "
                            "(not a simple polygon)")
    distinct = np.concatenate([[True], np.abs(np.diff(angles)) > 1e-12])
    return TurningFunction(breaks=starts[distinct], angles=angles[distinct])


def _cost_at_shift(a: TurningFunction, b: TurningFunction, t: float) -> float:
    """min over theta of int_0^1 |Theta_A(s + t) - Theta_B(s) + theta| ds, for one shift t."""
    a_breaks = np.mod(a.breaks - t, 1.0)
    cuts = np.unique(np.concatenate([[0.0, 1.0], a_breaks, b.breaks]))
    cuts = cuts[(cuts >= 0.0) & (cuts <= 1.0)]
    lengths = np.diff(cuts)
    mid = (cuts[:-1] + cuts[1:]) / 2
    ok = lengths > 0
    lengths, mid = lengths[ok], mid[ok]
    diff = a(mid + t) - b(mid)
    order = np.argsort(diff)
    diff, lengths = diff[order], lengths[order]
    cum = np.cumsum(lengths)
    median = diff[int(np.searchsorted(cum, 0.5 * cum[-1]))]
    return float(np.sum(lengths * np.abs(diff - median)))


def distance(p, q) -> float:
    """d(P, Q): the L1 turning-function distance, exact (see the module docstring); P and Q are
    vertex lists or :class:`TurningFunction`."""
    a = p if isinstance(p, TurningFunction) else turning_function(p, "first polygon")
    b = q if isinstance(q, TurningFunction) else turning_function(q, "second polygon")
    shifts = np.unique(np.mod(a.breaks[:, None] - b.breaks[None, :], 1.0).ravel())
    return min(_cost_at_shift(a, b, float(t)) for t in shifts)


def distance_matrix(polygons: Sequence) -> np.ndarray:
    """Symmetric matrix of :func:`distance` between every pair."""
    tfs = [p if isinstance(p, TurningFunction) else turning_function(p, f"polygon {i + 1}")
           for i, p in enumerate(polygons)]
    n = len(tfs)
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            out[i, j] = out[j, i] = distance(tfs[i], tfs[j])
    return out
