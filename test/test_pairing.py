"""Common random poses (issue 33, core/learning/pairing.py): the pool, the stratified draw, the paired
difference told to the optimiser, resumption, the paper preset untouched — and, on a synthetic
world whose success is a pose's difficulty against a skill's reach, that 80 paired trials tell a
97 % candidate from a 90 % start where 80 fresh ones do not."""
import json
import statistics

import numpy as np
import pytest

from primlafd_ros.core.learning.objectives import TimeObjective
from primlafd_ros.core.learning.pairing import FASTER, Pool, Record, most_promising, records, select, time_above
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.learning.seeds import training_seed
from primlafd_ros.core.learning.training_config import TrainingConfig
from primlafd_ros.core.learning.training_loop import Training, TrialOutcome

START = PrimitiveParams.load(config_path("expert_params.yaml"), key="round").replace(
    search_lead_depth=0.0005, search_dip_depth=0.0004, search_dwell_time=2.0, alignment_gain=0.5,
    recovery_attempts=0.0, stall_time=1.0, recovery_lift=0.004, recovery_yaw=0.035)


def test_the_draw_stratifies_by_the_starts_outcome_and_the_difference_is_weighted():
    trials = [{"seed": 100 + k, "objective": -30.0 if k in (2, 5) else -10.0, "success": k not in (2, 5)}
              for k in range(10)]
    pool = Pool.from_trials(trials)
    assert pool.failures == [102, 105] and len(pool.successes) == 8
    seeds, w = pool.draw(0, 2)
    assert seeds == [102, 100] and w == pytest.approx([0.2, 0.8])
    assert pool.draw(1, 2)[0] == [105, 101] and pool.draw(2, 2)[0] == [102, 103]
    # a candidate that seats the start's failure and keeps the success; one that fails both
    assert pool.difference(seeds, [True, True], w) == pytest.approx(0.2)
    assert pool.difference(seeds, [False, False], w) == pytest.approx(-0.8)
    # no failures (or one trial): the pool cycled, equal weights
    clean = Pool.from_trials([{"seed": s, "objective": -10.0, "success": True} for s in (1, 2, 3)])
    assert clean.draw(0, 2) == ([1, 2], [0.5, 0.5]) and clean.draw(1, 2)[0] == [3, 1]
    with pytest.raises(ValueError, match="pose pool"):
        Pool.from_trials([])


class PoseWorld:
    """Trial outcome = the pose's difficulty (a number per seed) against the parameters' reach:
    the start reaches 90 % of poses; raising ``alignment_gain`` above 0.55 reaches them all."""

    def __init__(self):
        self.seen = []

    @staticmethod
    def reach(p: PrimitiveParams) -> float:
        return 1.0 if p.alignment_gain > 0.55 else 0.90

    @staticmethod
    def difficulty(seed: int) -> float:
        return float(np.random.default_rng(seed).random())

    def __call__(self, jobs):
        out = []
        for j in jobs:
            self.seen.append((j.params.alignment_gain, j.seed))
            ok = self.difficulty(j.seed) < self.reach(j.params)
            out.append(TrialOutcome(success=ok, duration_s=8.0 if ok else 20.0,
                                    termination="seated" if ok else "time_limit"))
        return out


def _config(pairing, **kw):
    return TrainingConfig.preset("default", **{"task": "round", "objective": "time", "iterations": 10,
                                               "trials_per_iteration": 2, "evaluation_trials": 0,
                                               "initial_points": 4, "pairing": pairing, **kw})


