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
    """Near 180 deg the antisymmetric part vanishes; the axis (also with components of both signs)
    comes from the symmetric part, its sign from what is left of the other."""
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
    from primlafd_ros.core.control.impedance import NEAR_HALF_TURN
    assert compiled_law._impedance.NEAR_HALF_TURN == NEAR_HALF_TURN, "the C law switches axis where numpy does"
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


# ---------------------------------------------------------------------- eq. 2 from first principles
def _random_rotation(rng):
    from scipy.spatial.transform import Rotation
    return Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()


def _spd(rng, scale):
    a = rng.normal(size=(6, 6))
    return scale * (a @ a.T / 6 + 0.1 * np.eye(6))


def test_gains_are_the_clamped_stiffness_and_critical_damping_in_the_target_frame():
    """K = clip(k, 0, k_max); D_i = 2 zeta sqrt(K_i (R6^T Lambda R6)_ii), for a full (not diagonal)
    Lambda, a rotated target, zeta = 0.7 and inertias below 1 kg; memoised on the identity of its
    three inputs (the same answer object for the same three), recomputed when any one changes."""
    rng = np.random.default_rng(5)
    law = ImpedanceController(K_MAX, [100.0] * 6, damping_ratio=0.7)

    def expected(lam, target, k):
        r6 = np.zeros((6, 6))
        r6[:3, :3] = r6[3:, 3:] = target.rotation
        kk = np.clip(k, 0.0, K_MAX)
        return kk, 2 * 0.7 * np.sqrt(kk * np.diag(r6.T @ lam @ r6))

    lam, target = _spd(rng, 0.3), Target(np.zeros(3), _random_rotation(rng))
    k = np.array([-10.0, 300.0, 5000.0, 12.0, 0.0, 25.0])       # below 0, inside, above k_max
    first = law.gains(lam, target, k)
    for got, want in zip(first, expected(lam, target, k)):
        np.testing.assert_allclose(got, want, rtol=1e-12)
    assert law.gains(lam, target, k)[1] is first[1], "memoised on the same three inputs"
    for change in ("inertia", "target", "stiffness"):
        if change == "inertia":
            lam = _spd(rng, 2.0)
        elif change == "target":
            target = Target(np.zeros(3), _random_rotation(rng))
        else:
            k = np.array([100.0, 50.0, 400.0, 30.0, 5.0, 1.0])
        got = law.gains(lam, target, k)
        assert got[1] is not first[1], change
        for g, w in zip(got, expected(lam, target, k)):
            np.testing.assert_allclose(g, w, rtol=1e-12, err_msg=change)
        first = got


