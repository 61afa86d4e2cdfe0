"""The impedance controller (eq. 2) on the simulated arm, and its watchdog and NaN guard."""
from __future__ import annotations

import numpy as np
import pytest

from primlafd_ros.core.control.impedance import ArmState, ImpedanceController, SupervisedController, Target
from primlafd_ros.core.skills.primitives import K_MAX
from primlafd_ros.control.compiled_law import make_controller
from primlafd_ros.sim.arm_model import MujocoArmModel
from primlafd_ros.core.robot.pose_error import Perturbation
from primlafd_ros.sim.simulator import Simulator

import mujoco


@pytest.fixture(scope="module")
def sim():
    return Simulator(perturbation=Perturbation(0.0, 0.0))


def _run(sim, target_offset, seconds, stiffness=K_MAX, external_force=None):
    """Hold the start pose, then track ``start + target_offset``; the TCP path (base frame)."""
    sim.reset("round", 0)
    w = sim.world
    arm = MujocoArmModel(w.model)
    ctl = make_controller(w.torque_limit)
    state = sim.step(None)
    a = arm.state(state.q, state.qd)
    start = a.position.copy()
    target = Target(start + np.asarray(target_offset), a.rotation.copy())
    peg = mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_BODY, "peg")
    path = []
    for k in range(int(seconds / sim.dt)):
        a = arm.state(state.q, state.qd)
        ctl.set_target(target, stiffness, state.time)
        if external_force is not None:
            # a force at the TCP: at the body's centre of mass plus the moment of the offset
            f = np.asarray(external_force, dtype=float)
            com = w.data.xipos[peg]
            w.data.xfrc_applied[peg] = np.concatenate([f, np.cross(a.position - com, f)])
        state = sim.step(ctl.command(a, state.time))
        path.append(a.position.copy())
    w.data.xfrc_applied[:] = 0.0
    return start, np.array(path)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_free_space_step_has_under_5_percent_overshoot(sim, axis):
    step = np.zeros(3)
    step[axis] = 0.02
    start, path = _run(sim, step, 2.5)
    x = (path[:, axis] - start[axis]) / step[axis]
    assert x[-1] == pytest.approx(1.0, abs=0.03), "it must reach the target"
    assert x.max() - 1.0 < 0.05, f"overshoot {100 * (x.max() - 1):.1f} % on axis {axis}"
    others = [i for i in range(3) if i != axis]
    assert np.abs(path[:, others] - start[others]).max() < 0.003, "cross-coupling stays small"


@pytest.mark.parametrize("axis,force", [(0, 6.0), (1, -6.0), (2, 6.0)])
def test_static_deflection_is_force_over_stiffness(sim, axis, force):
    f = np.zeros(3)
    f[axis] = force
    start, path = _run(sim, np.zeros(3), 2.5, external_force=f)
    deflection = path[-200:, axis].mean() - start[axis]
    expected = force / K_MAX[axis]
    assert deflection == pytest.approx(expected, rel=0.10), f"{deflection * 1e3:.2f} mm vs F/K {expected * 1e3:.2f} mm"


def _state(q=None) -> ArmState:
    q = np.zeros(6) if q is None else q
    return ArmState(q=q, qd=np.zeros(6), position=np.array([0.4, 0.0, 0.2]), rotation=np.eye(3),
                    jacobian=np.vstack([np.eye(6)]), gravity=np.ones(6), task_inertia=np.eye(6))


