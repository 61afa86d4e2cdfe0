"""The insertion that does not give up (issue 33, core/skills/recovery.py): the stall on synthetic
observations, the recovery's exits and the resumed search, bad values refused by name, the paper's
primitives untouched, and one pose in real physics where the start stalled and now seats."""
import math
from pathlib import Path

import numpy as np
import pytest

from primlafd_ros.core import params as P
from primlafd_ros.core.learning.demo_prior import retries
from primlafd_ros.core.params import ParameterError, PrimitiveParams
from primlafd_ros.core.skills.plate import PlateEstimate
from primlafd_ros.core.skills.policy import InsertionPolicy
from primlafd_ros.core.skills.primitives import AVOID_RADIUS, Observation, PolicyConfig, TaskObservation
from primlafd_ros.core.skills.recovery import CLEAR_HEIGHT, STALL_PROGRESS, StallDetector, dither
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.robot.sensor_mounting import sensor_mounting
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.resources import read_yaml

LIB = TaskLibrary.load()
EXTENSION_START = {s.name: (s.low + s.high) / 2 for s in P.EXTENSION}
#: each task's Table-1 values read off its 10 demonstrations (what ``primlafd train`` starts from)
START = read_yaml(Path(__file__).resolve().parents[1] / "results" / "start_coverage_1.75.yaml", "start", ValueError)


def start(task: str, **changes) -> PrimitiveParams:
    """The task's demonstration start as the default preset reads it (Table 1 from the demonstrations,
    the extension at the middle of its ranges, no retries in place: the person never retried)."""
    return PrimitiveParams({**START[task], **EXTENSION_START, "recovery_attempts": 0.0, **changes})


def tobs(t, z, xy=(0.0, 0.0), force=(0.0, 0.0, 5.0)):
    return TaskObservation(t=t, position=np.array([xy[0], xy[1], z]), rotation=np.eye(3),
                           force=np.array(force, dtype=float), torque=np.zeros(3))


# ---------------------------------------------------------------------- the stall, synthetic
def test_a_stall_is_no_depth_gained_for_stall_time_under_the_full_press():
    det = StallDetector(1.0)
    # under the full press, 0.1 mm per tick (1 mm/s): never a stall
    assert not any(det.update(0.1 * k, 0.0001 * k, True, False) for k in range(40))
    det = StallDetector(1.0)
    stalled = [det.update(0.1 * k, 0.002 + 0.00001 * k, True, False) for k in range(30)]   # 0.1 mm/s
    assert stalled.index(True) == 10                     # the first tick with a whole second behind it
    det = StallDetector(1.0)                             # a connector's creep (0.3 mm/s) goes on
    assert not any(det.update(0.1 * k, 0.002 + 0.00003 * k, True, False) for k in range(30))
    # the same stillness before the press is complete, or at the task's depth, is no stall
    det = StallDetector(1.0)
    assert not any(det.update(0.1 * k, 0.002, False, False) for k in range(30))
    det = StallDetector(1.0)
    assert not any(det.update(0.1 * k, 0.020, True, True) for k in range(30))
    # a slow start that then gains STALL_PROGRESS inside the window goes on
    det = StallDetector(1.0)
    depths = [0.002] * 8 + [0.002 + STALL_PROGRESS * 1.2] * 4
    assert not any(det.update(0.1 * k, d, True, False) for k, d in enumerate(depths))


def test_the_retries_dither_the_yaw_to_both_sides_and_are_bounded():
    psi = math.radians(2.0)
    assert [round(math.degrees(dither(k, psi)), 6) for k in (1, 2, 3, 4)] == [2.0, -2.0, 4.0, -4.0]
    assert abs(dither(99, psi)) == pytest.approx(math.radians(12.0))


