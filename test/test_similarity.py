"""Turning-function similarity (paper §3.4, issue 7): exactness, invariances, metric properties."""
from __future__ import annotations

import math

import numpy as np
import pytest

from primlafd_ros.core.tasks.geometry import GeometryError
from primlafd_ros.core.tasks.similarity import _cost_at_shift, distance, distance_matrix, turning_function
from primlafd_ros.core.tasks.library import TaskLibrary

TOL = 1e-9


def _random_polygon(rng, n=None):
    """A random simple (star-shaped, often non-convex) polygon."""
    n = n or int(rng.integers(3, 12))
    angles = (np.arange(n) + rng.uniform(0.1, 0.9, n)) * 2 * math.pi / n     # increasing, one lap
    radii = rng.uniform(0.4, 1.0, n)
    return np.c_[radii * np.cos(angles), radii * np.sin(angles)]


def _transform(p, angle, scale, offset):
    r = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    return scale * p @ r.T + offset


def _brute_force(p, q, samples=4000, shifts=4000):
    """Dense sampling of s and t; theta by the exact weighted median of the samples."""
    a, b = turning_function(p), turning_function(q)
    s = (np.arange(samples) + 0.5) / samples
    best = np.inf
    for t in np.arange(shifts) / shifts:
        d = a(s + t) - b(s)
        best = min(best, float(np.mean(np.abs(d - np.median(d)))))
    return best


def test_turning_function_of_a_square():
    tf = turning_function([[0, 0], [1, 0], [1, 1], [0, 1]])
    np.testing.assert_allclose(tf.breaks, [0, 0.25, 0.5, 0.75])
    np.testing.assert_allclose(tf.angles, [0, math.pi / 2, math.pi, 3 * math.pi / 2])
    assert tf(1.1) == pytest.approx(tf(0.1) + 2 * math.pi)


def test_non_convex_outline_turns_back_at_its_reflex_vertices():
    l_shape = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]
    tf = turning_function(l_shape)
    assert np.any(np.diff(tf.angles) < 0)                       # the reflex corner
    assert tf(0.999) - tf(0.0) == pytest.approx(1.5 * math.pi)  # +2 pi over the lap less the last turn


def test_distance_to_itself_is_zero_and_invariant_to_pose_scale_start_and_direction():
    rng = np.random.default_rng(0)
    for _ in range(10):
        p, q = _random_polygon(rng), _random_polygon(rng)
        d = distance(p, q)
        assert distance(p, p) == pytest.approx(0.0, abs=TOL)
        moved = _transform(p, rng.uniform(0, 6.3), rng.uniform(0.1, 10), rng.normal(0, 5, 2))
        k = int(rng.integers(1, len(p)))
        assert distance(moved, q) == pytest.approx(d, abs=TOL)
        assert distance(np.roll(p, k, axis=0), q) == pytest.approx(d, abs=TOL)    # another start vertex
        assert distance(p[::-1], q) == pytest.approx(d, abs=TOL)                  # clockwise
        assert distance(q, p) == pytest.approx(d, abs=TOL)                        # symmetric


def test_triangle_inequality_on_random_polygons():
    rng = np.random.default_rng(1)
    polys = [_random_polygon(rng) for _ in range(9)]
    d = distance_matrix(polys)
    n = len(polys)
    for i in range(n):
        for j in range(n):
            for k in range(n):
                assert d[i, k] <= d[i, j] + d[j, k] + TOL


@pytest.mark.slow
def test_exact_distance_agrees_with_a_dense_brute_force_evaluation():
    rng = np.random.default_rng(2)
    for _ in range(4):
        p, q = _random_polygon(rng, 5), _random_polygon(rng, 6)
        exact, brute = distance(p, q), _brute_force(p, q)
        assert abs(brute - exact) < 2e-3, (exact, brute)     # sampling s and t densely converges to it
        # the minimum over the vertex-meets-vertex shifts is the minimum over all shifts
        a, b = turning_function(p), turning_function(q)
        dense = min(_cost_at_shift(a, b, t) for t in np.arange(5000) / 5000)
        assert exact <= dense + 1e-12


def test_library_ranks_neighbours_sensibly():
    lib = TaskLibrary.load()
    names = lib.names()
    d = dict(zip(names, distance_matrix([lib[n].hole for n in names])))
    idx = {n: i for i, n in enumerate(names)}
    near = lambda a, b: d[a][idx[b]]
    assert near("round", "hexadecagon") < near("round", "rectangle")
    assert near("round", "ellipse") < near("round", "triangle")
    assert near("rectangle", "parallelogram") < near("rectangle", "round")
    assert near("triangle", "round") > near("hexadecagon", "round") * 3


@pytest.mark.parametrize("bad, words", [
    ([[0, 0], [1, 1], [1, 0], [0, 1]], "self-intersecting"),
    ([[0, 0], [1, 0], [2, 0]], "degenerate"),
    ([[0, 0], [1, 0]], "at least 3 vertices"),
    ([[0, 0], [1, float("nan")], [0, 1]], "finite"),
])
def test_bad_polygons_are_refused_naming_the_problem(bad, words):
    with pytest.raises(GeometryError, match=words):
        distance(bad, [[0, 0], [1, 0], [0, 1]])


def test_the_clearance_of_square_pegs_in_a_square_hole():
    """Twice the smallest gap: a 10 mm peg in a 12 mm hole has 2 mm; one that does not fit, none."""
    from primlafd_ros.core.tasks.geometry import clearance

    def square(side):
        h = side / 2
        return np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    assert clearance(square(0.010), square(0.012)) == pytest.approx(0.002)
    assert clearance(square(0.013), square(0.012)) == 0.0