def test_common_pairing_runs_the_start_on_the_pool_then_candidates_on_its_poses(tmp_path):
    cfg = _config("common", paired_objective="seats")
    assert cfg.paired and cfg.start_iterations == 2 and cfg.racing_iterations == 2
    world = PoseWorld()
    Training(cfg, TimeObjective(), world, tmp_path, initial_params=START).run()
    h = json.loads((tmp_path / "history.json").read_text())
    its = h["iterations"]
    n = h["start_iterations"]
    # 2 (the share), grown one at a time up to 4 while the start has not failed in the pool
    assert 2 <= n <= cfg.max_start_iterations == 4 and h["pool_closed"]
    fails = [sum(not t["success"] for t in it["trials"]) for it in its[:n]]
    assert n == 2 or (sum(fails[:-1]) == 0 and (n == 4 or fails[-1] > 0)), (n, fails)
    assert [it["retest_of"] for it in its[:n]] == [None] + [1] * (n - 1)
    assert all(it["params"] == its[0]["params"] for it in its[:n])
    assert its[0]["params"] == pytest.approx(START.as_dict())      # the start, through the optimiser's coordinates
    pool = [t["seed"] for it in its[:n] for t in it["trials"]]
    assert pool == [training_seed(0, i, t, 2) for i in range(1, n + 1) for t in range(2)]
    assert [it["told"] for it in its[:n]] == [0.0] * n
    start_j = {t["seed"]: t["objective"] for it in its[:n] for t in it["trials"]}
    start_ok = {t["seed"]: t["success"] for it in its[:n] for t in it["trials"]}
    for it in its[n:]:
        seeds = [t["seed"] for t in it["trials"]]
        assert set(seeds) <= set(pool)
        d = sum(w * (t["success"] - start_ok[t["seed"]]) for w, t in zip(it["paired"]["weights"], it["trials"]))
        assert it["told"] == pytest.approx(d) and it["paired"]["start_objectives"] == [start_j[s] for s in seeds]
    # the last racing_iterations verify the most promising candidate on its untried pool seats
    # (a candidate that won a failure and lost no seat), or ask on where none is
    assert h["racing_iterations"] == 2
    # expected from the rule's words, with plain dicts (not core.pairing's own functions): each
    # candidate's pool outcomes, counting a re-run for the iteration it re-ran
    def met_by(upto):
        out = {}
        for it in its[n:upto]:
            out.setdefault(it["retest_of"] or it["iteration"], {}).update({t["seed"]: t["success"] for t in it["trials"]})
        return out

    seats = [s for s in pool if start_ok[s]]
    for k in range(len(its) - 2, len(its)):
        cands = {c: m for c, m in met_by(k).items()
                 if any(ok and not start_ok[s] for s, ok in m.items())           # won a failure
                 and not any(not ok and start_ok[s] for s, ok in m.items())      # lost no seat
                 and any(s not in m for s in seats)}                             # seats left to meet
        if not cands:
            assert its[k]["retest_of"] is None
            continue
        wins = {c: sum(ok and not start_ok[s] for s, ok in m.items()) for c, m in cands.items()}
        left = {c: sum(s not in m for s in seats) for c, m in cands.items()}
        expected = min(cands, key=lambda c: (-wins[c], left[c], c))
        assert its[k]["retest_of"] == expected
        todo = sorted((s for s in seats if s not in cands[expected]), key=lambda s: (start_j[s], pool.index(s)))
        assert [t["seed"] for t in its[k]["trials"]][:len(todo)] == todo[:2]
    verified = {c: m for c, m in met_by(len(its)).items()
                if any(ok and not start_ok[s] for s, ok in m.items()) and all(m.get(s) is True for s in seats)}
    wins = {c: sum(ok and not start_ok[s] for s, ok in m.items()) for c, m in verified.items()}
    assert h["selected_iteration"] == (min(verified, key=lambda c: (-wins[c], c)) if verified else 1)