def _policy_in_insertion(params, task="triangle"):
    """A policy driven to its insertion at the plate (z = 0) on synthetic observations."""
    pol = InsertionPolicy(params, LIB[task], sensor=sensor_mounting(LIB[task]))
    o = tobs(0.0, 0.0)
    pol.t_start = 0.0
    pol._enter("alignment", o)
    pol._enter("contact", o)
    pol._enter("search", o)
    pol.plate = pol.primitives["search"].plate = PlateEstimate(np.zeros(3))
    pol._close("hole_found", 1.0)
    pol._enter("insertion", tobs(1.0, -0.001))
    return pol


def _step(pol, t, z, xy=(0.0, 0.0), force=(0.0, 0.0, 5.0)):
    """One policy tick at task-frame (xy, z) with ``force`` (task frame; the nominal hole is identity-yawed)."""
    hole, s = pol.hole, pol.sensor
    pos = hole[:3, :3] @ np.array([xy[0], xy[1], z]) + hole[:3, 3]
    f_tcp = np.array(force, dtype=float)                 # the TCP turned as the task frame
    wrench = np.concatenate([s.rotation.T @ f_tcp, -s.rotation.T @ np.cross(s.origin, f_tcp)])   # no tip torque
    return pol.step(Observation(pos, hole[:3, :3].copy(), wrench), t)


def test_a_stalled_insertion_backs_off_then_the_search_goes_on_away_from_the_stall():
    params = start("triangle", recovery_attempts=0.0, stall_time=1.0)
    pol = _policy_in_insertion(params)
    t, z = 1.0, -0.001
    while pol.active == "insertion" and t < 8.0:      # the peg stays 1 mm in whatever the press
        t += 0.1
        _step(pol, t, z)
    arrive = 1.0 + params.insertion_depth / pol.config.speed("insertion")
    assert pol.records[-2].reason == "stalled" and pol.active == "recovery"
    assert arrive + 1.0 - 0.15 <= pol.records[-2].t_exit <= arrive + 1.0 + 0.25, (pol.records[-2].t_exit, arrive)
    rec = pol.primitives["recovery"]
    assert rec.giving_up and rec.goal[2] == pytest.approx(CLEAR_HEIGHT)     # lifted clear of the plate
    while pol.active == "recovery":
        t += 0.1
        z = min(CLEAR_HEIGHT, z + 0.002)                 # the peg follows the back-off
        _step(pol, t, z, force=(0, 0, 0))
    assert [r.reason for r in pol.records[-3:-1]] == ["stalled", "search_again"] and pol.active == "search"
    search = pol.primitives["search"]
    assert len(search.avoid) == 1
    # resumed, not entered anew: the sweep is still centred where the peg first touched the plate
    # (z 0), not where the recovery left it (lifted clear)
    np.testing.assert_allclose(search.p0, [0.0, 0.0, 0.0], atol=1e-12)
    # back at the stall: a drop there neither engages nor ends the search; one 2 * AVOID_RADIUS away does
    for k in range(5):
        t += 0.1
        _step(pol, t, -0.004)
    assert pol.active == "search"
    t += 0.1
    _step(pol, t, -0.004, xy=(2 * AVOID_RADIUS, 0.0))
    t += 0.1
    _step(pol, t, -0.004, xy=(2 * AVOID_RADIUS, 0.0))
    assert pol.active in ("engaged", "insertion")


def test_a_retry_in_place_lifts_moves_along_the_wall_force_turns_and_inserts_again():
    params = start("triangle", recovery_attempts=1.0, stall_time=1.0)
    pol = _policy_in_insertion(params)
    t = 1.0
    while pol.active == "insertion":
        t += 0.1
        _step(pol, t, -0.001, force=(2.0, 0.0, 5.0))     # a wall pushing the peg along +x
    rec = pol.primitives["recovery"]
    assert not rec.giving_up
    assert rec.goal[0] > 0.0004 and rec.goal[2] == pytest.approx(-0.001 + params.recovery_lift)
    assert rec.yaw - rec.base_yaw == pytest.approx(params.recovery_yaw)
    z = -0.001
    while pol.active == "recovery":
        t += 0.1
        z += 0.002
        _step(pol, t, z, force=(0, 0, 0))
    assert pol.records[-2].reason == "retry" and pol.active == "insertion"
    assert pol.primitives["insertion"].yaw == pytest.approx(rec.yaw)


