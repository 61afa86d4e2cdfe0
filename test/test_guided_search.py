"""The default preset's guided search and aligning insertion (issue 20): exit conditions and
engagement on synthetic observations, the paper's primitives kept exactly at extension 0, bad
values refused by name, the optimiser's coordinates per preset, and one pose in real physics."""
import math

import numpy as np
import pytest

from primlafd_ros.core import params as P
from primlafd_ros.core.learning.training_config import TrainingConfig
from primlafd_ros.core.learning.parameterisation import Parameterisation
from primlafd_ros.core.params import ParameterError, PrimitiveParams
from primlafd_ros.core.skills.plate import PlateEstimate
from primlafd_ros.core.skills.guided import RIGHTING_TIME, AligningInsertion, GuidedSearch, follow_torque, lead_tilt
from primlafd_ros.core.skills.policy import InsertionPolicy
from primlafd_ros.core.skills.primitives import CompliantInsertion, LissajousSearch, PolicyConfig, TaskObservation, rot_z
from primlafd_ros.core.transforms import axis_angle
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.robot.sensor_mounting import sensor_mounting

LIB = TaskLibrary.load()
EXPERT = PrimitiveParams.load(config_path("expert_params.yaml"), key="rj45")
GUIDED = EXPERT.replace(search_lead_depth=0.0005, search_dip_depth=0.0004, search_dwell_time=2.0, alignment_gain=0.5)


def tobs(t, z=0.0, xy=(0.0, 0.0), torque=(0.0, 0.0, 0.0), fz=5.0):
    return TaskObservation(t=t, position=np.array([xy[0], xy[1], z]), rotation=np.eye(3),
                           force=np.array([0.0, 0.0, fz]), torque=np.array(torque, dtype=float))


def guided(params=GUIDED, task="rj45", touch_z=0.002):
    prim = GuidedSearch(params, LIB[task].peg)
    prim.plate = PlateEstimate(np.array([0.0, 0.0, touch_z]))         # level, through the touch
    prim.enter(tobs(1.0, z=touch_z))
    return prim


# ---------------------------------------------------------------------- the extension's parameters
def test_the_extension_is_declared_beside_table_1_and_zero_is_the_papers_primitives():
    assert P.EXTENSION_NAMES == ("search_lead_depth", "search_dip_depth", "search_dwell_time", "alignment_gain",
                                 *P.RECOVERY_NAMES, "contact_speed", "insertion_speed")
    assert all(P.SPECS[n].low == 0.0 for n in P.EXTENSION_NAMES)
    assert not EXPERT.guided and GUIDED.guided
    assert set(EXPERT.as_dict()) == set(P.TABLE_1_NAMES)            # a paper set writes Table 1 alone
    assert PrimitiveParams(GUIDED.as_dict()) == GUIDED               # a guided set round-trips all
    policy = InsertionPolicy(EXPERT, LIB["rj45"], sensor=sensor_mounting(LIB["rj45"]))
    assert type(policy.primitives["search"]) is LissajousSearch
    assert type(policy.primitives["insertion"]) is CompliantInsertion
    policy = InsertionPolicy(GUIDED, LIB["rj45"], sensor=sensor_mounting(LIB["rj45"]))
    assert type(policy.primitives["search"]) is GuidedSearch
    assert type(policy.primitives["insertion"]) is AligningInsertion


@pytest.mark.parametrize("name,value,needle", [
    ("search_lead_depth", 0.01, "search_lead_depth = 0.01 m is outside its declared range [0, 0.001] m"),
    ("search_dip_depth", -0.001, "search_dip_depth = -0.001 m is outside its declared range"),
    ("search_dwell_time", 9.0, "search_dwell_time = 9 s is outside its declared range [0, 4] s"),
    ("alignment_gain", float("nan"), "alignment_gain must be finite"),
    ("alignment_gain", "fast", "alignment_gain must be a number"),
])
def test_bad_values_of_the_new_parameters_are_refused_naming_them(name, value, needle):
    with pytest.raises(ParameterError) as exc:
        GUIDED.replace(**{name: value})
    assert needle in str(exc.value)