def test_a_candidate_is_the_skill_only_once_it_has_kept_every_seat_of_the_start_in_the_pool():
    """The rule that replaces the best GP mean of D (the winner's curse of run seed 30's rj45: a
    candidate that won the pool's one failure and kept the 4 seats it was checked on)."""
    trials = [{"seed": 100 + k, "objective": -10.0 - (k == 7) - 2 * (k == 12), "success": k != 3} for k in range(16)]
    pool = Pool.from_trials(trials)

    def it(i, seeds_ok, retest_of=None):
        return {"iteration": i, "retest_of": retest_of, "trials": [{"seed": s, "success": ok} for s, ok in seeds_ok]}

    start = [it(i + 1, [(100 + 2 * i, True), (101 + 2 * i, 2 * i + 1 != 3)]) for i in range(8)]
    curse = start + [it(9, [(103, True), (100, True)]), it(10, [(101, True), (102, True)], retest_of=9),
                     it(11, [(104, True), (105, True)], retest_of=9), it(12, [(106, False), (107, True)])]
    recs = records(curse, 8, pool)
    assert recs[9].won(pool) == [103] and not recs[9].lost(pool) and len(recs[9].untried_seats(pool)) == 10
    assert recs[9].promising(pool) and not recs[9].verified(pool) and not recs[12].won(pool)
    assert select(recs, pool) == 1                                  # not verified: the start
    assert most_promising(recs, pool).iteration == 9
    seeds, w = pool.draw_seats(recs[9], 2)                        # the start's hardest seats first (lowest J)
    assert seeds == [112, 107] and w == pytest.approx([15 / 16 / 2] * 2)
    # every seat met and kept: the skill; one seat lost: out for good
    rest = [s for s in recs[9].untried_seats(pool)]
    done = curse + [it(13 + k, [(s, True) for s in rest[2 * k:2 * k + 2]], retest_of=9) for k in range(5)]
    assert records(done, 8, pool)[9].verified(pool) and select(records(done, 8, pool), pool) == 9
    lost = curse + [it(13, [(rest[0], False), (rest[1], True)], retest_of=9)]
    assert not records(lost, 8, pool)[9].promising(pool) and select(records(lost, 8, pool), pool) == 1
    assert most_promising(records(lost, 8, pool), pool) is None


def test_a_killed_paired_training_resumes_with_the_same_poses_and_proposals(tmp_path):
    ref, run = tmp_path / "ref", tmp_path / "run"
    Training(_config("common"), TimeObjective(), PoseWorld(), ref, initial_params=START).run()

    class Killed(PoseWorld):
        calls = 0

        def __call__(self, jobs):
            Killed.calls += 1
            if Killed.calls == 5:                      # during iteration 5, the pool long done
                raise KeyboardInterrupt("killed")
            return super().__call__(jobs)

    with pytest.raises(KeyboardInterrupt):
        Training(_config("common"), TimeObjective(), Killed(), run, initial_params=START).run()
    assert len(json.loads((run / "history.json").read_text())["iterations"]) == 4
    Training(_config("common"), TimeObjective(), PoseWorld(), run, initial_params=START).run()
    a, b = (json.loads((d / "history.json").read_text())["iterations"] for d in (ref, run))
    key = lambda its: [(it["params"], [t["seed"] for t in it["trials"]], it["told"]) for it in its]  # noqa: E731
    assert key(a) == key(b)


def test_the_paper_preset_and_a_random_design_keep_fresh_poses():
    paper = TrainingConfig.preset("paper", task="round")
    assert paper.pairing == "fresh" and not paper.paired
    assert not _config("common", initial_design="random", optimizer="trust_region").paired
    with pytest.raises(ValueError, match="unknown pairing 'same'"):
        _config("same")
    with pytest.raises(ValueError, match="start_share must be in"):
        _config("common", start_share=1.5)


@pytest.mark.slow
def test_eighty_paired_trials_raise_a_90_percent_start_where_its_pool_shows_a_failure(tmp_path):
    """40 iterations x 2 trials, the default preset's selection (the start unless the GP is 2 sd
    sure of a gain). With common poses, every run whose pool holds a failure of the start learns
    the better skill (a candidate seats that pose, the paired difference is noise-free); a pool
    with no failure shows nothing to learn and keeps the start. Fresh poses, for comparison."""
    picked, failures = {}, {}
    for seed in range(3):
        for pairing in ("common", "fresh"):
            out = tmp_path / f"{pairing}{seed}"
            Training(_config(pairing, iterations=40, initial_points=10, seed=seed), TimeObjective(), PoseWorld(), out,
                     initial_params=START).run()
            h = json.loads((out / "history.json").read_text())
            chosen = PrimitiveParams(h["iterations"][h["selected_iteration"] - 1]["params"])
            picked[pairing, seed] = PoseWorld.reach(chosen)
            if pairing == "common":
                pool = [t for it in h["iterations"][:h["start_iterations"]] for t in it["trials"]]
                failures[seed] = sum(not t["success"] for t in pool)
    print(picked, failures)
    assert sum(f > 0 for f in failures.values()) >= 2                  # the check is not vacuous
    for seed, f in failures.items():
        assert picked["common", seed] == (1.0 if f else 0.90), (seed, f)