def test_watchdog_holds_the_current_pose_when_targets_stop():
    ctl = SupervisedController(ImpedanceController(K_MAX, [100] * 6), K_MAX, watchdog_timeout=0.5)
    s = _state()
    far = Target(np.array([0.5, 0.0, 0.2]), np.eye(3))
    ctl.set_target(far, K_MAX, now=0.0)
    tau = ctl.command(s, now=0.4)
    assert not ctl.holding and tau[0] > 50, "within the timeout it pulls toward the target"
    tau = ctl.command(s, now=0.6)
    assert ctl.holding, "after the timeout it holds"
    np.testing.assert_allclose(tau, s.gravity, atol=1e-9)   # at the held pose: only gravity compensation
    np.testing.assert_allclose(ctl.hold.position, s.position)
    ctl.set_target(far, K_MAX, now=0.7)
    assert not ctl.holding and ctl.command(s, now=0.7)[0] > 50
    fresh = SupervisedController(ImpedanceController(K_MAX, [100] * 6), K_MAX)
    # no target yet: hold (at the held pose only gravity compensation)
    np.testing.assert_allclose(fresh.command(s, now=0.0), s.gravity, atol=1e-9)


def test_nan_guard_stops_commanding_until_reset():
    ctl = SupervisedController(ImpedanceController(K_MAX, [100] * 6), K_MAX)
    ctl.set_target(Target(np.array([0.4, 0.0, 0.2]), np.eye(3)), K_MAX, now=0.0)
    assert ctl.command(_state(), 0.0) is not None
    bad = _state(np.array([0.0, np.nan, 0, 0, 0, 0]))
    assert ctl.command(bad, 0.001) is None
    assert "non-finite joint state" in ctl.fault
    assert ctl.command(_state(), 0.002) is None, "the fault is latched"
    ctl.reset()
    assert ctl.command(_state(), 0.003) is not None
    ctl.set_target(Target(np.array([np.inf, 0, 0]), np.eye(3)), K_MAX, now=0.004)
    assert ctl.command(_state(), 0.004) is None and "target" in ctl.fault


def test_stiffness_is_clamped_to_k_max():
    law = ImpedanceController(K_MAX, [1e6] * 6)
    s = _state()
    t = Target(np.array([0.41, 0.0, 0.2]), np.eye(3))
    np.testing.assert_allclose(law.update(s, t, K_MAX * 10), law.update(s, t, K_MAX))
    np.testing.assert_allclose(law.update(s, t, -K_MAX), s.gravity)   # negative stiffness -> 0


def test_torque_limits_are_respected():
    """Each joint's torque is the unlimited law's, clipped to its own limit: the limit is reached
    where the law asks for more (a law that returned zeros, or scaled the whole vector, fails)."""
    limits = np.array([5.0, 4.0, 3.0, 2.0, 1.0, 0.5])
    target = Target(np.array([10.0, 0, 0]), np.eye(3))
    free = ImpedanceController(K_MAX, [1e6] * 6).update(_state(), target, K_MAX)
    tau = ImpedanceController(K_MAX, limits).update(_state(), target, K_MAX)
    assert (np.abs(free) > limits).any(), "the target must ask for more than some limit"
    np.testing.assert_allclose(tau, np.clip(free, -limits, limits), rtol=0, atol=1e-12)


def _rotation(v):
    th = float(np.linalg.norm(v))
    k = np.asarray(v) / th
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * kx + (1 - np.cos(th)) * kx @ kx


def test_orientation_error_near_180_degrees_keeps_the_axis_and_its_sign():
    """Within 1e-6 rad of 180 deg the antisymmetric part vanishes; the axis (also with components
    of both signs) comes from the symmetric part, its sign from what is left of the other."""
    from primlafd_ros.core.control.impedance import orientation_error
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        for gap in (9e-7, 3e-7, 1e-7):
            angle = np.pi - gap
            assert np.allclose(orientation_error(_rotation(angle * n), np.eye(3)), angle * n, atol=1e-6), (n, gap)
        at_pi = orientation_error(_rotation(np.pi * n), np.eye(3))     # +n and -n are the same rotation
        assert min(np.abs(at_pi - np.pi * n).max(), np.abs(at_pi + np.pi * n).max()) < 1e-6, n


def test_compiled_law_is_built_and_used_where_a_compiler_exists():
    import shutil
    from primlafd_ros.control import compiled_law
    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler here: the numpy law serves")
    assert compiled_law._impedance is not None, "primlafd_ros.control._impedance not built: run ./bootstrap.sh"
    assert isinstance(make_controller(np.ones(6)).law, compiled_law.CompiledImpedanceController)


