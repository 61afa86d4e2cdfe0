"""The task library and the MuJoCo world built from it."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon
from shapely.ops import unary_union

from primlafd_ros.core.tasks import geometry
from primlafd_ros.core.control.impedance import ImpedanceController, Target
from primlafd_ros.core.tasks.library import TaskError, TaskLibrary
from primlafd_ros.sim.arm_model import MujocoArmModel
from primlafd_ros.core.robot.pose_error import Perturbation
from primlafd_ros.sim.simulator import Simulator, solve_ik

REPO = Path(__file__).resolve().parent.parent

PRINTED = ["round", "triangle", "parallelogram", "rectangle", "hexadecagon", "ellipse"]
LIB = TaskLibrary.load()


@pytest.fixture(scope="module")
def aligned_sim():
    return Simulator(LIB, perturbation=Perturbation(0.0, 0.0))


def test_library_has_the_papers_eight_tasks():
    assert set(LIB.names()) == set(PRINTED) | {"rj45", "waterproof"}


def _mesh_outline(model, geom: int) -> np.ndarray:
    """Top-face (max z) outline of a prism mesh geom, in its body frame."""
    mid = model.geom_dataid[geom]
    v = model.mesh_vert[model.mesh_vertadr[mid]:model.mesh_vertadr[mid] + model.mesh_vertnum[mid]]
    # mesh vertices are stored relative to the mesh frame; put them back in the geom's body frame
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, model.geom_quat[geom])
    v = v @ r.reshape(3, 3).T + model.geom_pos[geom]
    return v


@pytest.mark.parametrize("name", LIB.names())
def test_every_task_compiles_and_its_plate_is_the_hole(name, aligned_sim):
    w = aligned_sim.world_for(name)
    m = w.model
    task = LIB[name]
    hole_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hole")
    pieces = []
    for g in range(m.ngeom):
        if m.geom_bodyid[g] == hole_body and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            v = _mesh_outline(m, g)
            top = v[np.isclose(v[:, 2], v[:, 2].max())][:, :2]
            pieces.append(Polygon(top).convex_hull)
    assert len(pieces) == len(w.scene.plate_pieces)
    # MuJoCo stores mesh vertices in float32: snap to a 0.1 um grid before joining the pieces
    pieces = [shapely.set_precision(p, 1e-7) for p in pieces]
    union = unary_union(pieces)
    # the pieces tile the plate without overlaps, leaving exactly the task's hole open
    assert sum(p.area for p in pieces) == pytest.approx(union.area, rel=1e-6)
    assert len(union.interiors) == 1
    hole = Polygon(union.interiors[0])
    assert hole.symmetric_difference(Polygon(task.hole)).area < 1e-5 * hole.area


def _peg_outline(model) -> Polygon:
    peg_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "peg")
    parts = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] == peg_body and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            v = _mesh_outline(model, g)
            parts.append(Polygon(v[np.isclose(v[:, 2], v[:, 2].min())][:, :2]).convex_hull)
    return unary_union(parts)


@pytest.mark.parametrize("name", PRINTED)
def test_clearance_of_generated_geometry_is_one_millimetre(name, aligned_sim):
    w = aligned_sim.world_for(name)
    peg = _peg_outline(w.model)
    hole = Polygon(LIB[name].hole)
    assert hole.contains(peg)
    gap = peg.exterior.distance(hole.exterior)
    assert 2 * gap * 1e3 == pytest.approx(1.00, abs=0.05)
    # the play is the same on every edge: the largest edge-midpoint gap is also 0.5 mm
    ring = np.asarray(peg.exterior.coords)
    mids = (ring[1:] + ring[:-1]) / 2
    from shapely import points
    edge_gaps = hole.exterior.distance(points(mids))
    assert 2 * edge_gaps.max() * 1e3 == pytest.approx(1.00, abs=0.05)


@pytest.mark.parametrize("name,curve", [
    ("round", lambda t: np.c_[0.015 * np.cos(t), 0.015 * np.sin(t)]),
    ("ellipse", lambda t: np.c_[0.017 * np.cos(t), 0.012 * np.sin(t)]),
])
def test_curved_outlines_are_fine_enough(name, curve):
    assert geometry.curve_deviation(LIB[name].peg, curve) < 0.05e-3


def _push(sim, name, dx, seconds=1.2):
    """Start 0.5 mm above the hole (offset dx along x) and push the peg down with 4 N."""
    info = sim.reset(name, 0)
    w = sim.world
    hole = sim.true_hole_pose()
    at = lambda p: hole[:3, :3] @ np.asarray(p) + hole[:3, 3]  # noqa: E731
    above = hole.copy()
    above[:3, 3] = at([dx, 0.0, 0.0005])
    w.data.qpos[:] = solve_ik(w.model, w.tip_site, above, info.start_q)
    sim._hold_q = w.data.qpos.copy()
    state = sim.step(None)
    arm = MujocoArmModel(w.model)
    ctl = ImpedanceController([2000] * 3 + [100] * 3, w.torque_limit)
    k = np.array([2000.0, 2000.0, 400.0, 40.0, 40.0, 40.0])
    target = Target(at([dx, 0.0, -sim.library[name].depth - 0.01]), hole[:3, :3])
    for _ in range(int(seconds / sim.dt)):
        state = sim.step(ctl.update(arm.state(state.q, state.qd), target, k))
    return sim.tip_in_true_hole(), state


@pytest.mark.parametrize("name", LIB.names())
def test_aligned_peg_enters_and_offset_peg_is_stopped_by_the_plate(name, aligned_sim):
    tip, _ = _push(aligned_sim, name, 0.0)
    assert aligned_sim.success(), f"aligned peg should seat, tip at {tip * 1e3} mm"
    tip, state = _push(aligned_sim, name, 0.002)
    assert not aligned_sim.success()
    assert tip[2] > -0.5e-3, f"2 mm offset peg went {tip[2] * 1e3:.2f} mm into the plate"
    # it rests on the plate: the sensor feels the plate pushing back (the 4 N + K_z * 10 mm)
    assert -state.wrench[2] > 3.0


def test_wrench_is_zero_at_rest_and_tool_weight_compensated(aligned_sim):
    aligned_sim.reset("round", 0)
    w = aligned_sim.world
    for _ in range(50):
        st = aligned_sim.step(None)
    assert np.abs(st.wrench).max() < 1e-6
    assert w.tool_mass > 0.5   # sensor half + gripper + peg


def test_perturbation_within_bounds_and_differs_per_seed():
    p = Perturbation()
    deltas = np.array([p.sample(s) for s in range(200)])
    assert np.all(np.abs(deltas[:, :3]) <= 0.005) and np.all(np.abs(deltas[:, 3:]) <= math.radians(6))
    assert np.abs(deltas[:, :3]).max() > 0.0045 and np.abs(deltas[:, 3:]).max() > math.radians(5.4)
    assert len({tuple(np.round(d, 12)) for d in deltas}) == 200
    np.testing.assert_array_equal(p.sample(5), p.sample(5))


def test_reset_moves_the_hole_without_recompiling_and_hides_it_from_the_robot():
    sim = Simulator(LIB)
    info0 = sim.reset("rectangle", 1)
    model = sim.world.model
    pose1 = sim.true_hole_pose()
    info1 = sim.reset("rectangle", 2)
    assert sim.world.model is model
    pose2 = sim.true_hole_pose()
    assert not np.allclose(pose1, pose2)
    nominal = LIB["rectangle"].nominal_hole_pose.matrix()
    for pose, seed in ((pose1, 1), (pose2, 2)):
        delta = np.linalg.inv(nominal) @ pose
        assert np.all(np.abs(delta[:3, 3]) <= 0.005 + 1e-12)
        np.testing.assert_allclose(delta[:3, 3], Perturbation().sample(seed)[:3], atol=1e-12)
    # the mocap plate in the physics is at the true pose
    np.testing.assert_allclose(sim.world.data.mocap_pos[0], pose2[:3, 3])
    # what the robot is told: the nominal pose only
    assert info0.nominal_hole_pose == info1.nominal_hole_pose == LIB["rectangle"].nominal_hole_pose
    assert not any("true" in f for f in info1.__dataclass_fields__)


def test_user_tasks_from_yaml_without_code(tmp_path):
    f = tmp_path / "tasks.yaml"
    f.write_text("""
