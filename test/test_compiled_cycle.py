"""The simulated cell's 1 kHz MuJoCo calls in C (sim/_cycle.c through sim/compiled_cycle.py)
against the Python paths they replace: the same physics, the same F/T wrench, the same arm states."""
from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.sim.episode import EpisodeRunner
from primlafd_ros.core.resources import config_path
from primlafd_ros.sim import compiled_cycle
from primlafd_ros.sim.arm_model import MujocoArmModel
from primlafd_ros.sim.simulator import SimulationError, Simulator

built = pytest.mark.skipif(compiled_cycle.module() is None, reason="primlafd_ros.sim._cycle is not built here")


def test_compiled_cycle_is_built_and_used_where_a_compiler_exists(monkeypatch):
    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler here: the Python paths serve")
    assert compiled_cycle.module() is not None, "primlafd_ros.sim._cycle not built: run ./bootstrap.sh"
    sim = Simulator()
    sim.reset("round", 0)
    assert sim._compiled_step is not None and sim._sensor._compiled is not None
    assert MujocoArmModel(sim.world.model)._compiled is not None
    monkeypatch.setenv("PRIMLAFD_COMPILED_CYCLE", "0")       # the switch back to Python
    sim.reset("round", 0)
    assert sim._compiled_step is None and sim._sensor._compiled is None
    assert MujocoArmModel(sim.world.model)._compiled is None


class _Recorder:
    """Every 10th step's robot state and arm state."""

    def __init__(self):
        self.rows = []
        self.k = 0

    def __call__(self, state, arm_state, command, active):
        if self.k % 10 == 0:
            self.rows.append((state, arm_state, active))
        self.k += 1


def _episode(monkeypatch, flag: str, task: str, seed: int):
    monkeypatch.setenv("PRIMLAFD_COMPILED_CYCLE", flag)
    runner = EpisodeRunner()
    rec = _Recorder()
    params = PrimitiveParams.load(config_path("expert_params.yaml"), key=task)
    result = runner.run(task, params, seed, record=False, on_step=rec)
    return result, rec.rows, runner


@built
def test_an_episode_in_contact_is_the_same_on_both_paths(monkeypatch):
    """A whole rectangle episode (contact, search, insertion): bit-identical joint states and arm
    kinematics (the same MuJoCo functions on the same numbers), the wrench to 1e-12 N (the
    filter's sums in another order), the same primitives and outcome."""
    py, py_rows, py_runner = _episode(monkeypatch, "0", "rectangle", 2)
    c, c_rows, c_runner = _episode(monkeypatch, "1", "rectangle", 2)
    assert py_runner.sim._compiled_step is None and c_runner.sim._compiled_step is not None
    assert py.success and c.success and py.termination == c.termination == "seated"
    assert [r["name"] for r in py.primitives] == [r["name"] for r in c.primitives]
    assert [r["t_exit"] for r in py.primitives] == [r["t_exit"] for r in c.primitives]
    assert len(py_rows) == len(c_rows) > 500
    touched = 0
    for (s0, a0, p0), (s1, a1, p1) in zip(py_rows, c_rows):
        assert p0 == p1 and s0.time == s1.time
        for name in ("q", "qd", "effort"):
            assert np.array_equal(getattr(s0, name), getattr(s1, name)), name
        assert np.allclose(s0.wrench, s1.wrench, rtol=0, atol=1e-12)
        for name in ("position", "rotation", "jacobian", "gravity", "task_inertia"):
            assert np.array_equal(getattr(a0, name), getattr(a1, name)), name
        touched += abs(s0.wrench[2]) > 1.0
    assert touched > 50          # the comparison covered contact, not only free space


@built
@pytest.mark.parametrize("flag", ["0", "1"])
def test_non_finite_torques_are_refused_and_nothing_moves(monkeypatch, flag):
    monkeypatch.setenv("PRIMLAFD_COMPILED_CYCLE", flag)
    sim = Simulator()
    sim.reset("round", 0)
    before = sim.step(None)
    with pytest.raises(SimulationError, match="joint torques must be finite"):
        sim.step([0.0, math.nan, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(SimulationError, match="expected 6 joint torques"):
        sim.step(np.zeros(5))
    after = sim.state()
    assert after.time == before.time and np.array_equal(after.q, before.q)
    sim.step(np.zeros(6))         # still usable
    assert sim.time > before.time


@built
def test_the_arm_model_takes_any_joint_array(monkeypatch):
    """A strided or integer q (what a ROS message may give) gives the same state as a float array."""
    sim = Simulator()
    sim.reset("round", 0)
    arm = MujocoArmModel(sim.world.model)
    q = sim.state().q
    wide = np.zeros((6, 2))
    wide[:, 0] = q
    a, b = arm.state(q, np.zeros(6)), arm.state(wide[:, 0], np.zeros(6, dtype=int))
    for name in ("position", "rotation", "jacobian", "gravity"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    monkeypatch.setenv("PRIMLAFD_COMPILED_CYCLE", "0")
    ref = MujocoArmModel(sim.world.model).state(q, np.zeros(6))
    for name in ("position", "rotation", "jacobian", "gravity", "task_inertia"):
        assert np.array_equal(getattr(a, name), getattr(ref, name)), name


@built
def test_the_extension_refuses_bad_buffers_by_name():
    c = compiled_cycle.module()
    ok = [np.zeros(6), np.eye(3), np.zeros((6, 3)), np.zeros(3), np.eye(3), np.zeros((3, 6)), np.zeros(6)]
    c.ft_update(*ok)
    bad = list(ok)
    bad[2] = np.zeros((6, 2))
    with pytest.raises(ValueError, match="gravity_map has 12 elements, expected 18"):
        c.ft_update(*bad)
    bad = list(ok)
    bad[6] = np.zeros(6, dtype=np.float32)
    with pytest.raises(TypeError, match="wrench must be"):
        c.ft_update(*bad)
    bad = list(ok)
    bad[1] = np.eye(3).T
    with pytest.raises(TypeError, match="rotation must be a C-contiguous"):
        c.ft_update(*bad)
    with pytest.raises(TypeError, match="physics_step\\(\\) takes 9 arguments"):
        c.physics_step(0, 0, 0)
    with pytest.raises(ValueError, match="null MuJoCo pointer"):
        c.physics_step(0, 0, 0, *[np.zeros(6)] * 6)
    with pytest.raises(TypeError, match="arm_state\\(\\) takes 17 arguments"):
        c.arm_state()
