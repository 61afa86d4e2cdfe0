"""The plate's top face from the wrist sensor's centres of pressure, and the seated call it gives."""
from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from primlafd_ros.core.skills import plate as PL
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.plate import PlateEstimate, center_of_pressure
from primlafd_ros.core.skills.primitives import CompliantInsertion, PolicyConfig, TaskObservation
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.transforms import rpy_to_matrix
from primlafd_ros.core.resources import config_path

LIB = TaskLibrary.load()
EXPERT = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")


def wrench_about_tip(points_tip, forces_tip):
    """Total force and torque about the tip of point forces (tip frame)."""
    f = np.sum(forces_tip, axis=0)
    tau = np.sum([np.cross(r, fi) for r, fi in zip(points_tip, forces_tip)], axis=0)
    return f, tau


def test_centre_of_pressure_is_the_normal_force_weighted_contact_point_whatever_the_friction():
    rng = np.random.default_rng(3)
    r = rpy_to_matrix(rng.uniform(-0.1, 0.1, 3))
    p = np.array([0.01, -0.02, 0.003])
    pts = np.array([[0.012, 0.004, 0.0], [-0.010, 0.008, 0.0]])        # on the end face (tip z = 0)
    fz = np.array([3.0, 1.0])
    forces = np.c_[rng.uniform(-1, 1, (2, 2)), fz]                      # with friction along the face
    f, tau = wrench_about_tip(pts, forces)
    c = center_of_pressure(p, r, r @ f, r @ tau)
    np.testing.assert_allclose(c, p + r @ ((pts * fz[:, None]).sum(0) / fz.sum()), atol=1e-12)
    assert center_of_pressure(p, r, r @ (f * 0.1), r @ tau) is None, "too light a touch: no reading"
    face = Polygon([(-0.005, -0.005), (0.005, -0.005), (0.005, 0.005), (-0.005, 0.005)])
    assert center_of_pressure(p, r, r @ f, r @ tau, face) is None, "outside the end face: not an end-face contact"


def test_plate_fit_recovers_a_tilted_plate_and_ignores_the_walls_of_the_hole():
    a, b, c = math.tan(math.radians(5.0)), -math.tan(math.radians(4.0)), 0.0012
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.02, 0.02, (40, 2))
    plate = PlateEstimate(np.array([0.0, 0.0, c + 0.0005]))
    for x, y in xy:
        plate.add(np.array([x, y, a * x + b * y + c + rng.normal(0, 2e-5)]), tip=np.array([0.0, 0.0, c]))
    for x, y in xy[:6]:                                    # the peg's edge pressing inside the hole
        plate.add(np.array([x, y, a * x + b * y + c - 0.002]), tip=np.array([0.0, 0.0, c - 0.001]))
    plate.add(np.array([0.0, 0.0, -0.010]), tip=np.array([0.0, 0.0, c - 0.012]))   # dropped in: not taken
    np.testing.assert_allclose(plate.coefficients[:2], [a, b], atol=1e-3)      # slopes to 0.06 deg
    assert plate.coefficients[2] == pytest.approx(c, abs=3e-5)
    n = np.array([-a, -b, 1.0]) / math.sqrt(1 + a * a + b * b)
    seat = np.array([0.0, 0.0, c]) - 0.020 * n                         # 20 mm down the plate's normal
    assert plate.depth(seat) == pytest.approx(0.020, abs=2e-5)


def test_the_plate_is_the_upper_envelope_even_when_most_points_are_wrong():
    """The peg half in the hole presses on its walls below the top face: more such points than
    true ones, all lower than the plate, and no plate steeper than the pose error allows."""
    a = math.tan(math.radians(4.0))
    plate = PlateEstimate(np.zeros(3), amplitude=0.008)
    for x in np.linspace(-0.012, 0.012, 5):                    # the peg's rim sliding on the plate
        for y in (-0.012, 0.012):
            plate.add(np.array([x, y, a * x]), tip=np.zeros(3))
    for x, y in zip(np.linspace(-0.004, 0.004, 15), np.linspace(0.0, 0.005, 15)):
        plate.add(np.array([x, y, a * x - 0.0015]), tip=np.array([0.0, 0.0, -0.0015]))
    assert np.hypot(*plate.coefficients[:2]) <= PL.MAX_SLOPE + 1e-9
    assert plate.depth(np.array([0.0, 0.0, -0.020])) == pytest.approx(0.020, abs=3e-4)
    assert plate.band == pytest.approx(PL.MAX_SLOPE * 0.008 + PL.BAND_MARGIN)


def test_without_centres_of_pressure_the_plate_is_level_through_the_first_touch():
    plate = PlateEstimate(np.array([0.001, 0.002, 0.0015]))
    assert plate.depth(np.array([0.0, 0.0, -0.0185])) == pytest.approx(0.020)
    few = PlateEstimate(np.zeros(3))
    few.add(np.array([0.01, 0.0, 0.0]), tip=np.zeros(3))             # one point: no tilt to read
    np.testing.assert_allclose(few.coefficients, [0.0, 0.0, 0.0], atol=1e-9)


def tobs(t, p, r=np.eye(3)):
    return TaskObservation(t=t, position=np.asarray(p, float), rotation=r, force=np.zeros(3))


def test_a_peg_jammed_short_on_a_tilted_plate_is_not_seated_but_one_on_the_seat_is():
    """The false 'seated' the first-touch reading gave: on a plate tilted 7 deg the upright 30 mm
    peg first touches with its rim, the tip 1.8 mm above the plate's top face at the hole."""
    task = LIB["round"]
    tilt = math.radians(7.0)
    a = math.tan(tilt)                                     # plate z = a x (hole centre at the origin)
    r_peg = 0.015
    touch = np.array([-0.004, 0.0, a * (-0.004 + r_peg)])  # its rim at +x rests on the plate
    plate = PlateEstimate(touch)
    for x in np.linspace(-0.02, 0.02, 9):                  # where the search felt the plate
        for y in np.linspace(-0.02, 0.02, 9):
            plate.add(np.array([x, y, a * x]), tip=touch)
    normal = np.array([-a, 0.0, 1.0]) / math.hypot(a, 1.0)
    r_hole = rpy_to_matrix((0.0, -tilt, 0.0))              # the peg, in the hole, follows its axis
    np.testing.assert_allclose(r_hole[:, 2], normal, atol=1e-12)

    def insertion(depth_reached, first_touch_only):
        prim = CompliantInsertion(EXPERT, task, PolicyConfig())
        prim.plate = PlateEstimate(touch) if first_touch_only else plate
        p = -depth_reached * normal
        prim.enter(tobs(5.0, p + [0, 0, 0.005], r_hole))
        return [prim.exit(tobs(5.0 + 0.1 * i, p, r_hole)) for i in range(1, 8)]

    short = task.depth - task.success_tolerance - 0.0005    # 2.5 mm short of the seat
    assert "seated" in insertion(short, first_touch_only=True), "the old reading: a false seat"
    assert "seated" not in insertion(short, first_touch_only=False)
    assert "seated" in insertion(task.depth, first_touch_only=False)
    assert "seated" not in insertion(task.depth + 0.003, first_touch_only=False), \
        "3 mm past the seat is not the seat (beside the plate, not in the hole)"