defaults: {depth: 0.015, success_tolerance: 0.002, peg_length: 0.04,
           nominal_hole_pose: {xyz: [0.45, 0.0, 0.1], rpy_deg: [0, 0, 0]}}
tasks:
  pentagon: {peg: {generator: regular_polygon, sides: 5, circumradius: 0.014}}
  d_shape:
    peg: {vertices: [[-0.01, -0.012], [0.004, -0.012], [0.01, -0.006], [0.012, 0.0], [0.01, 0.006], [0.004, 0.012], [-0.01, 0.012]]}
    clearance: 0.0008
""")
    lib = TaskLibrary.load(f)
    assert lib["pentagon"].clearance == pytest.approx(0.001)
    assert lib["d_shape"].clearance == pytest.approx(0.0008)
    sim = Simulator(lib, perturbation=Perturbation(0.0, 0.0))
    _push(sim, "d_shape", 0.0)
    assert sim.success()


def test_a_users_tasks_file_inherits_the_package_defaults(tmp_path):
    """config/examples/my_tasks.yaml and any file of one's own: no `defaults:` block to repeat; a
    `defaults:` of its own and a task's fields override the package's key by key."""
    package = TaskLibrary.load()["round"]
    shipped = TaskLibrary.load(REPO / "config" / "examples" / "my_tasks.yaml")
    assert shipped["pentagon"].depth == package.depth
    assert shipped["pentagon"].nominal_hole_pose == package.nominal_hole_pose
    assert shipped["pentagon"].clearance == pytest.approx(0.001)
    assert shipped["square_tight"].clearance == pytest.approx(0.0005)
    f = tmp_path / "mine.yaml"
    f.write_text("defaults: {depth: 0.015}\ntasks:\n  hex: {peg: {generator: regular_polygon, sides: 6, "
                 "circumradius: 0.012}, peg_length: 0.05}\n")
    hex_ = TaskLibrary.load(f)["hex"]
    assert (hex_.depth, hex_.peg_length, hex_.success_tolerance) == (0.015, 0.05, package.success_tolerance)
    f.write_text("defaults: [depth]\ntasks:\n  hex: {peg: {generator: circle, diameter: 0.01}}\n")
    with pytest.raises(TaskError, match="'defaults:' must be a mapping"):
        TaskLibrary.load(f)


@pytest.mark.parametrize("tasks,needle", [
    ("bow: {peg: {vertices: [[0, 0], [0.01, 0.01], [0.01, 0], [0, 0.01]]}}", "self-intersecting"),
    ("flat: {peg: {vertices: [[0, 0], [0.01, 0], [0.02, 0]]}}", "degenerate"),
    ("odd: {peg: {generator: star, points: 5}}", "unknown generator 'star'"),
    ("nopeg: {depth: 0.01}", "missing field 'peg'"),
    ("typo: {peg: {generator: circle, diameter: 0.01}, dpth: 0.01}", "unknown field"),
    ("neg: {peg: {generator: circle, diameter: 0.01}, depth: -0.01}", "'depth' must be a finite positive"),
])
def test_bad_tasks_get_clear_errors(tmp_path, tasks, needle):
    f = tmp_path / "bad.yaml"
    f.write_text("defaults: {depth: 0.015, success_tolerance: 0.002, peg_length: 0.04, "
                 "nominal_hole_pose: {xyz: [0.45, 0, 0.1]}}\ntasks:\n  " + tasks + "\n")
    with pytest.raises(TaskError, match=needle.replace("(", r"\(")):
        TaskLibrary.load(f)


def test_unknown_task_names_the_known_ones():
    with pytest.raises(TaskError, match="unknown task 'hexagon'.*round"):
        LIB["hexagon"]


def test_cli_tasks_json_and_bad_task_error():
    out = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "tasks", "--json"],
                         capture_output=True, text=True, check=True).stdout
    doc = json.loads(out)
    rows = {t["name"]: t for t in doc["tasks"]}
    assert rows["round"]["clearance_mm"] == pytest.approx(1.0, abs=0.05)
    assert rows["rj45"]["depth"] == pytest.approx(0.014)
    assert all(len(r["peg"]) >= 3 and len(r["hole"]) >= 3 for r in rows.values())
    bad = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "sim-bench", "--task", "nope"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown task 'nope'" in bad.stderr and "Traceback" not in bad.stderr


def test_cli_sim_bench_reports_steps_per_second():
    out = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "sim-bench", "--task", "rectangle",
                          "--seconds", "0.3", "--repeats", "1", "--json"],
                         capture_output=True, text=True, check=True).stdout
    r = json.loads(out)
    assert r["task"] == "rectangle" and r["pieces"] == 4 and r["steps_per_s"] > 0
    assert r["mean_contacts"] > 0, "the peg must be in contact with the plate while benchmarking"