def test_the_paper_preset_optimises_table_1_alone_and_the_default_all():
    space = SearchSpace.table1()
    paper = Parameterisation(space, "linear", TrainingConfig.preset("paper", task="rj45").learned_names)
    default = Parameterisation(space, "feasible", TrainingConfig.preset("default", task="rj45").learned_names)
    assert (paper.dim, default.dim) == (21, 31)
    p = paper.from_unit(np.full(21, 0.7))
    assert not p.guided and paper.to_unit(p) == pytest.approx([0.7] * 21)
    assert p.stall_time == 0.0                                     # the paper's insertion never stalls
    d = default.from_unit(np.full(31, 0.5))
    assert d.search_dwell_time == pytest.approx(2.0) and d.alignment_gain == pytest.approx(0.5)
    assert d.recovery_attempts == pytest.approx(1.0) and d.stall_time == pytest.approx(1.0)
    assert (d.contact_speed, d.insertion_speed) == (pytest.approx(0.04), pytest.approx(0.02))   # the preset's
    assert default.to_unit(d) == pytest.approx([0.5] * 31)


# ---------------------------------------------------------------------- guided search, synthetic
def test_lead_tilt_puts_the_leading_edge_lead_depth_below_the_tip():
    outline = LIB["rj45"].peg
    for lead in ([0.0, -1.0], [1.0, 0.0], [0.6, 0.8]):
        axis, angle = lead_tilt(outline, np.array(lead), 0.0005)
        pts = np.c_[outline, np.zeros(len(outline))] @ axis_angle(axis, angle).T
        assert pts[:, 2].min() == pytest.approx(-0.0005, abs=1e-9)
        lowest = outline[np.argmin(pts[:, 2])]
        assert lowest @ np.asarray(lead) / np.linalg.norm(lead) == pytest.approx(np.max(outline @ np.asarray(lead) / np.linalg.norm(lead)))
    assert lead_tilt(outline, np.array([0.0, -1.0]), 0.0)[1] == 0.0


def test_guided_search_engages_on_a_dip_holds_its_sweep_point_rights_the_peg_and_releases():
    prim = guided()
    assert prim.max_tilt > 0 and not prim.engaged
    p_a, r_a, _ = prim.target(tobs(2.0, z=0.002))                    # sweeping, tilted, not dipped
    assert not prim.engaged and math.degrees(math.acos(r_a[2, 2])) == pytest.approx(math.degrees(prim.max_tilt))
    assert prim.exit(tobs(2.0, z=0.002 - GUIDED.search_exit_depth - 1e-4)) is None   # tilted: not the hole
    p_b, r_b, _ = prim.target(tobs(2.1, z=0.002 - 0.0005))           # the tip sinks 0.5 mm > d_dip: engage
    assert prim.engaged and len(prim.engagements) == 1
    held = [prim.target(tobs(2.1 + 0.1 * i, z=0.002 - 0.0005))[0] for i in range(1, 6)]
    for p in held:
        np.testing.assert_allclose(p[:2], p_b[:2], atol=1e-12)       # the sweep stopped where it felt the dip
    prim.target(tobs(2.1 + RIGHTING_TIME + 0.05, z=0.0015))
    assert prim.upright                                                # righted after RIGHTING_TIME
    assert prim.exit(tobs(3.3, z=0.002 - GUIDED.search_exit_depth + 1e-4)) is None
    assert prim.exit(tobs(3.3, z=0.002 - GUIDED.search_exit_depth - 1e-4)) == "hole_found"
    p_c, _, _ = prim.target(tobs(2.1 + GUIDED.search_dwell_time + 0.01, z=0.0015))
    assert not prim.engaged and "released" in prim.engagements[0]   # dwell over: the sweep goes on
    assert prim.tilt == pytest.approx(prim.max_tilt)
    p_d, _, _ = prim.target(tobs(4.5, z=0.002))
    assert np.linalg.norm(p_d[:2] - p_c[:2]) > 1e-5


def test_an_engagement_whose_dip_has_gone_ends_after_the_release_time():
    prim = guided()
    prim.target(tobs(2.0, z=0.002 - 0.0006))
    assert prim.engaged
    prim.target(tobs(2.3, z=0.002))
    assert prim.engaged                                               # too soon to give up
    prim.target(tobs(2.6, z=0.002))
    assert not prim.engaged