def test_a_candidate_that_lost_one_of_the_starts_seats_is_never_verified():
    """From the rule's words: verified = every pool seat of the start met and kept, and at least
    one of its failures won. A candidate that met every seat and won a failure but lost one seat is
    not the skill; one that kept them all is."""
    pool = Pool(seeds=(11, 12, 13, 14), objective={11: 80.0, 12: 75.0, 13: -30.0, 14: 70.0},
                success={11: True, 12: True, 13: False, 14: True})
    lost_one = Record(iteration=5, met={11: True, 12: False, 13: True, 14: True})
    kept_all = Record(iteration=7, met={11: True, 12: True, 13: True, 14: True})
    untried = Record(iteration=6, met={11: True, 13: True})
    assert (lost_one.won(pool), lost_one.lost(pool), lost_one.untried_seats(pool)) == ([13], [12], [])
    assert not lost_one.verified(pool) and not lost_one.promising(pool)
    assert not untried.verified(pool) and untried.promising(pool)
    assert select({5: lost_one, 6: untried}, pool) == 1
    assert kept_all.verified(pool) and select({5: lost_one, 6: untried, 7: kept_all}, pool) == 7


# ---------------------------------------------------------------- time to seat (seats_then_time, issue 45)
def test_time_to_seat_counts_only_where_both_seated_and_a_seat_outweighs_any_time():
    """D of seats_then_time, from its definition: w (s - s_start) + w s s_start (0.5 g + 0.05 h)."""
    pool = Pool(seeds=(1, 2, 3), objective={1: 0.0, 2: 0.0, 3: 0.0}, success={1: True, 2: True, 3: False},
                duration={1: 10.0, 2: 8.0, 3: 20.0}, force_time={1: 0.5, 2: 0.0, 3: 0.0})
    w = [0.5, 0.5]
    # both seated, twice as fast on 1 (g = 0.5) and 1 s slower on 2 (g = -0.125), 0.5 s less above 20 N on 1
    assert pool.difference([1, 2], [True, True], w, [5.0, 9.0], [0.0, 0.0]) == \
        pytest.approx(0.5 * (0.5 * 0.5 + 0.05 * 0.5) + 0.5 * (0.5 * -0.125))
    assert pool.difference([1, 2], [True, True], w) == 0.0              # seats alone: no time
    # the fastest possible seat does not make up for a seat lost on a trial of the same weight
    assert pool.difference([1, 2], [True, False], w, [0.0, 20.0], [0.0, 0.0]) < 0.0
    # a failure won counts as a seat, with no time term (the start had no time to seat there)
    assert pool.difference([3, 1], [True, True], w, [19.0, 10.0]) == pytest.approx(0.5)
    assert time_above([0.0, 0.1, 0.2, 0.3], [[0, 0, 25.0], [0, 0, 5.0], [30.0, 0, 0], [0, 0, 50.0]]) == \
        pytest.approx(0.2)


