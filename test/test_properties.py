"""Property-based tests (hypothesis) where the input space is large (issue 48): rotations and pose
errors round-trip, the estimate check's bounds, the turning distance's invariances, parameter
validation, the pose-error bound's text, and bag reading of files cut anywhere. Each property
is stated from first principles, not from the function under test."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)

from primlafd_ros.core.params import SPECS, ParameterError, PrimitiveParams
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.robot.pose_error import (EstimateError, Perturbation, check_estimate, estimate_error,
                                                estimate_from_error)
from primlafd_ros.core.skills.error_bound import ErrorBound
from primlafd_ros.core.tasks.similarity import distance
from primlafd_ros.core.transforms import (axis_angle, matrix_from_quaternion, matrix_to_rpy, quaternion_from_matrix,
                                          rotation_from_vector, rpy_to_matrix)

FAST = settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
angle = st.floats(-math.pi, math.pi, allow_nan=False)
pitch = st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3, allow_nan=False)
unit = st.floats(-1.0, 1.0, allow_nan=False)
EXPERT = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")


def _rx(a):
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def _ry(a):
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def _rz(a):
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


# ---------------------------------------------------------------------------------- rotations
@FAST
@given(angle, pitch, angle)
def test_rpy_is_rz_ry_rx_and_reads_back(roll, p, yaw):
    r = rpy_to_matrix((roll, p, yaw))
    np.testing.assert_allclose(r, _rz(yaw) @ _ry(p) @ _rx(roll), atol=1e-12)   # REP-103, composed by hand
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(matrix_to_rpy(r), (roll, p, yaw), atol=1e-9)


@FAST
@given(unit, unit, unit, unit)
def test_a_quaternion_and_its_matrix_round_trip_with_w_not_negative(w, x, y, z):
    q = np.array([w, x, y, z])
    if np.linalg.norm(q) < 1e-3:
        return
    q = q / np.linalg.norm(q)
    r = matrix_from_quaternion(q)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    back = quaternion_from_matrix(r)
    assert back[0] >= 0 and np.linalg.norm(back) == pytest.approx(1.0)
    assert np.allclose(back, q, atol=1e-9) or np.allclose(back, -q, atol=1e-9)       # q and -q: one rotation
    if abs(q[0]) > 1e-6:
        np.testing.assert_allclose(back, q if q[0] > 0 else -q, atol=1e-9)
    np.testing.assert_allclose(matrix_from_quaternion(back), r, atol=1e-12)


@FAST
@given(unit, unit, unit, st.floats(-3.0, 3.0, allow_nan=False))
def test_axis_angle_turns_about_its_axis(x, y, z, a):
    axis = np.array([x, y, z])
    if np.linalg.norm(axis) < 1e-3:
        return
    k = axis / np.linalg.norm(axis)
    r = axis_angle(axis, a)
    np.testing.assert_allclose(r @ k, k, atol=1e-12)                                 # the axis stays
    assert (np.trace(r) - 1) / 2 == pytest.approx(math.cos(a), abs=1e-12)            # by the angle
    np.testing.assert_allclose(rotation_from_vector(k * a), r, atol=1e-12)


# ---------------------------------------------------------------------------------- pose errors
@FAST
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.01), st.floats(0.0, 0.2))
def test_a_drawn_error_is_inside_its_bound_and_an_estimate_reads_it_back(seed, mm, rad):
    bounds = Perturbation(mm, rad)
    delta = bounds.sample(seed)
    assert np.all(np.abs(delta[:3]) <= mm) and np.all(np.abs(delta[3:]) <= rad)
    fixture = Perturbation.matrix(np.array([0.5, -0.1, 0.2, 0.1, -0.2, 1.0]))
    est = estimate_from_error(fixture, delta)
    np.testing.assert_allclose(estimate_error(fixture, est), delta, atol=1e-9)
    np.testing.assert_allclose(check_estimate(fixture, est, bounds), delta, atol=1e-9)


@FAST
@given(st.integers(0, 5), st.floats(1.01, 3.0))
def test_an_estimate_beyond_the_told_error_on_any_axis_is_refused_naming_it(axis, factor):
    bounds = Perturbation()
    delta = np.zeros(6)
    delta[axis] = factor * (bounds.max_translation if axis < 3 else bounds.max_rotation)
    name = ("x", "y", "z", "roll", "pitch", "yaw")[axis]
    with pytest.raises(EstimateError, match=f"in {name},"):
        check_estimate(np.eye(4), estimate_from_error(np.eye(4), delta), bounds)


@FAST
@given(st.floats(0.0, 50.0), st.floats(0.0, 29.0))
def test_the_bound_reads_back_from_its_text(mm, deg):
    b = ErrorBound.from_units(mm, deg)
    again = ErrorBound.parse(b.text())
    # to the text's 6 significant digits, and mm / deg rounded to 1e-9 (ErrorBound.mm, .deg)
    assert again.translation == pytest.approx(b.translation, rel=1e-5, abs=1e-12)
    assert again.rotation == pytest.approx(b.rotation, rel=1e-5, abs=math.radians(1e-9))
    # the approach is above the highest plate, the entry floor below the lowest
    assert b.approach_height(0.01) > b.plate_top(0.01) >= 0.0 >= b.plate_bottom() > b.entry_floor()


@FAST
@given(st.one_of(st.text(max_size=8), st.floats(allow_nan=True).map(lambda v: f"{v},1"),
                 st.floats(max_value=-1e-6).map(lambda v: f"{v},1")))
def test_a_bad_bound_is_refused_with_a_message_naming_it(text):
    try:
        b = ErrorBound.parse(text)
    except ValueError as exc:
        assert "pose error" in str(exc)
        return
    assert math.isfinite(b.translation) and b.translation >= 0 and 0 <= b.rotation < math.radians(30)


# ---------------------------------------------------------------------------------- parameters
@FAST
@given(st.sampled_from(sorted(SPECS)), st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers()))
def test_every_parameter_outside_its_range_or_not_finite_is_refused_by_name(name, value):
    s = SPECS[name]
    inside = isinstance(value, (int, float)) and math.isfinite(value) and s.low <= value <= s.high
    if inside:
        assert EXPERT.replace(**{name: value})[name] == float(value)
        return
    with pytest.raises(ParameterError, match=name):
        EXPERT.replace(**{name: value})


# ---------------------------------------------------------------------------------- turning distance
def _polygon(n, radii, phase):
    return [(r * math.cos(phase + 2 * math.pi * k / n), r * math.sin(phase + 2 * math.pi * k / n))
            for k, r in zip(range(n), radii)]


star = st.integers(3, 7).flatmap(lambda n: st.tuples(st.just(n), st.lists(st.floats(0.5, 1.5), min_size=n, max_size=n)))


@settings(max_examples=25, deadline=None, derandomize=True)
@given(star, star, angle, st.integers(0, 6), st.floats(0.2, 5.0))
def test_the_turning_distance_is_a_symmetric_shape_distance(p_spec, q_spec, turn, start, scale):
    """Zero on itself; symmetric; the same for the shape turned, scaled, moved or listed from
    another vertex (star-shaped polygons with vertices at increasing angles: always simple)."""
    p, q = _polygon(p_spec[0], p_spec[1], 0.1), _polygon(q_spec[0], q_spec[1], 0.3)
    d = distance(p, q)
    assert distance(p, p) == pytest.approx(0.0, abs=1e-9)
    assert distance(q, p) == pytest.approx(d, abs=1e-9)
    c, s = math.cos(turn), math.sin(turn)
    moved = [(scale * (c * x - s * y) + 3.0, scale * (s * x + c * y) - 1.0) for x, y in p]
    k = start % len(moved)
    assert distance(moved[k:] + moved[:k], q) == pytest.approx(d, abs=1e-7)


# ---------------------------------------------------------------------------------- bags cut anywhere
@pytest.fixture(scope="module")
def written_bag(tmp_path_factory):
    from primlafd_ros.recording.bags import BagWriter
    from sensor_msgs.msg import JointState
    path = tmp_path_factory.mktemp("bag") / "whole.mcap"
    w = BagWriter(path, flush_period=1e9)
    for i in range(40):
        m = JointState()
        m.name, m.position = ["j"], [float(i)]
        w.write("/joint_states", m, 1_000_000 * i)
        if i % 10 == 9:
            w.flush()
    w.close()
    return path.read_bytes()


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.floats(0.0, 1.0))
def test_a_bag_cut_anywhere_is_refused_clearly_or_read_in_order_up_to_the_cut(written_bag, tmp_path, where):
    from primlafd_ros.recording.bags import BagError, BagReader
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(written_bag[:int(where * (len(written_bag) - 1))])
    try:
        BagReader(cut)
    except BagError as exc:
        assert str(cut) in str(exc) and ("truncated" in str(exc) or "not an MCAP" in str(exc))
    else:
        pytest.fail("a cut bag was read as whole")
    try:
        msgs = list(BagReader(cut, allow_truncated=True).messages())
    except BagError as exc:                      # too short to hold even the magic
        assert "not an MCAP" in str(exc)
        return
    values = [m.decode().position[0] for m in msgs]
    assert values == [float(i) for i in range(len(values))]                # in order, none invented


def test_the_mid_range_set_is_the_middle_of_every_table_1_range():
    from primlafd_ros.core.params import TABLE_1, PrimitiveParams
    mid = PrimitiveParams.mid_range().as_dict()
    assert mid["insertion_depth"] == pytest.approx(0.025)          # Table 1: [0, 0.05] m
    for spec in TABLE_1:
        assert mid[spec.name] == pytest.approx((spec.low + spec.high) / 2), spec.name