def test_engaged_yaw_follows_the_torque_about_the_axis():
    prim = guided()
    prim.target(tobs(2.0, z=0.002 - 0.0006))
    yaw_free = prim.yaw - prim.yaw_offset[2]
    for i in range(5):
        prim.target(tobs(2.1 + 0.1 * i, z=0.002 - 0.0006, torque=(0.0, 0.0, 0.05)))
    assert prim.yaw_offset[2] > 0                                    # turned the way the wall pushes
    expected = 5 * GUIDED.alignment_gain * 0.05 / GUIDED.search_stiffness_yaw
    assert prim.yaw_offset[2] == pytest.approx(min(expected, math.radians(12)))
    assert yaw_free != prim.yaw


def test_follow_torque_is_bounded_and_leaves_free_axes_alone():
    k = np.array([600, 600, 400, 10, 0.0, 5.0])
    off = follow_torque(np.zeros(3), np.array([10.0, 1.0, -10.0]), k, 1.0)
    assert off[0] == pytest.approx(math.radians(12)) and off[1] == 0.0 and off[2] == pytest.approx(-math.radians(12))
    np.testing.assert_array_equal(follow_torque(np.zeros(3), np.array([1.0, 1.0, 1.0]), k, 0.0), np.zeros(3))
    np.testing.assert_array_equal(follow_torque(np.zeros(3), None, k, 1.0), np.zeros(3))


def test_aligning_insertion_turns_its_yaw_target_with_the_torque_and_keeps_eq7_otherwise():
    task = LIB["waterproof"]
    plain, aligning = CompliantInsertion(GUIDED, task, PolicyConfig()), AligningInsertion(GUIDED, task, PolicyConfig())
    for prim in (plain, aligning):
        prim.plate = PlateEstimate(np.array([0.0, 0.0, 0.0]))
        prim.enter(tobs(5.0, z=-0.003))
    for i in range(1, 4):
        o = tobs(5.0 + 0.1 * i, z=-0.003, torque=(0.0, 0.0, -0.01))
        (pp, rp, kp), (pa, ra, ka) = plain.target(o), aligning.target(o)
    np.testing.assert_allclose(pa, pp)
    np.testing.assert_array_equal(ka, kp)
    yaw = math.atan2(ra[1, 0], ra[0, 0])
    assert yaw < 0 and yaw == pytest.approx(-3 * 0.5 * 0.01 / GUIDED.insertion_stiffness_yaw)
    assert plain.exit(tobs(6.0, z=-0.003)) == aligning.exit(tobs(6.0, z=-0.003))


def test_guided_search_without_a_torque_reading_leads_with_the_default_edge_and_still_exits():
    policy = InsertionPolicy(GUIDED, LIB["rj45"], sensor=sensor_mounting(LIB["rj45"]))
    o = TaskObservation(t=0.0, position=np.array([0.0, 0.0, 0.002]), rotation=rot_z(0.0), force=np.array([0, 0, 6.0]))
    policy._enter("search", o)
    prim = policy.primitives["search"]
    np.testing.assert_allclose(prim.lead, [0.0, -1.0])
    assert prim.max_tilt > 0 and not prim.upright                      # tilted toward the default edge
    # and still exits, on force alone: the tip dips, the search engages and rights the peg, and an
    # upright peg sunk zeta below the entry is the hole found (no reading here ever has a torque)
    plain = dict(torque=None)
    entry = 0.002
    assert prim.exit(TaskObservation(t=0.5, position=np.array([0.0, 0.0, entry - GUIDED.search_exit_depth - 1e-4]),
                                     rotation=np.eye(3), force=np.array([0, 0, 6.0]), **plain)) is None, \
        "tilted, a drop is an edge in the opening, not the hole"
    t = 0.1
    while t < 0.1 + RIGHTING_TIME + 0.2:
        prim.target(TaskObservation(t=t, position=np.array([0.0, 0.0, entry - 0.0006]), rotation=np.eye(3),
                                    force=np.array([0, 0, 6.0]), **plain))
        t += 0.1
    assert prim.engagements and prim.upright, (prim.engagements, prim.tilt)
    deeper = TaskObservation(t=t, position=np.array([0.0, 0.0, entry - GUIDED.search_exit_depth - 1e-4]),
                             rotation=np.eye(3), force=np.array([0, 0, 6.0]), **plain)
    assert prim.exit(deeper) == "hole_found"


