"""Planar outlines of pegs and holes (metres, counter-clockwise, hole frame xy).

Pure shapely + numpy. A task's peg outline comes from vertices or a named generator; its hole
is the peg outline offset outward by half the clearance with mitred corners, so every hole edge
is parallel to a peg edge at exactly ``clearance / 2`` (paper §4.1: 1 mm clearance). Curved
outlines are tessellated finely enough that the polygon deviates from the true curve by less
than a stated tolerance (``curve_tolerance``). MuJoCo collides convex hulls only, so plates and
non-convex pegs are split into convex pieces (:func:`convex_decomposition`).
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
import shapely
from shapely.geometry import LinearRing, Polygon

#: largest allowed deviation of a tessellated curve from the true curve (m); the issue asks for
#: a clearance error below 0.05 mm, and the polygon's deviation from the curve bounds it
DEFAULT_CURVE_TOLERANCE = 4.9e-5


class GeometryError(ValueError):
    """An outline that cannot be used: self-intersecting, degenerate, unknown generator."""


# ----------------------------------------------------------------------------- validation
def as_polygon(vertices: Sequence[Sequence[float]], what: str = "polygon") -> np.ndarray:
    """Validate a simple polygon and return it as a counter-clockwise (N, 2) array."""
    pts = np.asarray(vertices, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3:
        raise GeometryError(f"{what}: needs at least 3 vertices given as [x, y] pairs")
    if not np.all(np.isfinite(pts)):
        raise GeometryError(f"{what}: vertices must be finite numbers")
    if np.allclose(pts[0], pts[-1]):
        pts = pts[:-1]
    if abs(signed_area(pts)) < 1e-10 and not _has_crossing(pts):
        raise GeometryError(f"{what}: degenerate (zero area)")
    if not LinearRing(pts).is_simple:
        raise GeometryError(f"{what}: self-intersecting outline")
    if Polygon(pts).area < 1e-10:
        raise GeometryError(f"{what}: degenerate (zero area)")
    if not LinearRing(pts).is_ccw:
        pts = pts[::-1].copy()
    return pts


def _has_crossing(pts: np.ndarray) -> bool:
    """Two non-adjacent edges cross (a bow-tie), as opposed to a collapsed outline."""
    ring = LinearRing(pts)
    return not ring.is_simple and Polygon(pts).buffer(0).area > 1e-12


def signed_area(pts: np.ndarray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def is_convex(pts: np.ndarray, tol: float = 1e-12) -> bool:
    d1 = np.roll(pts, -1, axis=0) - pts
    d2 = np.roll(d1, -1, axis=0)
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return bool(np.all(cross >= -tol))


# ----------------------------------------------------------------------------- generators
def segments_for_arc(radius: float, tolerance: float, arc: float = 2 * math.pi) -> int:
    """Number of chords so an arc of ``radius`` deviates from them by at most ``tolerance``.

    Chord sagitta s = r (1 - cos(pi / n)) for n chords on a full circle.
    """
    n_full = math.pi / math.acos(max(-1.0, 1.0 - tolerance / radius))
    return max(3, int(math.ceil(n_full * arc / (2 * math.pi))))


def circle(diameter: float, tolerance: float = DEFAULT_CURVE_TOLERANCE, segments: int | None = None):
    r = diameter / 2
    n = segments or 4 * math.ceil(segments_for_arc(r, tolerance) / 4)
    a = 2 * math.pi * np.arange(n) / n
    return np.c_[r * np.cos(a), r * np.sin(a)]


def regular_polygon(sides: int, circumradius: float | None = None, side: float | None = None,
                    rotation_deg: float = 0.0):
    if (circumradius is None) == (side is None):
        raise GeometryError("regular_polygon: give exactly one of circumradius or side")
    if int(sides) < 3:
        raise GeometryError("regular_polygon: sides must be >= 3")
    n = int(sides)
    r = circumradius if circumradius is not None else side / (2 * math.sin(math.pi / n))
    a = 2 * math.pi * np.arange(n) / n + math.radians(rotation_deg) - math.pi / 2 + math.pi / n
    return np.c_[r * np.cos(a), r * np.sin(a)]


def rectangle(width: float, height: float):
    w, h = width / 2, height / 2
    return np.array([[-w, -h], [w, -h], [w, h], [-w, h]])


def parallelogram(base: float, side: float, angle_deg: float):
    """Base along x, the other side at ``angle_deg`` to it; centred on its centroid."""
    a = math.radians(angle_deg)
    v = np.array([[0, 0], [base, 0], [base + side * math.cos(a), side * math.sin(a)],
                  [side * math.cos(a), side * math.sin(a)]])
    return v - v.mean(axis=0)


def ellipse(width: float, height: float, tolerance: float = DEFAULT_CURVE_TOLERANCE):
    a, b = width / 2, height / 2
    # with uniform parameter steps dt the chord sagitta is ~ max(a, b) dt^2 / 8 (worst at the
    # ends of the major axis, where curvature radius b^2/a meets chord length b dt)
    n = 4 * math.ceil(2 * math.pi * math.sqrt(max(a, b) / (8 * tolerance)) / 4)
    t = 2 * math.pi * np.arange(n) / n
    return np.c_[a * np.cos(t), b * np.sin(t)]


def keyed_round(diameter: float, key_width: float, key_depth: float,
                tolerance: float = DEFAULT_CURVE_TOLERANCE):
    """A round outline with a rectangular key protruding along +y (M12-style coding key)."""
    r = diameter / 2
    half = key_width / 2
    phi0 = math.asin(half / r)
    arc = 2 * math.pi - 2 * phi0
    n = segments_for_arc(r, tolerance, arc)
    # arc from the key's right edge round the bottom to its left edge (counter-clockwise)
    t = math.pi / 2 + phi0 + arc * np.arange(n + 1) / n
    pts = np.c_[r * np.cos(t), r * np.sin(t)]
    top = r * math.cos(phi0) + key_depth
    key = np.array([[half, top], [-half, top]])
    # pts runs from (-half, y0) round the bottom to (+half, y0); the key closes it at the top
    return np.vstack([pts, key])


def rj45_plug(body_width: float = 11.68e-3, body_height: float = 6.6e-3,
              latch_width: float = 6.0e-3, latch_height: float = 1.6e-3):
    """RJ45 plug cross-section (IEC 60603-7 class dimensions): body plus latch tab on top."""
    w, h = body_width / 2, body_height / 2
    lw = latch_width / 2
    return np.array([[-w, -h], [w, -h], [w, h], [lw, h], [lw, h + latch_height],
                     [-lw, h + latch_height], [-lw, h], [-w, h]])


GENERATORS: dict[str, Callable[..., np.ndarray]] = {
    "circle": circle,
    "regular_polygon": regular_polygon,
    "rectangle": rectangle,
    "parallelogram": parallelogram,
    "ellipse": ellipse,
    "keyed_round": keyed_round,
    "rj45_plug": rj45_plug,
}


def generate(spec: dict, what: str = "outline") -> np.ndarray:
    """Build an outline from ``{"generator": name, ...kwargs}`` or ``{"vertices": [[x, y], ...]}``."""
    spec = dict(spec)
    if "vertices" in spec:
        if set(spec) - {"vertices"}:
            raise GeometryError(f"{what}: 'vertices' takes no other keys, got {sorted(set(spec) - {'vertices'})}")
        return as_polygon(spec["vertices"], what)
    name = spec.pop("generator", None)
    if name not in GENERATORS:
        raise GeometryError(f"{what}: unknown generator {name!r}; known: {', '.join(sorted(GENERATORS))}")
    try:
        pts = GENERATORS[name](**spec)
    except TypeError as exc:
        raise GeometryError(f"{what}: generator {name!r}: {exc}") from None
    return as_polygon(pts, what)


# ----------------------------------------------------------------------------- offset, clearance
def offset_outline(pts: np.ndarray, distance: float) -> np.ndarray:
    """Offset a CCW polygon outward by ``distance`` with mitred corners (same vertex count)."""
    pts = as_polygon(pts)
    nxt = np.roll(pts, -1, axis=0)
    edge = nxt - pts
    normal = np.c_[edge[:, 1], -edge[:, 0]] / np.linalg.norm(edge, axis=1, keepdims=True)
    # line i: n_i . x = n_i . p_i + d ; vertex i is the intersection of lines i-1 and i
    c = np.einsum("ij,ij->i", normal, pts) + distance
    n_prev, c_prev = np.roll(normal, 1, axis=0), np.roll(c, 1)
    out = np.empty_like(pts)
    for i in range(len(pts)):
        a = np.array([n_prev[i], normal[i]])
        if abs(np.linalg.det(a)) < 1e-12:  # collinear edges: move the vertex along the normal
            out[i] = pts[i] + distance * normal[i]
        else:
            out[i] = np.linalg.solve(a, [c_prev[i], c[i]])
    return as_polygon(out, "offset outline")


def clearance(peg: np.ndarray, hole: np.ndarray) -> float:
    """Diametral clearance: twice the smallest gap between the peg's and the hole's boundary."""
    p, h = Polygon(peg), Polygon(hole)
    if not h.contains(p):
        return 0.0
    return 2.0 * p.exterior.distance(h.exterior)


def curve_deviation(pts: np.ndarray, true_curve: Callable[[np.ndarray], np.ndarray]) -> float:
    """Largest distance from the polygon's edges to a true curve given as a sampler of points."""
    dense = true_curve(np.linspace(0, 2 * math.pi, 20000, endpoint=False))
    return float(LinearRing(pts).distance(shapely.points(dense)).max())