def test_a_faster_candidate_is_verified_only_once_it_kept_every_seat_and_its_median_ratio_is_low():
    pool = Pool(seeds=(1, 2, 3, 4), objective=dict.fromkeys((1, 2, 3, 4), 0.0),
                success={1: True, 2: True, 3: True, 4: False}, duration={1: 10.0, 2: 10.0, 3: 10.0, 4: 20.0})
    fast = Record(5, met={1: True, 2: True, 3: True}, duration={1: 7.0, 2: 8.0, 3: 12.0}, timed=True)
    assert fast.time_ratio(pool) == pytest.approx(0.8) and fast.faster(pool) and fast.verified(pool)
    barely = Record(6, met={1: True, 2: True, 3: True}, duration={1: 9.8, 2: 9.7, 3: 9.9}, timed=True)
    assert barely.time_ratio(pool) == pytest.approx(0.98) and not barely.verified(pool)   # above FASTER
    half = Record(7, met={1: True, 2: True}, duration={1: 5.0, 2: 5.0}, timed=True)
    assert half.promising(pool) and not half.verified(pool)            # a seat of the start still to meet
    lost = Record(8, met={1: True, 2: True, 3: False}, duration={1: 5.0, 2: 5.0, 3: 20.0}, timed=True)
    assert not lost.promising(pool) and not lost.verified(pool)        # seats first
    untimed = Record(9, met={1: True, 2: True, 3: True}, duration={1: 5.0, 2: 5.0, 3: 5.0})
    assert not untimed.verified(pool)                                   # the seats objective: no failure won
    won = Record(10, met={1: True, 2: True, 3: True, 4: True}, duration={1: 11.0, 2: 11.0, 3: 11.0}, timed=True)
    assert won.verified(pool)
    assert select({5: fast, 6: barely, 7: half, 8: lost, 9: untimed}, pool) == 5
    assert select({5: fast, 10: won}, pool) == 10                       # a failure won ranks before time
    assert select({6: barely, 8: lost}, pool) == 1                      # none verified: the start
    quicker = Record(11, met={1: True, 2: True, 3: True}, duration={1: 6.0, 2: 6.0, 3: 6.0}, timed=True)
    assert select({5: fast, 11: quicker}, pool) == 11 and most_promising({7: half}, pool).iteration == 7
    # the race keeps verifying the candidate it began with while that one stays promising
    begun = Record(12, met={1: True}, duration={1: 9.0}, timed=True)
    assert most_promising({7: half, 12: begun}, pool).iteration == 7                    # the lower ratio
    assert most_promising({7: half, 12: begun}, pool, current=12).iteration == 12
    begun.met[2], begun.duration[2] = False, 20.0
    assert most_promising({7: half, 12: begun}, pool, current=12).iteration == 7        # lost a seat: the next


class TimedWorld(PoseWorld):
    """Every pose seated by the start, in 8 s plus 4 s times the pose's difficulty (a hard pose
    takes longer); a candidate takes f times that, f falling as its unit coordinates rise on the
    whole, and one with f < 0.75 fails the hardest quarter of the poses: speed that costs seats,
    which the verification must refuse."""

    coords = None

    def factor(self, p: PrimitiveParams) -> float:
        u = np.asarray(self.coords.to_unit(p))
        return float(np.clip(1.0 - 0.5 * np.sum(u - 0.5), 0.25, 2.0))

    def __call__(self, jobs):
        out = []
        for j in jobs:
            d, f = self.difficulty(j.seed), self.factor(j.params)
            ok = d < (0.75 if f < 0.75 else 1.01)
            t = min(19.0, (8.0 + 4.0 * d) * f)
            out.append(TrialOutcome(success=ok, duration_s=t if ok else 20.0, termination="seated" if ok else "time_limit"))
        return out