def test_wrench_and_torques_are_eq_2_with_the_orientation_error_as_a_rotation_vector():
    """F = -K (x - x_d) - D xdot along the target frame's axes, in the base frame, with the
    orientation error the rotation vector of R R_d^T (scipy's); tau = J^T F + g, clipped."""
    from scipy.spatial.transform import Rotation
    rng = np.random.default_rng(8)
    law = ImpedanceController(K_MAX, [1e6] * 6)
    for _ in range(20):
        rot, rot_d = _random_rotation(rng), _random_rotation(rng)
        s = ArmState(q=np.zeros(6), qd=rng.normal(size=6), position=rng.normal(0, 0.1, 3), rotation=rot,
                     jacobian=rng.normal(size=(6, 6)), gravity=rng.normal(size=6), task_inertia=_spd(rng, 1.0))
        target = Target(rng.normal(0, 0.1, 3), rot_d)
        k = rng.uniform(0, 1, 6) * K_MAX
        err = np.r_[s.position - target.position, Rotation.from_matrix(rot @ rot_d.T).as_rotvec()]
        r6 = np.zeros((6, 6))
        r6[:3, :3] = r6[3:, 3:] = rot_d
        d = 2 * np.sqrt(k * np.diag(r6.T @ s.task_inertia @ r6))
        f_local = -k * (r6.T @ err) - d * (r6.T @ s.jacobian @ s.qd)
        np.testing.assert_allclose(law.wrench(s, target, k), r6 @ f_local, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(law.update(s, target, k), s.jacobian.T @ (r6 @ f_local) + s.gravity,
                                   rtol=1e-9, atol=1e-9)


def test_orientation_error_is_the_rotation_vector_of_r_times_r_d_transposed():
    """scipy's rotation vector (from the quaternion), at every angle up to 180 deg: the general
    formula once lost 1e-16 / gap^2 of the magnitude to acos's rounding (1e-4 rad at a gap of
    1.5e-6 rad), so the symmetric part's axis takes over at NEAR_HALF_TURN."""
    from scipy.spatial.transform import Rotation
    from primlafd_ros.core.control.impedance import orientation_error
    rng = np.random.default_rng(2)
    for angle in (0.0, 1e-9, 1e-3, 0.5, 1.5, 2.2, 3.0, np.pi - 1.01e-2, np.pi - 0.99e-2, np.pi - 1e-5, np.pi - 1.5e-6):
        for _ in range(10):
            n = rng.normal(size=3)
            rot_d = _random_rotation(rng)
            rot = Rotation.from_rotvec(angle * n / np.linalg.norm(n)).as_matrix() @ rot_d
            want = Rotation.from_matrix(rot @ rot_d.T).as_rotvec()
            np.testing.assert_allclose(orientation_error(rot, rot_d), want, atol=1e-8, err_msg=str(angle))


def test_a_target_is_immutable():
    """The law's gains are memoised on a target's identity: a target changed in place would keep
    the old gains, so targets cannot be changed."""
    import dataclasses
    t = Target(np.zeros(3), np.eye(3))
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.position = np.ones(3)


def test_teach_torques_are_a_spring_to_the_anchor_and_light_damping_plus_gravity():
    from primlafd_ros.core.control.impedance import teach_torques
    rng = np.random.default_rng(4)
    s = ArmState(q=np.zeros(6), qd=rng.normal(size=6), position=np.array([0.40, 0.02, 0.21]), rotation=np.eye(3),
                 jacobian=rng.normal(size=(6, 6)), gravity=rng.normal(size=6), task_inertia=np.eye(6))
    anchor = Target(np.array([0.38, 0.05, 0.20]), _rotation([0.0, 0.0, 0.1]))
    k, d = np.array([30.0, 20.0, 10.0, 2.0, 2.0, 1.0]), np.array([50.0, 40.0, 30.0, 1.0, 1.5, 2.0])
    err = np.r_[s.position - anchor.position, [0.0, 0.0, -0.1]]          # R R_a^T: -0.1 rad about z
    want = s.jacobian.T @ (-k * err - d * (s.jacobian @ s.qd)) + s.gravity
    np.testing.assert_allclose(teach_torques(s, anchor, k, d, np.full(6, 1e6)), want, rtol=1e-9, atol=1e-12)
    limit = np.full(6, 0.5)
    np.testing.assert_allclose(teach_torques(s, anchor, k, d, limit), np.clip(want, -limit, limit), atol=1e-12)


def test_the_documented_defaults_of_the_watchdog_and_teach_damping_are_the_code_s():
    """docs/nodes.md states watchdog_timeout (0.5 s) and teach_damping (50 N s/m x3, 1 N m s/rad
    x3); the controller holds once no target came for longer than the default timeout."""
    import re
    from pathlib import Path
    from primlafd_ros.core.control.impedance import TEACH_DAMPING
    row = next(line for line in (Path(__file__).parents[1] / "docs" / "nodes.md").read_text().splitlines()
               if line.startswith("| `impedance_controller`"))
    watchdog = float(re.search(r"`watchdog_timeout` \(([\d.]+) s\)", row).group(1))
    lin, ang = (float(v) for v in re.search(r"`teach_damping` \(([\d.]+) N s/m ×3, ([\d.]+) N m s/rad ×3\)",
                                            row).groups())
    assert TEACH_DAMPING == (lin,) * 3 + (ang,) * 3
    assert 5.0 / lin == pytest.approx(0.1), "the module's claim: 5 N moves the arm at 0.1 m/s"
    ctl = SupervisedController(ImpedanceController(K_MAX, [100] * 6), K_MAX)
    s = _state()
    ctl.set_target(Target(np.array([0.5, 0.0, 0.2]), np.eye(3)), K_MAX, now=0.0)
    ctl.command(s, now=watchdog)
    assert not ctl.holding, "at the timeout itself it still tracks (longer than the timeout: holds)"
    ctl.command(s, now=watchdog + 1e-3)
    assert ctl.holding