# ---------------------------------------------------------------------- real physics
#: rj45's demonstration start (COVERAGE 1.75, the task's 10 demonstrations), and the extension's start
RJ45_START = PrimitiveParams({
    "contact_displacement": 0.05, "contact_force_threshold": 5.523033298542499, "search_amplitude_x": 0.0080815906484773,
    "search_amplitude_y": 0.0080815906484773, "search_frequency": 0.06211180124223603,
    "yaw_frequency": 0.6211180124223603, "search_depth": 0.013404968638371687,
    "search_exit_depth": 0.002383539262914688, "search_stiffness_x": 600.0, "search_stiffness_y": 600.0,
    "search_stiffness_z": 400.0, "search_stiffness_roll": 5.0, "search_stiffness_pitch": 5.0,
    "search_stiffness_yaw": 5.0, "insertion_depth": 0.03451931240914864, "insertion_stiffness_x": 600.0,
    "insertion_stiffness_y": 600.0, "insertion_stiffness_z": 400.0, "insertion_stiffness_roll": 0.2721780085610588,
    "insertion_stiffness_pitch": 0.2721780085610588, "insertion_stiffness_yaw": 5.0})
EXTENSION_START = {"search_lead_depth": 0.0005, "search_dip_depth": 0.0004, "search_dwell_time": 2.0,
                   "alignment_gain": 0.5}


@pytest.fixture(scope="module")
def runner():
    from primlafd_ros.sim.episode import EpisodeRunner
    return EpisodeRunner()


def _search(result):
    return next(p for p in result.primitives if p["name"] == "search")


def test_on_a_pose_3_6_mm_off_the_guided_search_finds_the_opening_the_blind_one_only_jams_on(runner, capsys):
    """Hole-pose seed 9012: the hole 3.6 mm off (3.1, 1.8 mm), tilted 4.6 deg, yaw -1.9 deg. The
    blind Lissajous search (the same A, B, frequencies, press) drops in at 5.0 s but tilted, and
    eq. 7 jams; the guided search engages where its leading edge dropped, rights the peg, exits
    upright and seats. (The time to the search's exit is not shorter for the guided search on
    every pose: on seed 9010 it is 6.9 s against 5.8 s, both seating; BENCHMARKS.md has the
    distribution over 40 poses per task.)"""
    seed = 9012
    blind = runner.run("rj45", RJ45_START, seed, record=False)
    guided = runner.run("rj45", RJ45_START.replace(**EXTENSION_START), seed, record=False)
    pert = runner.sim.hole_perturbation()
    assert 0.003 <= math.hypot(pert[0], pert[1]) <= 0.004
    b, g = _search(blind), _search(guided)
    with capsys.disabled():
        print(f"\n  seed {seed}: blind search exit {b['reason']} after {b['t_exit'] - b['t_enter']:.1f} s, "
              f"episode {blind.termination}; guided {g['reason']} after {g['t_exit'] - g['t_enter']:.1f} s "
              f"({len(g['detail']['engagements'])} engagement(s)), episode {guided.termination}")
    assert guided.success and guided.termination == "seated"
    assert not blind.success
    assert g["reason"] == "hole_found" and g["detail"]["engagements"], g
    first = g["detail"]["engagements"][0]
    assert first["depth"] > EXTENSION_START["search_dip_depth"]
    assert g["t_exit"] >= first["t"] + RIGHTING_TIME - 0.1      # it exits only once righted


def test_the_primitives_are_a_part_of_the_preset_that_can_be_overridden_and_checked():
    assert TrainingConfig.preset("default", task="rj45", primitives="paper").learned_names == P.TABLE_1_NAMES
    assert TrainingConfig.preset("paper", task="rj45", primitives="guided").learned_names == P.NAMES
    with pytest.raises(ValueError, match="unknown primitives 'blind'"):
        TrainingConfig.preset("default", task="rj45", primitives="blind")