def test_bad_values_of_the_recovery_parameters_are_refused_naming_them():
    base = start("triangle")
    for name, value, needle in [("recovery_attempts", 5, "recovery_attempts = 5 1 is outside its declared range"),
                                ("stall_time", -1.0, "stall_time = -1 s is outside its declared range [0, 2] s"),
                                ("recovery_lift", float("nan"), "recovery_lift must be finite"),
                                ("recovery_yaw", "wide", "recovery_yaw must be a number")]:
        with pytest.raises(ParameterError) as exc:
            base.replace(**{name: value})
        assert needle in str(exc.value)


def test_the_paper_preset_and_stall_time_zero_never_recover():
    expert = PrimitiveParams.load(config_path("expert_params.yaml"), key="triangle")
    assert expert.stall_time == 0.0 and "recovery" not in InsertionPolicy(
        expert, LIB["triangle"], sensor=sensor_mounting(LIB["triangle"])).primitives
    pol = _policy_in_insertion(start("triangle", stall_time=0.0))
    for k in range(100):
        _step(pol, 1.1 + 0.1 * k, -0.001)
    assert pol.active == "insertion" or pol.termination == "time_limit"
    assert all(r.name != "recovery" for r in pol.records)
    # the 25-parameter vector of a set written before the recovery existed still loads (recovery off)
    old = PrimitiveParams.from_vector(start("triangle").vector()[:P.GUIDED_ONLY_LEN])
    assert old.stall_time == 0.0 and old.search_dwell_time == 2.0


def test_the_demonstrations_count_the_persons_retries():
    assert retries(np.array([0.0, -0.002, -0.003, -0.003, -0.004])) == 0
    assert retries(np.array([0.0, -0.003, -0.0015, -0.004, -0.002, -0.005])) == 2
    assert retries(np.array([0.0, -0.003, -0.0025, -0.004])) == 0       # 0.5 mm back: not a retry


# ---------------------------------------------------------------------- real physics
@pytest.mark.slow
def test_in_real_physics_a_stalled_start_recovers_and_seats():
    """Triangle, development pose 6034 (hole 2.3, 3.1 mm / 3.7 deg off): the start found a catch at
    4.4 s and pressed there to the time limit; with the recovery it gives up the catch, the search
    goes on and seats."""
    from primlafd_ros.sim.episode import EpisodeRunner
    runner = EpisodeRunner()
    before = runner.run("triangle", start("triangle", stall_time=0.0), 6034, record=False)
    after = runner.run("triangle", start("triangle"), 6034, record=False)
    print("before", before.termination, before.final_tip_in_hole, "after", after.termination, after.duration_s,
          [(p["name"], p["reason"]) for p in after.primitives])
    assert not before.success and before.termination == "time_limit"
    assert after.success and any(p["reason"] == "stalled" for p in after.primitives)
    assert any(p["reason"] == "search_again" for p in after.primitives)


@pytest.mark.slow
def test_in_real_physics_the_sweep_reaches_a_far_corner_of_the_pose_error_and_seats():
    """The search's coverage (issue 33): rj45 at hand-check pose 14210, the hole 4.63 / 4.64 mm and
    4.0 deg off in x / y / yaw (a corner of the +-5 mm square, 6.5 mm out): the start's sweep
    (amplitude read off the demonstrations, 1.75 x their spread) reaches it and the plug seats.
    The issue expected a corner the sweep never reaches; measured, the sweep spans beyond +-5 mm
    corners included, and rj45's misses are the yaw (BENCHMARKS "The skill")."""
    from primlafd_ros.sim.episode import EpisodeRunner
    runner = EpisodeRunner()
    r = runner.run("rj45", start("rj45"), 14210, record=True)
    x, y = runner.sim.hole_perturbation()[:2]
    assert abs(x) > 0.0045 and abs(y) > 0.0045, (x, y)
    search = np.array([p for p, name in zip(r.trajectory.position, r.trajectory.primitive) if name == "search"])
    assert len(search), "the search ran"
    print("rj45 14210", r.termination, round(r.duration_s, 1), "hole off", round(x * 1e3, 2), round(y * 1e3, 2), "mm")
    assert r.success and r.termination == "seated", r.summary()
    # the trajectory is in the true hole's frame: the search began > 6 mm from its axis and swept onto it
    assert np.hypot(*search[0, :2]) > 0.006 and np.hypot(*search[-1, :2]) < 0.001, (search[0], search[-1])