def test_compiled_law_gives_the_numpy_laws_torques(sim, monkeypatch):
    """Random states, targets (also within 1e-7 rad and near 180 deg of the state's orientation)
    and stiffnesses beyond k_max, plus the arm's own states along a tracked step: the same torques."""
    from primlafd_ros.control import compiled_law
    if compiled_law._impedance is None:
        pytest.skip("the compiled law is not built here")
    limit = np.array([60.0, 60.0, 40.0, 12.0, 12.0, 8.0])
    numpy_law = ImpedanceController(K_MAX, limit)
    c_law = compiled_law.CompiledImpedanceController(K_MAX, limit)
    rng = np.random.default_rng(7)
    worst = 0.0
    for i in range(500):
        a = rng.normal(size=(6, 6))
        rot = _rotation(rng.normal(size=3))
        s = ArmState(q=rng.normal(size=6), qd=rng.normal(size=6), position=0.1 * rng.normal(size=3), rotation=rot,
                     jacobian=rng.normal(size=(6, 6)), gravity=5 * rng.normal(size=6), task_inertia=a @ a.T + np.eye(6))
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        near = [rot @ _rotation(np.array([0.0, 0.0, 1e-9])), rot @ _rotation((np.pi - 1e-8) * axis)]
        t = Target(0.1 * rng.normal(size=3), near[i % 2] if i % 5 == 0 else _rotation(rng.normal(size=3)))
        k = rng.uniform(0.0, 1.5, 6) * K_MAX
        ref, got = numpy_law.update(s, t, k), c_law.update(s, t, k)
        if i % 10 == 5:      # within 1e-8 rad of 180 deg: acos is ill-conditioned there, last-bit
            assert np.allclose(ref, got, rtol=0, atol=1e-5)    # differences in R Rd^T grow ~1e8 times
        else:
            worst = max(worst, float(np.abs(ref - got).max()))
        assert np.all(np.abs(got) <= limit)
    assert worst < 1e-9, worst
    # the arm's own states while tracking a step (what the 1 kHz loop really sees)
    sim.reset("round", 0)
    arm = MujocoArmModel(sim.world.model)
    state = sim.step(None)
    a0 = arm.state(state.q, state.qd)
    target = Target(a0.position + [0.01, -0.01, 0.02], a0.rotation @ _rotation(np.array([0.05, 0.0, 0.1])))
    for _ in range(300):
        a = arm.state(state.q, state.qd)
        ref, got = numpy_law.update(a, target, K_MAX), c_law.update(a, target, K_MAX)
        assert np.allclose(ref, got, rtol=1e-12, atol=1e-12)
        state = sim.step(got)


def test_compiled_law_refuses_bad_buffers_by_name():
    from primlafd_ros.control import compiled_law
    if compiled_law._impedance is None:
        pytest.skip("the compiled law is not built here")
    ok = [np.zeros(6), np.zeros((6, 6)), np.zeros(6), np.zeros(3), np.eye(3), np.zeros(3), np.eye(3), np.ones(6),
          np.ones(6), np.zeros(6), np.ones(6)]
    compiled_law._impedance.torques(*ok)
    bad = list(ok)
    bad[1] = np.zeros((6, 5))
    with pytest.raises(ValueError, match="jacobian has 30 elements, expected 36"):
        compiled_law._impedance.torques(*bad)
    bad = list(ok)
    bad[7] = np.ones(6, dtype=np.float32)
    with pytest.raises(TypeError, match="k must be float64"):
        compiled_law._impedance.torques(*bad)
    bad = list(ok)
    bad[4] = np.eye(3).T
    with pytest.raises(TypeError, match="rotation must be a C-contiguous"):
        compiled_law._impedance.torques(*bad)
    with pytest.raises(TypeError, match="takes 11 arguments"):
        compiled_law._impedance.torques(*ok[:5])