def test_seats_then_time_learns_a_faster_skill_that_keeps_every_seat_and_seats_alone_keeps_the_start(tmp_path):
    """20 iterations x 2 on TimedWorld, three run seeds: the seats objective has nothing to win
    (the start seats every pose) and keeps the start; seats_then_time names a candidate only once
    it has kept every seat of the pool and is faster over them (median ratio <= FASTER), and does
    so on most seeds (a race whose candidates keep losing seats can run out: then the start)."""
    from primlafd_ros.core.learning.parameterisation import Parameterisation
    from primlafd_ros.core.learning.search_space import SearchSpace
    learned = 0
    for seed in range(3):
        for objective in ("seats_then_time", "seats"):
            cfg = _config("common", iterations=20, initial_points=4, seed=seed, paired_objective=objective)
            world = TimedWorld()
            world.coords = Parameterisation(SearchSpace.table1(), cfg.parameterisation, cfg.learned_names)
            out = tmp_path / f"{objective}{seed}"
            Training(cfg, TimeObjective(), world, out, initial_params=START).run()
            h = json.loads((out / "history.json").read_text())
            chosen = h["selected_iteration"]
            n = h["start_iterations"]
            start_time = {t["seed"]: t["duration_s"] for it in h["iterations"][:n] for t in it["trials"]}
            for it in h["iterations"][n:]:           # the start's time on each pose, kept where time counts
                kept = it["paired"].get("start_durations")
                assert kept == ([start_time[t["seed"]] for t in it["trials"]] if objective != "seats" else None)
            if objective == "seats":
                assert chosen == 1, seed                                  # nothing to win on seats alone
                continue
            assert h["start_iterations"] == cfg.start_iterations          # no failure, yet the pool closes
            assert cfg.racing_iterations == 6                             # 1.5 x the share
            if chosen == 1:
                continue
            pool = Pool.from_history(h)
            rec = records(h["iterations"], h["start_iterations"], pool, timed=True)[chosen]
            assert rec.met == dict.fromkeys(pool.seeds, True), seed      # every pool seat met and kept
            assert rec.time_ratio(pool) <= FASTER
            pick = PrimitiveParams(h["iterations"][chosen - 1]["params"])
            assert world.factor(pick) <= FASTER                           # and it is truly faster
            learned += 1
    assert learned >= 2


def test_the_paired_terms_bounds_and_draw_weights_from_their_definitions():
    """pair_gain = 0.5 g + 0.05 h with g = clip((t_s - t) / t_s, -1, 1), h = clip(phi_s - phi, -1, 1);
    the stratified draw's weights (T >= 2): the failure share, then the rest shared equally; T = 1
    or one stratum: the pool cycled, equal weights. (Survivors of benchmarks/mutation.sh.)"""
    from primlafd_ros.core.learning.pairing import FORCE_WEIGHT, TIME_WEIGHT, pair_gain
    assert pair_gain(0.25, 0.5) == pytest.approx(TIME_WEIGHT * 0.5)              # a start faster than 1 s
    assert pair_gain(40.0, 10.0) == pytest.approx(-TIME_WEIGHT)                   # 4x slower: g clipped at -1
    assert pair_gain(10.0, 10.0, 0.5, 3.0) == pytest.approx(FORCE_WEIGHT)        # 2.5 s less above 20 N: h = 1
    assert pair_gain(10.0, 10.0, 4.0, 0.5) == pytest.approx(-FORCE_WEIGHT)       # 3.5 s more: h = -1
    assert pair_gain(10.0, 10.0, 0.25, 0.5) == pytest.approx(FORCE_WEIGHT * 0.25)
    assert pair_gain(10.0, 10.0, None, 0.5) == 0.0
    trials = [{"seed": 100 + k, "objective": 0.0, "success": k not in (2, 5)} for k in range(10)]
    pool = Pool.from_trials(trials)
    seeds, w = pool.draw(0, 3)
    assert seeds == [102, 100, 101] and w == pytest.approx([0.2, 0.4, 0.4]) and sum(w) == pytest.approx(1.0)
    assert pool.draw(0, 1) == ([100], [1.0]) and pool.draw(3, 1) == ([103], [1.0])   # one trial: cycled
    with pytest.raises(Exception):
        pool.success = {}                                                       # a pool is what the start met: frozen


