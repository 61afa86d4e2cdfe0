"""Table-1 parameters and the primitive state machine's exit conditions, on synthetic observations."""
from __future__ import annotations

import math

import numpy as np
import pytest

from primlafd_ros.core import params as P
from primlafd_ros.core.params import ParameterError, PrimitiveParams
from primlafd_ros.core.skills.error_bound import ErrorBound
from primlafd_ros.core.skills.plate import PlateEstimate
from primlafd_ros.core.skills.policy import InsertionPolicy
from primlafd_ros.core.skills.primitives import (CompliantInsertion, FreeSpaceAlignment, LissajousSearch, MoveUntilContact,
                                          Observation, PolicyConfig, TaskObservation, rot_z)
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.robot.sensor_mounting import sensor_mounting

LIB = TaskLibrary.load()
EXPERT = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")


def test_table_1_has_21_parameters_with_the_papers_ranges():
    assert len(P.TABLE_1_NAMES) == 21 and P.NAMES[:21] == P.TABLE_1_NAMES
    assert P.NAMES[21:] == P.EXTENSION_NAMES == ("search_lead_depth", "search_dip_depth", "search_dwell_time",
                                                 "alignment_gain", "recovery_attempts", "stall_time",
                                                 "recovery_lift", "recovery_yaw", "contact_speed",
                                                 "insertion_speed")
    assert P.SPECS["contact_displacement"].high == 0.1 and P.SPECS["contact_force_threshold"].low == 1
    assert P.SPECS["search_frequency"].high == pytest.approx(2 / 10)
    assert P.SPECS["yaw_frequency"].high == pytest.approx(20 / 10)
    assert P.SPECS["insertion_depth"].high == 0.05
    assert [P.SPECS[f"search_stiffness_{a}"].high for a in P.AXES] == [600] * 3 + [40] * 3
    assert [P.SPECS[f"insertion_stiffness_{a}"].high for a in P.AXES] == [600] * 3 + [40] * 3


def test_vector_and_yaml_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    v = P.LOW + rng.random(len(P.NAMES)) * (P.HIGH - P.LOW)
    p = PrimitiveParams.from_vector(v)
    np.testing.assert_array_equal(p.vector(), v)
    p.save(tmp_path / "p.yaml")
    assert PrimitiveParams.load(tmp_path / "p.yaml") == p
    assert p.search_amplitude_x == v[2] and p["insertion_depth"] == v[14]