# ----------------------------------------------------------------------------- convex pieces
def convex_decomposition(region: Polygon, tol: float = 1e-12) -> list[np.ndarray]:
    """Split a polygon (holes allowed) into convex CCW pieces.

    Constrained Delaunay triangulation, then Hertel–Mehlhorn merging: two pieces sharing an
    edge are merged while their union stays convex. At most 4x the optimal piece count.
    """
    tris = [np.asarray(t.exterior.coords)[:-1] for t in
            shapely.constrained_delaunay_triangles(region).geoms if t.area > tol]
    pieces = [as_polygon(t) for t in tris]
    merged = True
    while merged:
        merged = False
        # try to merge the largest pieces first: fewer, fatter pieces collide faster
        order = sorted(range(len(pieces)), key=lambda i: -abs(signed_area(pieces[i])))
        for ii, i in enumerate(order):
            for j in order[ii + 1:]:
                u = _merge_if_convex(pieces[i], pieces[j])
                if u is not None:
                    pieces[i] = u
                    pieces.pop(j)
                    merged = True
                    break
            if merged:
                break
    return pieces


def _merge_if_convex(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    pa, pb = Polygon(a), Polygon(b)
    shared = pa.boundary.intersection(pb.boundary)
    if shared.length < 1e-9:
        return None
    u = pa.union(pb)
    if u.geom_type != "Polygon" or len(u.interiors):
        return None
    u = shapely.simplify(u, 1e-10)
    if abs(u.convex_hull.area - u.area) > 1e-12 * max(1.0, u.area) + 1e-14:
        return None
    pts = np.asarray(u.exterior.coords)[:-1]
    pts = _drop_collinear(pts)
    return as_polygon(pts) if is_convex(as_polygon(pts)) else None


def _drop_collinear(pts: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    keep = []
    n = len(pts)
    for i in range(n):
        a, b, c = pts[i - 1], pts[i], pts[(i + 1) % n]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        if abs(cross) > tol:
            keep.append(b)
    return np.array(keep)


def plate_region(hole: np.ndarray, margin: float) -> Polygon:
    """The plate's top face: a square around the hole with ``margin`` on every side, minus the hole."""
    minx, miny, maxx, maxy = Polygon(hole).bounds
    half = max(maxx - minx, maxy - miny) / 2 + margin
    cx, cy = (minx + maxx) / 2, (miny + maxy) / 2
    outer = [(cx - half, cy - half), (cx + half, cy - half), (cx + half, cy + half), (cx - half, cy + half)]
    return Polygon(outer, [hole[::-1]])