def test_a_stall_after_a_straight_entry_gives_up_into_a_search_that_begins_there():
    """Found on fresh poses: a peg that entered without touching the plate (``entered``: no search
    yet), stalled and gave up: the search is entered where the tip is, not resumed (there is no
    sweep to go on with)."""
    params = start("triangle", recovery_attempts=0.0, stall_time=1.0)
    pol = InsertionPolicy(params, LIB["triangle"], sensor=sensor_mounting(LIB["triangle"]))
    pol.t_start = 0.0
    pol._enter("alignment", tobs(0.0, 0.01))
    pol._enter("contact", tobs(0.5, 0.005))
    pol._close("entered", 1.0)
    pol._enter("insertion", tobs(1.0, -0.008))
    t, z = 1.0, -0.008
    while pol.active == "insertion" and t < 8.0:      # it stops 8 mm in, whatever the press
        t += 0.1
        _step(pol, t, z)
    assert pol.records[-2].reason == "stalled" and pol.active == "recovery"
    while pol.active == "recovery" and t < 12.0:
        t += 0.1
        z += 0.002                                   # the peg follows the back-off
        _step(pol, t, z, force=(0, 0, 0))
    assert [r.name for r in pol.records] == ["alignment", "contact", "insertion", "recovery", "search"]
    assert pol.active == "search" and pol.primitives["search"].t0 == pytest.approx(t)


def test_a_still_peg_within_the_tolerance_of_the_seat_is_not_a_stall():
    """Still, and pressing, but within ``success_tolerance`` of the seat depth (outside the seat
    call's window, so not called seated): not a stall, the insertion goes on; the same peg 3 mm
    short of the seat stalls after stall_time."""
    from primlafd_ros.core.skills.primitives import seat_window
    task = LIB["triangle"]
    params = start("triangle", recovery_attempts=0.0, stall_time=1.0)
    short = (seat_window(task) + task.success_tolerance) / 2           # inside the tolerance, outside the window
    for gap, stalls in ((short, False), (0.003, True)):
        pol = _policy_in_insertion(params)
        t, z = 1.0, -(task.depth - gap)
        while t < 1.0 + params.insertion_depth / pol.config.speed("insertion") + 3.0 and pol.active == "insertion":
            t += 0.1
            _step(pol, t, z)
        assert (pol.records[-1].reason == "stalled" or pol.records[-2].reason == "stalled") == stalls, \
            (gap, [(r.name, r.reason) for r in pol.records])
        assert stalls or pol.active == "insertion"


def test_the_search_feels_the_centre_of_pressure_relative_to_the_tip():
    """Each search tick the policy hands the guided search where the plate bears the face, as an
    offset from the tip (task frame), from the reading's torque about the tip."""
    from primlafd_ros.core.skills.plate import center_of_pressure
    pol = InsertionPolicy(start("triangle"), LIB["triangle"], sensor=sensor_mounting(LIB["triangle"]))
    o = tobs(0.0, 0.0)
    pol.t_start = 0.0
    for name in ("alignment", "contact", "search"):
        pol._enter(name, o)
    hole, s = pol.hole, pol.sensor
    pos = hole[:3, :3] @ np.array([0.001, -0.002, 0.0]) + hole[:3, 3]
    f = np.array([0.0, 0.0, 5.0])
    tau = np.cross([0.003, 0.001, 0.0], f)                         # the plate bearing 3 mm, 1 mm off the tip
    wrench = np.concatenate([s.rotation.T @ f, s.rotation.T @ (tau - np.cross(s.origin, f))])
    obs = Observation(pos, hole[:3, :3].copy(), wrench)
    t_obs = pol.to_task(obs, 0.1)
    cop = center_of_pressure(t_obs.position, t_obs.rotation, t_obs.force, t_obs.torque, pol._face)
    assert cop is not None
    pol.step(obs, 0.1)
    np.testing.assert_allclose(pol.primitives["search"].cop, cop - t_obs.position, atol=1e-12)
    np.testing.assert_allclose(pol.primitives["search"].cop[:2], [0.003, 0.001], atol=1e-9)   # where it was put