@pytest.mark.parametrize("name,value,needle", [
    ("search_amplitude_x", 0.05, "search_amplitude_x = 0.05 m is outside its Table-1 range [0, 0.02] m"),
    ("contact_force_threshold", 0.5, "contact_force_threshold = 0.5 N is outside"),
    ("insertion_stiffness_roll", float("nan"), "insertion_stiffness_roll must be finite"),
    ("search_depth", "deep", "search_depth must be a number"),
])
def test_bad_values_name_the_parameter(name, value, needle):
    with pytest.raises(ParameterError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        EXPERT.replace(**{name: value})


def test_missing_and_unknown_keys(tmp_path):
    d = EXPERT.as_dict()
    del d["yaw_frequency"]
    (tmp_path / "m.yaml").write_text("\n".join(f"{k}: {v}" for k, v in d.items()))
    with pytest.raises(ParameterError, match="missing parameter.*yaw_frequency"):
        PrimitiveParams.load(tmp_path / "m.yaml")
    with pytest.raises(ParameterError, match="unknown parameter.*search_amplitude_z"):
        PrimitiveParams({**EXPERT.as_dict(), "search_amplitude_z": 0.0})
    with pytest.raises(ParameterError, match="cannot read"):
        PrimitiveParams.load(tmp_path / "absent.yaml")


def tobs(t, z=0.0, fz=0.0, xy=(0.0, 0.0), yaw=0.0):
    return TaskObservation(t=t, position=np.array([xy[0], xy[1], z]), rotation=rot_z(yaw),
                           force=np.array([0.0, 0.0, fz]))


def test_alignment_exits_at_the_target():
    prim = FreeSpaceAlignment(PolicyConfig(paper_exits=True))
    prim.enter(tobs(0.0, z=0.08, xy=(-0.04, 0.03), yaw=0.2))
    assert prim.exit(tobs(0.1, z=0.05, xy=(-0.02, 0.01), yaw=0.1)) is None
    p, r, k = prim.target(tobs(100.0))
    np.testing.assert_allclose(p, [0, 0, 0.010])                 # the paper's 10 mm
    assert prim.exit(tobs(1.0, z=0.0101)) == "aligned"
    prim = FreeSpaceAlignment(PolicyConfig(), radius=0.015)
    prim.enter(tobs(0.0, z=0.08))
    assert prim.exit(tobs(6.0, z=0.03)) == "alignment_timeout"


@pytest.mark.parametrize("mm,deg,radius", [(5.0, 6.0, 0.015), (0.5, 0.6, 0.015), (0.0, 0.0, 0.0067), (2.0, 1.0, 0.02)])
def test_the_default_approaches_two_mm_above_the_highest_plate_the_bound_allows(mm, deg, radius):
    e, th = mm / 1e3, math.radians(deg)
    # the origin up to e high and sqrt(2) e off the axis, the plate's normal tilted by roll and
    # pitch together: height e + tan(th) sqrt(2) (sqrt(2) e + radius) at the face's far rim
    want = e + math.tan(th) * math.sqrt(2) * (math.sqrt(2) * e + radius) + 0.002
    prim = FreeSpaceAlignment(PolicyConfig(pose_error=ErrorBound(e, th)), radius=radius)
    prim.enter(tobs(0.0, z=0.08))
    p, _, _ = prim.target(tobs(100.0))
    assert p[2] == pytest.approx(want, abs=1e-12)


def test_move_until_contact_exits_on_force_above_eta():
    prim = MoveUntilContact(EXPERT, PolicyConfig())
    prim.enter(tobs(0.0, z=0.01))
    assert prim.exit(tobs(0.1, z=0.009, fz=EXPERT.contact_force_threshold - 0.1)) is None
    assert prim.exit(tobs(0.2, z=0.008, fz=EXPERT.contact_force_threshold + 0.1)) == "contact"
    p, _, k = prim.target(tobs(0.5))
    assert p[2] == pytest.approx(0.01 - 0.5 * PolicyConfig().speed("contact"))
    np.testing.assert_array_equal(k, PolicyConfig().k_max)
    travel = EXPERT.contact_displacement / PolicyConfig().speed("contact")
    assert prim.exit(tobs(travel + PolicyConfig().contact_settle + 0.1, z=0.0)) == "no_contact"


def test_eq_5_and_7_run_at_the_learned_speed_and_0_is_the_presets():
    """The speeds of :data:`.params.SPEEDS`: a learned one (> 0) is the interpolation's; 0 is the
    preset's (0.04 / 0.02 m/s in the default, 0.02 / 0.02 in the paper's, where nothing learned counts);
    a speed set on the cell's PolicyConfig wins over both; each range's middle is the default's speed."""
    task = LIB["round"]
    for params, config, contact, insertion in (
            (EXPERT, PolicyConfig(), 0.04, 0.02),
            (EXPERT.replace(contact_speed=0.07, insertion_speed=0.035), PolicyConfig(), 0.07, 0.035),
            (EXPERT.replace(contact_speed=0.07, insertion_speed=0.035), PolicyConfig(paper_exits=True), 0.02, 0.02),
            (EXPERT.replace(contact_speed=0.07), PolicyConfig(contact_speed=0.03), 0.03, 0.02)):
        move, push = MoveUntilContact(params, config), CompliantInsertion(params, task, config)
        move.enter(tobs(0.0, z=0.01))
        push.enter(tobs(0.0, z=0.0))
        assert move.target(tobs(0.1))[0][2] == pytest.approx(0.01 - 0.1 * contact)
        assert push.target(tobs(0.1))[0][2] == pytest.approx(-0.1 * insertion)
    assert [(P.SPECS[n].low + P.SPECS[n].high) / 2 for n in ("contact_speed", "insertion_speed")] == \
        [pytest.approx(0.04), pytest.approx(0.02)]
    with pytest.raises(ParameterError, match=r"insertion_speed = 0.1 m/s is outside"):
        EXPERT.replace(insertion_speed=0.1)


def test_a_tip_below_every_plate_the_bound_allows_has_entered_the_hole():
    late = EXPERT.contact_displacement / PolicyConfig().speed("contact") + PolicyConfig().contact_settle + 0.1
    e, th = 0.0005, math.radians(0.6)
    floor = -(e + math.tan(th) * math.sqrt(2) * math.sqrt(2) * e) - 0.001   # the lowest plate, 1 mm under
    prim = MoveUntilContact(EXPERT, PolicyConfig(pose_error=ErrorBound(e, th)))
    prim.enter(tobs(0.0, z=0.003))
    assert prim.exit(tobs(0.5, z=floor + 1e-5)) is None                    # could still be above a low plate
    assert prim.exit(tobs(0.6, z=floor - 1e-5)) == "entered"
    # whatever it presses on down there (the seat, a wall): in the hole, not a plate to search
    assert prim.exit(tobs(0.7, z=floor - 0.01, fz=EXPERT.contact_force_threshold + 1)) == "entered"
    paper = MoveUntilContact(EXPERT, PolicyConfig(paper_exits=True))     # eq. 5: force only
    paper.enter(tobs(0.0, z=0.01))
    assert paper.exit(tobs(late, z=-0.03)) is None
    assert paper.exit(tobs(late, z=-0.03, fz=EXPERT.contact_force_threshold + 1)) == "contact"


def test_search_follows_the_lissajous_curve_and_exits_on_z_drop():
    prim = LissajousSearch(EXPERT)
    prim.enter(tobs(1.0, z=0.002))
    t = 1.0 + 1.3
    p, r, k = prim.target(tobs(t, z=0.002))
    w = 2 * math.pi * EXPERT.search_frequency * 1.3
    np.testing.assert_allclose(p, [EXPERT.search_amplitude_x * math.sin(7 * w),
                                   EXPERT.search_amplitude_y * math.sin(6 * w), 0.002 - EXPERT.search_depth])
    assert math.atan2(r[1, 0], r[0, 0]) == pytest.approx(math.radians(6) * math.sin(2 * math.pi * EXPERT.yaw_frequency * 1.3))
    np.testing.assert_array_equal(k, EXPERT.search_stiffness)
    assert prim.exit(tobs(t, z=0.002 - EXPERT.search_exit_depth + 1e-4)) is None
    assert prim.exit(tobs(t, z=0.002 - EXPERT.search_exit_depth - 1e-4)) == "hole_found"


def test_search_cannot_exit_when_zeta_exceeds_gamma():
    """The structure the optimiser must discover: with zeta >= gamma the target never goes deep enough."""
    p = EXPERT.replace(search_depth=0.004, search_exit_depth=0.006)
    prim = LissajousSearch(p)
    prim.enter(tobs(0.0, z=0.0))
    deepest = min(prim.target(tobs(t))[0][2] for t in np.arange(0, 20, 0.1))
    assert -deepest < p.search_exit_depth


def test_insertion_exits_when_seated_and_still():
    task = LIB["round"]
    prim = CompliantInsertion(EXPERT, task, PolicyConfig())
    prim.plate = PlateEstimate(np.array([0.0, 0.0, 0.001]))   # no tilt felt: level through the touch
    prim.enter(tobs(5.0, z=-0.004))
    seat = 0.001 - task.depth
    assert prim.exit(tobs(5.1, z=-0.010)) is None                     # still going down
    assert prim.exit(tobs(5.2, z=seat)) is None                       # arrived, but moving
    assert prim.exit(tobs(5.3, z=seat)) is None                       # still since 5.3
    assert prim.exit(tobs(5.4, z=seat)) is None
    assert prim.exit(tobs(5.5, z=seat)) is None
    assert prim.exit(tobs(5.6, z=seat)) == "seated"                   # still for 0.3 s
    jammed = CompliantInsertion(EXPERT, task, PolicyConfig())
    jammed.plate = PlateEstimate(np.array([0.0, 0.0, 0.001]))
    jammed.enter(tobs(5.0, z=-0.004))
    assert all(jammed.exit(tobs(5.0 + 0.1 * i, z=-0.008)) is None for i in range(1, 30)), "stuck above the seat"


def test_policy_runs_the_sequence_and_records_why_each_primitive_ended():
    task = LIB["round"]
    pol = InsertionPolicy(EXPERT, task, PolicyConfig(time_limit=20.0), sensor=sensor_mounting(task))
    hole = task.nominal_hole_pose.matrix()

    def obs(p_task, f_task_z=0.0):
        # a contact force f along the hole z, as the wrist sensor (flange z toward the peg) reads it
        return Observation(position=hole[:3, :3] @ p_task + hole[:3, 3], rotation=hole[:3, :3],
                           wrench=np.array([0.0, 0.0, -f_task_z, 0, 0, 0]))

    pol.step(obs(np.array([0, 0, 0.01])), 0.0)
    assert pol.active == "contact"       # already at the alignment pose
    pol.step(obs(np.array([0, 0, 0.0]), 5.0), 0.5)
    assert pol.active == "search"
    pol.step(obs(np.array([0, 0, -0.006])), 1.0)
    assert pol.active == "insertion"
    t = 1.0
    for _ in range(10):
        t += 0.1
        pol.step(obs(np.array([0, 0, -task.depth])), t)
    assert pol.done and pol.termination == "seated" and pol.succeeded
    assert [(r.name, r.reason) for r in pol.records] == [
        ("alignment", "aligned"), ("contact", "contact"), ("search", "hole_found"), ("insertion", "seated")]


def test_policy_ends_on_the_time_limit_and_holds_its_last_target():
    task = LIB["round"]
    pol = InsertionPolicy(EXPERT, task, PolicyConfig(time_limit=2.0), sensor=sensor_mounting(task))
    hole = task.nominal_hole_pose.matrix()
    o = Observation(position=hole[:3, 3] + [0.05, 0, 0.1], rotation=np.eye(3), wrench=np.zeros(6))
    assert pol.elapsed(5.0) == 0.0, "not started: no time has passed"
    cmds = [pol.step(o, 0.1 * i) for i in range(25)]
    assert pol.done and pol.termination == "time_limit" and not pol.succeeded
    assert cmds[-1] is cmds[-2]
    # the primitive the limit cut short says so, at the limit (20 ticks of 0.1 s after the start)
    assert pol.records[-1].reason == "time_limit" and pol.records[-1].t_exit == pytest.approx(2.0)
    assert all(r.t_exit is not None for r in pol.records) and pol.elapsed(2.5) == pytest.approx(2.5)


@pytest.mark.parametrize("name", ["round", "rectangle", "triangle"])
def test_the_policy_knows_its_peg_s_inradius_and_radius_from_the_outline(name):
    """The face's inradius about the tip (the largest centred circle inside the outline: for a
    convex outline the least distance from the origin to an edge's line) and its radius (the
    farthest vertex), which decide whether the pose-error bound can leave the face off the hole."""
    task = LIB[name]
    pol = InsertionPolicy(EXPERT, task, PolicyConfig(), sensor=sensor_mounting(task))
    v = np.asarray(task.peg, dtype=float)
    edges = [(v[i], v[(i + 1) % len(v)]) for i in range(len(v))]
    # distance from the origin to each edge's line: |cross(b - a, -a)| / |b - a|
    lines = [abs((b[0] - a[0]) * (-a[1]) - (b[1] - a[1]) * (-a[0])) / np.hypot(*(b - a)) for a, b in edges]
    assert pol._face_inradius == pytest.approx(min(lines), rel=1e-9)
    assert pol._radius == pytest.approx(np.max(np.hypot(v[:, 0], v[:, 1])), rel=1e-12)


@pytest.mark.parametrize("task_name", ["parallelogram", "rj45"])
def test_a_still_tip_is_called_seated_only_where_any_lateral_play_keeps_it_within_the_tolerance(task_name):
    """The ground truth is the tip within ``success_tolerance`` of the seat in 3-D; a peg in the
    hole may stand its clearance off the axis. The default preset calls a depth inside
    sqrt(tol^2 - clearance^2) less 0.2 mm of reading; the paper's the tolerance alone."""
    task = LIB[task_name]
    window = math.sqrt(task.success_tolerance ** 2 - task.clearance ** 2) - 0.0002

    def called(short: float, config: PolicyConfig) -> bool:
        prim = CompliantInsertion(EXPERT, task, config)
        prim.plate = PlateEstimate(np.zeros(3))
        prim.enter(tobs(0.0, z=-0.004))
        z = -(task.depth - short)
        return any(prim.exit(tobs(0.1 * k, z=z)) == "seated" for k in range(1, 10))

    assert called(window - 1e-5, PolicyConfig()) and not called(window + 1e-5, PolicyConfig())
    # 1.8 mm short and 1 mm off the axis (a parallelogram jam, 2.06 mm from the seat): not a seat
    assert not task.is_seated(np.array([0.001, 0.0, -(task.depth - 0.0018)]))
    assert called(task.success_tolerance - 1e-5, PolicyConfig(paper_exits=True))


def test_any_dwell_time_makes_the_search_the_guided_one_and_any_alignment_gain_the_aligning_insertion():
    """The extension's parameters at 0 are the paper's primitives (eq. 6-7); any value above 0,
    however small, switches to the default preset's (:mod:`.guided`)."""
    from primlafd_ros.core.skills.guided import AligningInsertion, GuidedSearch
    task = LIB["round"]
    for dwell, gain in ((0.0, 0.0), (0.05, 0.05), (0.5, 0.5)):
        p = EXPERT.replace(search_dwell_time=dwell, alignment_gain=gain)
        pol = InsertionPolicy(p, task, PolicyConfig(), sensor=sensor_mounting(task))
        assert isinstance(pol.primitives["search"], GuidedSearch) == (dwell > 0), dwell
        assert isinstance(pol.primitives["insertion"], AligningInsertion) == (gain > 0), gain


def test_an_abort_ends_a_running_episode_once_and_closes_its_primitive():
    task = LIB["round"]
    pol = InsertionPolicy(EXPERT, task, PolicyConfig(time_limit=20.0), sensor=sensor_mounting(task))
    hole = task.nominal_hole_pose.matrix()
    o = Observation(position=hole[:3, 3] + [0.0, 0.0, 0.05], rotation=hole[:3, :3], wrench=np.zeros(6))
    pol.step(o, 0.0)
    pol.step(o, 0.1)
    pol.abort("fault: wrench_limit", 0.15)
    assert pol.done and pol.termination == "fault: wrench_limit" and not pol.succeeded
    assert pol.records[-1].reason == "fault: wrench_limit" and pol.records[-1].t_exit == 0.15
    pol.abort("something later", 0.3)                              # already over: nothing changes
    assert pol.termination == "fault: wrench_limit" and pol.records[-1].t_exit == 0.15


def test_an_abort_before_the_first_step_ends_the_episode_with_no_record():
    task = LIB["round"]
    pol = InsertionPolicy(EXPERT, task, PolicyConfig(), sensor=sensor_mounting(task))
    pol.abort("fault: wrench_limit", 0.0)
    assert pol.done and pol.termination == "fault: wrench_limit" and pol.records == []


def test_the_time_limit_counts_from_the_episode_s_first_step_not_from_zero():
    task = LIB["round"]
    pol = InsertionPolicy(EXPERT, task, PolicyConfig(time_limit=2.0), sensor=sensor_mounting(task))
    hole = task.nominal_hole_pose.matrix()
    o = Observation(position=hole[:3, 3] + [0.05, 0, 0.1], rotation=np.eye(3), wrench=np.zeros(6))
    for k in range(20):
        pol.step(o, 100.0 + 0.1 * k)
    assert not pol.done, "1.9 s into an episode that started at 100 s"
    pol.step(o, 102.0)
    assert pol.done and pol.termination == "time_limit" and pol.elapsed(102.0) == pytest.approx(2.0)


# ---------------------------------------------------------------------- the primitives' stated rules
def test_k_max_is_table_1_s_highest_stiffness_and_phi_the_paper_s_6_degrees():
    from primlafd_ros.core.skills.primitives import K_MAX, YAW_AMPLITUDE
    hi = dict(zip(P.NAMES, P.HIGH))
    assert list(K_MAX) == [hi[f"search_stiffness_{a}"] for a in P.AXES] == [hi[f"insertion_stiffness_{a}"] for a in P.AXES]
    assert YAW_AMPLITUDE == math.radians(6.0)
    paper, default = PolicyConfig(paper_exits=True), PolicyConfig(pose_error=ErrorBound(0.001, math.radians(2.0)))
    assert paper.yaw_amplitude == math.radians(6.0) and default.yaw_amplitude == pytest.approx(math.radians(2.0))
    from primlafd_ros.core.skills.plate import MAX_SLOPE
    assert paper.max_slope == MAX_SLOPE and default.max_slope == default.pose_error.max_slope != MAX_SLOPE


def test_near_is_the_xy_distance_to_any_spot():
    from primlafd_ros.core.skills.primitives import AVOID_RADIUS, near
    assert near(np.array([0.010, 0.0, -0.004]), [np.array([0.0, 0.0]), np.array([0.011, 0.0])])
    assert not near(np.array([0.010, 0.0, -0.004]), [np.array([0.0, 0.010])])
    assert near(np.array([0.0, 0.010, 0.5]), [np.array([0.0, 0.010 + 0.9 * AVOID_RADIUS])])
    assert not near(np.array([0.0, 0.0]), [])


def test_a_primitive_must_say_its_target_and_its_exit():
    from primlafd_ros.core.skills.primitives import Primitive

    class NoExit(Primitive):
        def target(self, obs):
            return None

    class NoTarget(Primitive):
        def exit(self, obs):
            return None

    for incomplete in (NoExit, NoTarget):
        with pytest.raises(TypeError, match="abstract"):
            incomplete()


def test_the_alignment_turns_its_yaw_out_in_proportion_to_the_way_covered():
    prim = FreeSpaceAlignment(PolicyConfig(paper_exits=True))
    start_pose = tobs(0.0, z=0.08, xy=(-0.04, 0.03), yaw=0.2)
    prim.enter(start_pose)
    way = float(np.linalg.norm(prim.goal - start_pose.position))
    half = way / 2 / prim.c.speed("alignment")
    p, r, _ = prim.target(tobs(half, z=0.08, xy=(-0.04, 0.03), yaw=0.2))
    assert np.linalg.norm(p - start_pose.position) == pytest.approx(way / 2, rel=1e-9)
    assert math.atan2(r[1, 0], r[0, 0]) == pytest.approx(0.1, rel=1e-9)          # half of the 0.2 rad


def test_no_contact_is_called_after_the_move_s_travel_and_the_settle_time():
    p = EXPERT.replace(contact_displacement=0.01)
    cfg = PolicyConfig(contact_speed=0.02)                                       # 0.5 s of travel
    assert cfg.contact_settle == 1.0
    prim = MoveUntilContact(p, cfg)
    prim.enter(tobs(0.0, z=0.05))
    assert prim.exit(tobs(1.45, z=0.04)) is None and prim.exit(tobs(1.55, z=0.04)) == "no_contact"
    still = MoveUntilContact(p, PolicyConfig(contact_speed=0.0))                 # no travel: the settle time alone
    still.enter(tobs(0.0, z=0.05))
    assert still.exit(tobs(0.95, z=0.05)) is None and still.exit(tobs(1.05, z=0.05)) == "no_contact"


def test_a_fresh_search_has_no_yaw_and_a_narrow_search_of_no_error_keeps_its_amplitudes():
    s = LissajousSearch(EXPERT, PolicyConfig())
    assert s.yaw == 0.0
    a = (s.a_x, s.a_y, s.f1)
    s.narrow(0.0, 0.001)                      # no reach to narrow to: the amplitudes and frequency stay
    assert (s.a_x, s.a_y, s.f1) == a and s.tracking and s.slide_length == 0.001


def test_the_seated_call_reads_the_height_not_a_horizontal_coordinate():
    """Entering already at the seat, 1 cm off in y: called after seated_still_time as at y = 0."""
    task = LIB["round"]
    seat = -task.depth

    def called_at(y):
        prim = CompliantInsertion(EXPERT, task, PolicyConfig())
        prim.plate = PlateEstimate(np.zeros(3))
        prim.enter(tobs(0.0, z=seat, xy=(0.0, y)))
        return next(k for k in range(1, 20) if prim.exit(tobs(0.1 * k, z=seat, xy=(0.0, y))) == "seated")

    assert called_at(0.01) == called_at(0.0) == 4          # still from the first tick (0.1 s), 0.3 s later


def test_tracking_adds_a_share_of_the_tip_s_last_miss_bounded_and_held_when_asked():
    from primlafd_ros.core.skills.primitives import MAX_TRACKING_LAG, TRACKING_GAIN
    s = LissajousSearch(EXPERT, PolicyConfig())
    g1, g2, g3 = np.array([0.010, 0.0, -0.001]), np.array([0.012, 0.001, -0.001]), np.array([0.013, 0.0, -0.001])
    assert s.track(tobs(0.0, xy=(0.0, 0.0)), g1) is g1, "not tracking: the goal as it is"
    s.tracking = True
    np.testing.assert_allclose(s.track(tobs(0.0, xy=(0.0, 0.0)), g1), g1)          # no miss yet
    out = s.track(tobs(0.1, xy=(0.004, 0.002)), g2)                                   # missed g1 by (6, -2) mm
    np.testing.assert_allclose(out[:2], g2[:2] + TRACKING_GAIN * np.array([0.006, -0.002]), atol=1e-15)
    assert out[2] == g2[2]
    held = s.track(tobs(0.2, xy=(0.0, 0.0)), g3, hold=True)                           # held: the same correction
    np.testing.assert_allclose(held[:2] - g3[:2], TRACKING_GAIN * np.array([0.006, -0.002]), atol=1e-15)
    for k in range(30):                                                               # a tip that never moves
        out = s.track(tobs(0.3 + 0.1 * k, xy=(0.0, 0.0)), g3)
    np.testing.assert_allclose(out[:2] - g3[:2], [MAX_TRACKING_LAG, TRACKING_GAIN * -0.002], atol=1e-12)  # x bounded


def test_a_slide_with_no_direction_felt_gives_way_to_the_sweep_after_its_travel_time_and_the_wait():
    """slide_length / SLIDE_SPEED + SLIDE_WAIT: 1 mm at 2 mm/s and 0.5 s, so at 1.0 s."""
    from primlafd_ros.core.skills.primitives import SLIDE_SPEED, SLIDE_WAIT
    assert (SLIDE_SPEED, SLIDE_WAIT) == (0.002, 0.5)
    s = LissajousSearch(EXPERT, PolicyConfig())
    s.narrow(0.002, 0.001)
    s.enter(tobs(0.0))
    for k in range(1, 10):                                    # 0.1 ... 0.9 s: still sliding (in place)
        goal = s.slide_target(tobs(0.1 * k))
        assert goal is not None and np.allclose(goal[:2], 0.0), k
    assert s.slide_target(tobs(0.95)) is not None
    assert s.slide_target(tobs(1.0)) is None and not s.sliding and s.t0 == 1.0


def test_the_seat_window_is_never_negative():
    from types import SimpleNamespace
    from primlafd_ros.core.skills.primitives import DEPTH_READ_MARGIN, seat_window
    loose = SimpleNamespace(success_tolerance=0.001, clearance=0.0012)          # more play than tolerance
    assert seat_window(loose) == 0.0
    tight = SimpleNamespace(success_tolerance=0.002, clearance=0.0)
    assert seat_window(tight) == pytest.approx(0.002 - DEPTH_READ_MARGIN)


def test_an_alignment_that_never_arrives_times_out_after_5_s_from_its_own_start():
    prim = FreeSpaceAlignment(PolicyConfig())
    assert prim.c.alignment_timeout == 5.0
    far = dict(z=0.08, xy=(-0.04, 0.03), yaw=0.2)
    prim.enter(tobs(10.0, **far))                                     # entered at 10 s
    assert prim.exit(tobs(14.9, **far)) is None and prim.exit(tobs(15.1, **far)) == "alignment_timeout"
    p, _, _ = prim.target(tobs(10.0, **far))
    np.testing.assert_allclose(p, [-0.04, 0.03, 0.08], atol=1e-12)   # at its own start: where it was entered
    paper = FreeSpaceAlignment(PolicyConfig(paper_exits=True))
    paper.enter(tobs(0.0, **far))
    assert paper.exit(tobs(60.0, **far)) is None


def test_the_support_direction_is_an_average_of_the_centres_of_pressure_and_points_away_from_it():
    from primlafd_ros.core.skills.primitives import SLIDE_AVERAGING, SLIDE_MIN_OFFSET, SupportDirection
    d = SupportDirection()
    d.add(None)
    assert d.toward_opening is None
    d.add(np.array([0.002, 0.0, 0.0]))
    d.add(np.array([0.0, 0.002, 0.0]))
    want = np.array([0.0014, 0.0006])        # 0.7 of the first and 0.3 (SLIDE_AVERAGING) of the second
    assert SLIDE_AVERAGING == 0.3
    np.testing.assert_allclose(d.mean, want, atol=1e-15)
    np.testing.assert_allclose(d.toward_opening, -want / np.linalg.norm(want), atol=1e-12)
    close = SupportDirection()
    close.add(np.array([SLIDE_MIN_OFFSET * 0.9, 0.0]))
    assert close.toward_opening is None, "too close to the tip to say a direction"


def test_an_observation_and_a_command_are_immutable():
    import dataclasses
    from primlafd_ros.core.skills.primitives import Command
    o = Observation(position=np.zeros(3), rotation=np.eye(3), wrench=np.zeros(6))
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.position = np.ones(3)
    c = Command(position=np.zeros(3), rotation=np.eye(3), stiffness=np.zeros(6))
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.position = np.ones(3)


def test_the_paper_s_speeds_and_an_alignment_over_a_point_face():
    """The paper preset's eq. 4, 5 and 7 speeds (as the paper's FANUC ran them: 0.1, 0.02, 0.02
    m/s), and an alignment made with no radius aims eq. 4's height above a point face."""
    from primlafd_ros.core.skills.primitives import FreeSpaceAlignment
    paper = PolicyConfig(paper_exits=True)
    assert [paper.speed(p) for p in ("alignment", "contact", "insertion")] == [0.10, 0.02, 0.02]
    assert paper.speed("alignment", learned=0.3) == 0.10, "the paper's speeds are not learned"
    default = PolicyConfig()
    np.testing.assert_allclose(FreeSpaceAlignment(default).goal, [0.0, 0.0, default.approach(0.0)])


def test_the_paper_s_search_ignores_a_drop_at_a_stall_and_finds_one_away_from_it():
    from primlafd_ros.core.skills.primitives import AVOID_RADIUS
    s = LissajousSearch(EXPERT, PolicyConfig(paper_exits=True))
    s.enter(tobs(0.0))
    deep = -2 * s.zeta
    assert s.exit(tobs(0.1, z=deep)) == "hole_found"
    s.avoid.append(np.array([0.0, 0.0]))
    assert s.exit(tobs(0.2, z=deep, xy=(0.5 * AVOID_RADIUS, 0.0))) is None          # where it stalled
    assert s.exit(tobs(0.3, z=deep, xy=(2 * AVOID_RADIUS, 0.0))) == "hole_found"


def test_a_narrow_search_entered_late_sweeps_narrow_for_its_own_time_first():
    from primlafd_ros.core.skills.primitives import NARROW_SWEEPS
    s = LissajousSearch(EXPERT, PolicyConfig())
    s.narrow(0.001, 0.0)
    s.enter(tobs(100.0))
    s.target(tobs(100.1))
    assert s.narrowed, "0.1 s into the sweep, not NARROW_SWEEPS periods"
    due = NARROW_SWEEPS / s.f1                                     # the narrow sweep's own periods
    s.target(tobs(100.0 + due + 0.05))
    assert not s.narrowed and s.t0 == pytest.approx(100.0 + due + 0.05)


def test_the_insertion_arrives_only_when_its_target_has_and_says_its_yaw():
    task = LIB["round"]
    prim = CompliantInsertion(EXPERT, task, PolicyConfig())
    prim.enter(tobs(0.0, z=-0.001))
    assert prim.arrived is False
    prim.target(tobs(0.1, z=-0.001))
    assert prim.arrived is False
    prim.target(tobs(0.1 + EXPERT.insertion_depth / prim.speed + 0.1, z=-0.001))
    assert prim.arrived is True
    prim.yaw = 0.03
    assert prim.current_yaw == 0.03


def test_a_peg_still_descending_at_the_seat_is_not_called_seated():
    """2.5 mm/s down (0.25 mm a tick, above seated_still_speed's 2 mm/s) for 0.6 s, all inside the
    seat window (1.53 mm for round): no seat while it moves; stopped, it is called 0.3 s later."""
    task = LIB["round"]
    prim = CompliantInsertion(EXPERT, task, PolicyConfig())
    prim.plate = PlateEstimate(np.zeros(3))
    z0 = -task.depth + 0.0007
    prim.enter(tobs(0.0, z=z0))
    calls = [prim.exit(tobs(0.1 * k, z=z0 - 0.00025 * k)) for k in range(1, 7)]
    assert calls == [None] * 6
    z = z0 - 0.00025 * 6
    assert [prim.exit(tobs(0.6 + 0.1 * k, z=z)) for k in range(1, 5)] == [None, None, None, "seated"]


def test_a_centre_of_pressure_up_to_a_millimetre_outside_the_end_face_still_counts():
    from shapely.geometry import Point
    task = LIB["rectangle"]
    pol = InsertionPolicy(EXPERT, task, PolicyConfig(), sensor=sensor_mounting(task))
    edge_x = max(x for x, _ in task.peg)                     # the outline's +x edge (a rectangle)
    assert pol._face.contains(Point(edge_x + 0.0009, 0.0)) and not pol._face.contains(Point(edge_x + 0.0011, 0.0))


def test_a_narrowed_search_keeps_the_starts_sweep_speed_up_to_the_frequency_cap():
    """Narrowed to half its amplitude, eq. 6's sweep keeps A f (twice the frequency) unless that
    passes MAX_SWEEP_FREQUENCY (a n1/T no faster than a tenth of 10 Hz), where it stops."""
    from primlafd_ros.core.skills.primitives import MAX_SWEEP_FREQUENCY
    s = LissajousSearch(EXPERT, PolicyConfig())
    widest, f = max(s.a_x, s.a_y), s.f1
    s.narrow(widest / 2, 0.0)
    assert max(s.a_x, s.a_y) == pytest.approx(widest / 2)
    assert s.f1 == pytest.approx(min(2 * f, max(f, MAX_SWEEP_FREQUENCY)))
    slow = LissajousSearch(EXPERT.replace(search_frequency=0.01), PolicyConfig())   # far under the cap
    slow.narrow(max(slow.a_x, slow.a_y) / 4, 0.0)
    assert slow.f1 == pytest.approx(4 * 0.01)


def test_a_slide_that_feels_its_direction_ends_when_it_has_gone_its_length():
    """1 mm at 2 mm/s toward the opening (the centre of pressure 3 mm off the tip): done at 0.5 s,
    long before the 1.0 s a slide with no direction waits."""
    s = LissajousSearch(EXPERT, PolicyConfig())
    s.narrow(0.002, 0.001)
    s.enter(tobs(0.0))
    s.cop = np.array([0.003, 0.0])
    ends = None
    for k in range(1, 10):
        goal = s.slide_target(tobs(0.1 * k))
        if goal is None:
            ends = k
            break
        moved = float(np.linalg.norm(goal[:2]))
        assert moved == pytest.approx(min(0.001, 0.002 * 0.1 * k), abs=1e-12), k
    assert ends is not None and ends * 0.1 == pytest.approx(0.5), ends


def test_a_resumed_search_goes_on_from_the_point_it_left():
    """resume: the sweep's clock does not count the time away (2 s here)."""
    s = LissajousSearch(EXPERT, PolicyConfig(paper_exits=True))
    s.enter(tobs(0.0))
    left = s.target(tobs(1.3))[0]
    s.resume(tobs(3.3))
    np.testing.assert_allclose(s.target(tobs(3.3))[0], left, atol=1e-12)


def test_aligned_means_at_the_goal_and_within_a_degree_of_yaw():
    prim = FreeSpaceAlignment(PolicyConfig(paper_exits=True))
    prim.enter(tobs(0.0, z=0.08, xy=(-0.04, 0.03)))
    z = prim.goal[2]
    assert prim.exit(tobs(1.0, z=z, yaw=math.radians(0.9))) == "aligned"
    assert prim.exit(tobs(1.0, z=z, yaw=math.radians(1.1))) is None


def test_narrowing_a_search_with_no_z_stiffness_keeps_its_press():
    """gamma <= LIGHT_PRESS / k_z: with k_z = 0 (Table 1 allows it) no press is light enough to
    matter, and gamma stays the start's (never negative: a target above the plate)."""
    soft = EXPERT.replace(search_stiffness_z=0.0)
    s = LissajousSearch(soft, PolicyConfig())
    gamma = s.gamma
    s.narrow(0.001, 0.0)
    assert s.gamma == gamma >= 0