def test_the_time_ratio_reads_the_pool_seats_timed_on_both_sides_and_ranks_before_the_seats_left():
    pool = Pool(seeds=(1, 2, 3, 4), objective=dict.fromkeys((1, 2, 3, 4), 0.0),
                success={1: True, 2: True, 3: True, 4: False}, duration={1: 0.5, 2: 10.0, 4: 20.0})
    r = Record(5, met={1: True, 2: True, 3: True}, duration={1: 0.25, 2: 9.0, 3: 1.0}, timed=True)
    # seat 3 has no start time: left out; a start that seated in 0.5 s counts
    assert r.time_ratio(pool) == pytest.approx(statistics.median([0.5, 0.9]))
    assert r.summary(pool)["time_ratio"] == round(statistics.median([0.5, 0.9]), 4)
    assert Record(6, met={1: True}, timed=True).summary(pool)["time_ratio"] is None
    exact = Record(7, met={1: True, 2: True, 3: True}, duration={1: 0.475, 2: 9.5}, timed=True)
    assert exact.time_ratio(pool) == pytest.approx(FASTER) and exact.faster(pool)     # at the bar: faster
    # among candidates that won as many failures: a timed ratio before none
    won_untimed = Record(8, met={1: True, 2: True, 3: True, 4: True}, timed=True)
    won_timed = Record(9, met={1: True, 2: True, 3: True, 4: True}, duration={1: 0.45, 2: 9.0}, timed=True)
    assert select({8: won_untimed, 9: won_timed}, pool) == 9
    # the race: same wins and ratio, the fewer seats left first (not the earlier iteration)
    a = Record(10, met={1: True}, duration={1: 0.45}, timed=True)
    b = Record(11, met={1: True, 2: True}, duration={1: 0.45, 2: 9.0}, timed=True)
    assert a.time_ratio(pool) == pytest.approx(b.time_ratio(pool)) and most_promising({10: a, 11: b}, pool).iteration == 11


def test_time_above_the_force_limit_and_the_rank_of_an_untimed_candidate():
    """time_above: each sample holds until the next; over 20 N (not at it) counts; one sample or
    none: 0 s. records() is untimed unless told; a candidate with no timed seat ranks as the start's
    time (1.0): after a faster one, before a slower one; the race's lower ratio first at equal seats left."""
    assert time_above([0.0, 0.1, 0.3], [[0, 0, 20.5], [0, 0, 19.5], [0, 0, 50.0]]) == pytest.approx(0.1)
    assert time_above([0.0, 0.1, 0.3], [[0, 0, 20.0], [0, 0, 21.0], [0, 0, 50.0]]) == pytest.approx(0.2)
    assert time_above([0.0, 0.5], [[30.0, 0, 0], [0, 0, 0]]) == pytest.approx(0.5)
    assert time_above([0.0], [[0, 0, 99.0]]) == 0.0 and time_above([], np.zeros((0, 3))) == 0.0
    pool = Pool(seeds=(1, 2, 3), objective=dict.fromkeys((1, 2, 3), 0.0), success={1: True, 2: True, 3: False},
                duration={1: 10.0, 2: 10.0})
    hist = [{"iteration": 2, "retest_of": None, "trials": [{"seed": 1, "success": True, "duration_s": 5.0}]}]
    assert records(hist, 0, pool)[2].timed is False and records(hist, 0, pool, timed=True)[2].timed is True
    untimed = Record(4, met={1: True, 2: True, 3: True}, timed=True)
    slower = Record(5, met={1: True, 2: True, 3: True}, duration={1: 12.0, 2: 12.0}, timed=True)
    faster = Record(6, met={1: True, 2: True, 3: True}, duration={1: 8.0, 2: 8.0}, timed=True)
    assert select({4: untimed, 5: slower}, pool) == 4 and select({4: untimed, 5: slower, 6: faster}, pool) == 6
    assert Record(7, met={1: True, 2: True}, duration={1: 9.1234, 2: 9.1234}, timed=True).summary(pool)["time_ratio"] \
        == 0.9123
    lo = Record(9, met={1: True}, duration={1: 8.0}, timed=True)               # the later, and the faster
    hi = Record(8, met={1: True}, duration={1: 9.0}, timed=True)
    assert most_promising({8: hi, 9: lo}, pool).iteration == 9 and most_promising({8: hi, 10: Record(
        10, met={1: True}, duration={1: 9.0}, timed=True)}, pool).iteration == 8       # a tie: the earlier
    seeds, _ = Pool.from_trials([{"seed": 100 + k, "objective": 0.0, "success": k != 0} for k in range(7)]).draw(1, 3)
    assert seeds == [100, 103, 104]                                   # the failure, then seats (m*rest + k)