def test_the_edge_that_touched_first_leads_the_guided_search():
    """Entering the search, the centre of pressure of the first touch (from the tip, tip frame)
    names the leading edge: the lead is that offset's direction."""
    pol = InsertionPolicy(start("triangle"), LIB["triangle"], sensor=sensor_mounting(LIB["triangle"]))
    hole, s = pol.hole, pol.sensor
    pos = hole[:3, :3] @ np.array([0.004, 0.002, 0.0]) + hole[:3, 3]      # the tip away from the origin
    f = np.array([0.0, 0.0, 5.0])
    tau = np.cross([-0.002, 0.003, 0.0], f)
    obs = Observation(pos, hole[:3, :3].copy(), np.concatenate([s.rotation.T @ f, s.rotation.T @ (tau - np.cross(s.origin, f))]))
    t_obs = pol.to_task(obs, 0.5)
    pol.t_start = 0.0
    for name in ("alignment", "contact", "search"):
        pol._enter(name, t_obs)
    np.testing.assert_allclose(pol.primitives["search"].lead, np.array([-0.002, 0.003]) / np.hypot(0.002, 0.003),
                               atol=1e-9)


def test_a_time_limit_inside_the_search_closes_the_search_s_record():
    pol = InsertionPolicy(start("triangle"), LIB["triangle"], PolicyConfig(time_limit=3.0),
                          sensor=sensor_mounting(LIB["triangle"]))
    o = tobs(0.0, 0.0)
    pol.t_start = 0.0
    for name in ("alignment", "contact"):
        pol._enter(name, o)
        pol._close("aligned" if name == "alignment" else "contact", 0.0)
    pol._enter("search", o)
    pol.plate = pol.primitives["search"].plate = PlateEstimate(np.zeros(3))
    t = 0.0
    while not pol.done:
        t += 0.1
        _step(pol, t, 0.0)                                   # on the plate, never in
    assert [(r.name, r.reason) for r in pol.records] == [("alignment", "aligned"), ("contact", "contact"),
                                                         ("search", "time_limit")]
    assert pol.records[-1].t_exit == pytest.approx(3.0)


def test_a_back_off_hands_back_only_once_risen_or_after_its_timeout():
    """Retry 1: lift by recovery_lift; until the tip is within a fifth of max(lift, CLEAR_HEIGHT) of it, it
    goes on (also after 1 s), done once risen, and at BACKOFF_TIMEOUT whatever the tip did."""
    from primlafd_ros.core.skills.recovery import BACKOFF_TIMEOUT, Recovery
    params = start("triangle", recovery_attempts=2.0)
    rec = Recovery(params, PolicyConfig())
    rec.enter(tobs(1.0, -0.002))
    lift = rec.goal[2] - (-0.002)
    assert lift == pytest.approx(params.recovery_lift) and not rec.giving_up
    assert rec.exit(tobs(1.0, -0.002)) is None and rec.exit(tobs(2.0, -0.002)) is None
    assert rec.exit(tobs(2.0, rec.goal[2] - 0.1 * lift)) == "retry"
    assert rec.exit(tobs(1.0 + BACKOFF_TIMEOUT + 0.01, -0.002)) == "retry"
