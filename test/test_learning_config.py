"""The default learning configuration's parts (issue 6), each tested for its mechanics:
feasible coordinates, the trust-region optimiser, the LfD progress terms and the presets."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from primlafd_ros.core.learning.training_config import PRESETS, TrainingConfig

from primlafd_ros.core.learning.training_loop import Training
from primlafd_ros.core.learning.objectives import LfdObjective, TimeObjective
from primlafd_ros.core.learning.parameterisation import STIFFNESS_POWER, Parameterisation
from primlafd_ros.core.params import HIGH, LOW, NAMES, TABLE_1_NAMES, PrimitiveParams
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.core.learning.trust_region import TrustRegionOptimizer

from test_bo import SyntheticTrials, _sphere
from test_objectives import _demos


# ---------------------------------------------------------------------- feasible coordinates
def test_feasible_coordinates_round_trip_exactly_and_stay_inside_table_1():
    coords = Parameterisation(SearchSpace.table1(), "feasible")
    u = np.random.default_rng(0).random((500, coords.dim))
    for x in u:
        p = coords.from_unit(x)
        v = p.vector()
        assert np.all(v >= LOW) and np.all(v <= HIGH)
        assert p.search_exit_depth <= p.search_depth                       # zeta never above gamma
        np.testing.assert_allclose(coords.to_unit(p), x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(coords.from_unit(coords.to_unit(p)).vector(), v, rtol=0, atol=1e-12)


def test_feasible_coordinates_reach_both_ends_of_every_stiffness_and_give_soft_values_room():
    coords = Parameterisation(SearchSpace.table1(), "feasible")
    lo, hi = coords.from_unit(np.zeros(coords.dim)), coords.from_unit(np.ones(coords.dim))
    for n in NAMES:
        if "stiffness" in n:
            assert (lo[n], hi[n]) == (0.0, pytest.approx(HIGH[NAMES.index(n)]))
    half = coords.from_unit(np.full(coords.dim, 0.5))
    assert half.insertion_stiffness_roll == pytest.approx(40.0 * 0.5 ** STIFFNESS_POWER)   # 5 N m/rad
    assert half.search_exit_depth == pytest.approx(half.search_depth / 2)
    # the linear (paper) coordinates are the search space's own map
    linear = Parameterisation(SearchSpace.table1(), "linear")
    assert linear.from_unit(np.full(len(NAMES), 0.5)) == SearchSpace.table1().from_unit(np.full(len(NAMES), 0.5))


def test_unknown_parameterisation_is_refused():
    with pytest.raises(ValueError, match="unknown parameterisation 'log'"):
        Parameterisation(SearchSpace.table1(), "log")


# ---------------------------------------------------------------------- trust region
@pytest.mark.parametrize("seed", [0, 1])
def test_trust_region_beats_random_search_on_a_21d_function_with_a_known_optimum(seed):
    space = SearchSpace.table1()
    coords = Parameterisation(space, "linear", TABLE_1_NAMES)
    optimum = np.random.default_rng(100 + seed).uniform(0.2, 0.8, len(TABLE_1_NAMES))
    opt = TrustRegionOptimizer(coords, seed=seed, initial_points=10, length_init=0.8, perturbed_dims=21,
                               failure_tolerance=4)
    best = -np.inf
    for _ in range(30):
        p = opt.ask()
        f = _sphere(coords.to_unit(p), optimum)
        opt.tell(p, f)
        best = max(best, f)
    rng = np.random.default_rng(seed)
    best_random = max(_sphere(rng.uniform(size=len(TABLE_1_NAMES)), optimum) for _ in range(30))
    assert best > best_random + 0.2, (best, best_random)


def test_trust_region_grows_on_successes_and_shrinks_on_failures():
    coords = Parameterisation(SearchSpace.table1(), "linear")
    opt = TrustRegionOptimizer(coords, seed=0, initial_points=2, success_tolerance=2, failure_tolerance=2)
    for j in (0.0, 1.0):                       # the initial design does not move the region
        opt.tell(opt.ask(), j)
    assert opt.length == opt.length_init
    opt.tell(opt.ask(), 2.0)
    opt.tell(opt.ask(), 3.0)                  # two improvements in a row: doubled
    assert opt.length == pytest.approx(min(2 * opt.length_init, opt.length_max))
    before = opt.length
    opt.tell(opt.ask(), -5.0)
    opt.tell(opt.ask(), -5.0)                 # two failures in a row: halved
    assert opt.length == pytest.approx(before / 2)
    # proposals stay inside the region around the centre (a told point)
    u = opt.ask_unit()
    X = np.array(opt.X)
    assert np.min(np.max(np.abs(X - u), axis=1)) <= opt.length / 2 + 1e-12


def test_the_recommendation_is_the_told_point_of_the_best_gp_mean_not_the_worst():
    """On a smooth, noise-free objective the GP's mean at the told points orders them as the
    objective does: the recommendation is the best told point, known from first principles."""
    coords = Parameterisation(SearchSpace.table1(), "linear")
    opt = TrustRegionOptimizer(coords, seed=0, initial_points=0)
    rng = np.random.default_rng(5)
    centre = np.full(coords.dim, 0.5)
    points = [centre + rng.uniform(-0.4, 0.4, coords.dim) for _ in range(14)]
    points.insert(6, centre + 0.01)                         # by far the closest to the optimum
    values = [-float(np.sum((u - centre) ** 2)) for u in points]
    for u, v in zip(points, values):
        opt.tell(coords.from_unit(u), v)
    assert int(np.argmax(values)) == 6
    assert opt.recommend() == 6 and opt.recommend_over(int(np.argmin(values))) == 6


def test_latin_hypercube_design_covers_each_axis_once_per_stratum():
    opt = TrustRegionOptimizer(Parameterisation(SearchSpace.table1(), "linear"), seed=3, initial_points=8)
    design = np.array([opt._design[i] for i in range(8)])
    for axis in range(21):
        assert sorted(np.floor(design[:, axis] * 8).astype(int)) == list(range(8))


# ---------------------------------------------------------------------- progress terms
@pytest.fixture(scope="module")
def progress_model():
    return LfdObjective(n_components=25, reg_covar=0.3, progress=True).fit(_demos())


def _stuck_at(depth_mm, steps=44, seed=0):
    """A trial that comes down like a demonstration but stops ``depth_mm`` into the hole."""
    d = _demos(n=1, steps=steps, seed=seed)[0].copy()
    d[:, 2] = np.maximum(d[:, 2], -depth_mm)
    return d


def test_progress_terms_rank_trials_by_how_far_they_got(progress_model):
    scores = [progress_model.score(_stuck_at(depth), False) for depth in (0.0, 5.0, 10.0, 15.0)]
    assert scores == sorted(scores), scores
    # the paper's summed likelihood does not rank them so (it is not a progress measure)
    paper = progress_model.with_progress(False)
    assert paper.score(_stuck_at(15.0), False) == pytest.approx(paper.log_likelihood(_stuck_at(15.0)))


def test_progress_terms_are_length_normalised(progress_model):
    d = _demos(n=1, seed=4)[0]
    slow = np.repeat(d, 3, axis=0)               # the same path, three times as many states
    paper = progress_model.with_progress(False)
    assert paper.score(slow, False) < 2 * paper.score(d, False)        # summed: length is penalised
    # the progress score's likelihood term is the summed score (the paper's path, an independent
    # computation) divided by the number of states
    for path in (d, slow):
        per_state = progress_model.score(path, False) - float(progress_model.terminal_logpdf(path).max())
        assert per_state == pytest.approx(paper.score(path, False) / len(path), rel=1e-9)
    # so tripling the states moves the summed score by hundreds and the progress score by little
    summed_gap = abs(paper.score(slow, False) - paper.score(d, False))
    assert abs(progress_model.score(slow, False) - progress_model.score(d, False)) < 0.1 * summed_gap
    assert progress_model.score(d, True) - progress_model.score(d, False) == progress_model.success_bonus


def test_terminal_density_is_the_demonstrations_final_states(progress_model):
    finals = np.array([d[-1] for d in _demos()])
    np.testing.assert_allclose(progress_model.terminal_mean, finals.mean(axis=0))
    np.testing.assert_allclose(progress_model.terminal_covariance, np.cov(finals.T))


def test_progress_model_round_trips_and_an_old_model_is_refused_for_progress(progress_model, tmp_path):
    progress_model.save(tmp_path / "m.json")
    again = LfdObjective.load(tmp_path / "m.json")
    d = _stuck_at(7.0)
    assert again.progress and again.score(d, False) == pytest.approx(progress_model.score(d, False), abs=1e-9)
    old = json.loads((tmp_path / "m.json").read_text())
    for k in ("terminal_mean", "terminal_covariance", "mean_length"):
        old.pop(k)
    (tmp_path / "old.json").write_text(json.dumps(old))
    with pytest.raises(ValueError, match="no terminal-state density"):
        LfdObjective.load(tmp_path / "old.json")


# ---------------------------------------------------------------------- presets
def test_presets_name_the_default_and_the_paper_configurations():
    default, paper = TrainingConfig.preset("default", task="round"), TrainingConfig.preset("paper", task="round")
    assert default == TrainingConfig(task="round")                         # the default is the default
    assert (paper.optimizer, paper.parameterisation, paper.progress) == ("gp", "linear", False)
    assert TrainingConfig.preset("default", task="round", progress=False).progress is False
    assert set(PRESETS) == {"default", "paper", "learner"}
    learner = TrainingConfig.preset("learner", task="round")        # the default's learner, no start (issue 35)
    assert dataclasses.replace(learner, initial_design="demonstrations", pairing="common") == default
    assert not learner.paired and not learner.paper_exits
    with pytest.raises(ValueError, match="unknown preset 'fast'"):
        TrainingConfig.preset("fast", task="round")
    with pytest.raises(ValueError, match="unknown optimizer 'cmaes'"):
        TrainingConfig(task="round", optimizer="cmaes")


@pytest.mark.parametrize("preset", ["default", "paper"])
def test_a_killed_training_resumes_to_the_same_proposals_with_either_preset(preset, tmp_path):
    cfg = TrainingConfig.preset(preset, task="round", objective="time", iterations=6, evaluation_trials=0,
                                initial_points=3)
    start = PrimitiveParams.mid_range() if cfg.initial_design == "demonstrations" else None
    Training(cfg, TimeObjective(), SyntheticTrials(), tmp_path / "ref", initial_params=start).run()
    with pytest.raises(KeyboardInterrupt):
        Training(cfg, TimeObjective(), SyntheticTrials(crash_at_call=5), tmp_path / "run", initial_params=start).run()
    Training(cfg, TimeObjective(), SyntheticTrials(), tmp_path / "run", initial_params=start).run()
    h, ref = (json.loads((tmp_path / d / "history.json").read_text()) for d in ("run", "ref"))
    assert [it["params"] for it in h["iterations"]] == [it["params"] for it in ref["iterations"]]
    if preset == "default":
        assert h["iterations"][0]["params"] == pytest.approx(start.as_dict(), abs=1e-12)   # starts at the estimate
        assert all(PrimitiveParams(it["params"]).search_exit_depth <= PrimitiveParams(it["params"]).search_depth
                   for it in h["iterations"])


def test_model_selection_names_the_skill_by_the_gp_mean_and_evaluates_that_one(tmp_path):
    cfg = TrainingConfig(task="round", objective="time", iterations=8, evaluation_trials=2, initial_points=4,
                         initial_design="random", selection="model")
    Training(cfg, TimeObjective(), SyntheticTrials(), tmp_path).run()
    h = json.loads((tmp_path / "history.json").read_text())
    ev = json.loads((tmp_path / "evaluation.json").read_text())
    sel = h["selected_iteration"]
    assert 1 <= sel <= 8 and ev["selected_iteration"] == sel and ev["selection"] == "model"
    assert ev["params"] == h["iterations"][sel - 1]["params"]
    assert PrimitiveParams.load(tmp_path / "best_params.yaml").as_dict() == pytest.approx(ev["params"])


def test_retest_iterations_rerun_the_incumbent_and_resume_to_the_same_runs(tmp_path):
    cfg = TrainingConfig(task="round", objective="time", iterations=8, evaluation_trials=0, initial_points=3,
                         initial_design="random", retest_iterations=3)
    Training(cfg, TimeObjective(), SyntheticTrials(), tmp_path / "ref").run()
    ref = json.loads((tmp_path / "ref" / "history.json").read_text())
    its = ref["iterations"]
    assert [it["retest_of"] for it in its[:5]] == [None] * 5
    for it in its[5:]:                       # a re-run of an earlier iterate, with new hole poses
        src = its[it["retest_of"] - 1]
        assert 1 <= it["retest_of"] < it["iteration"] and it["params"] == src["params"]
        assert {t["seed"] for t in it["trials"]}.isdisjoint(t["seed"] for t in src["trials"])
    with pytest.raises(KeyboardInterrupt):
        Training(cfg, TimeObjective(), SyntheticTrials(crash_at_call=7), tmp_path / "run").run()
    Training(cfg, TimeObjective(), SyntheticTrials(), tmp_path / "run").run()
    h = json.loads((tmp_path / "run" / "history.json").read_text())
    assert [(it["params"], it["retest_of"]) for it in h["iterations"]] == [(it["params"], it["retest_of"]) for it in its]
    with pytest.raises(ValueError, match="retest_iterations"):
        TrainingConfig(task="round", iterations=8, retest_iterations=8)
    with pytest.raises(ValueError, match="selection 'model'"):
        TrainingConfig.preset("paper", task="round", retest_iterations=2)


def _told(values, noise, seed=0):
    """A trust-region optimiser told 30 points around the centre of the cube as its proposals
    are (a few coordinates of the start moved at a time: every other one moves x, the axis the
    slope runs along, and 4 others), the first (the 'start') at u = 0.5 on every axis;
    objective = values(u) + noise."""
    rng = np.random.default_rng(seed)
    opt = TrustRegionOptimizer(Parameterisation(SearchSpace.table1(), "feasible"), seed=seed, initial_points=3)
    us = [np.full(len(NAMES), 0.5)]
    for k in range(29):
        u = np.full(len(NAMES), 0.5)
        moved = np.r_[0, rng.choice(np.arange(1, len(NAMES)), 4, replace=False)] if k % 2 else \
            rng.choice(len(NAMES), 5, replace=False)
        u[moved] += rng.uniform(-0.2, 0.2, 5)
        us.append(u)
    for u in us:
        p = opt.coords.from_unit(u)
        opt.tell(p, float(values(np.asarray(opt.coords.to_unit(p))) + noise * rng.normal()))
    return opt


def test_confident_selection_keeps_the_start_against_noise_and_leaves_it_for_a_clear_improvement():
    flat = _told(lambda u: 0.0, noise=1.0)
    assert flat.recommend_over(0) == 0                       # nothing beats the start: keep it
    assert flat.recommend() != 0                             # the best GP mean alone picks a lucky one
    slope = _told(lambda u: 30.0 * (u[0] - 0.5), noise=1.0)  # a clear, consistent improvement along x
    best = slope.recommend_over(0)
    assert best != 0 and slope.X[best][0] > 0.55
    assert slope.recommend_over(0, confidence=1e6) == 0      # unless the bar is out of reach


def test_confident_selection_is_the_default_and_names_the_start_when_trials_are_pure_noise(tmp_path):
    assert TrainingConfig(task="round").selection == "confident" == PRESETS["default"]["selection"]

    class CoinFlips:            # every parameter set succeeds with probability 1/2: nothing to learn
        def __call__(self, jobs):
            from primlafd_ros.core.learning.training_loop import TrialOutcome
            return [TrialOutcome(success=bool(j.seed % 2), duration_s=10.0 if j.seed % 2 else 20.0,
                                 termination="seated" if j.seed % 2 else "time_limit") for j in jobs]

    # fresh poses: the confident rule; the default's common poses: the verified rule (core.pairing)
    for pairing, rule in (("fresh", "confident"), ("common", "verified")):
        cfg = TrainingConfig(task="round", objective="time", iterations=12, evaluation_trials=2, initial_points=4,
                             pairing=pairing)
        out = tmp_path / pairing
        Training(cfg, TimeObjective(), CoinFlips(), out, initial_params=PrimitiveParams.mid_range()).run()
        h = json.loads((out / "history.json").read_text())
        ev = json.loads((out / "evaluation.json").read_text())
        assert h["selected_iteration"] == 1 == ev["selected_iteration"] and ev["selection"] == rule
        assert ev["params"] == pytest.approx(PrimitiveParams.mid_range().as_dict())
    with pytest.raises(ValueError, match="selection 'confident' needs optimizer 'trust_region'"):
        TrainingConfig(task="round", optimizer="gp", initial_design="random")


def test_the_train_commands_last_lines_say_what_learning_gained(tmp_path):
    """From evaluation.json: the start and the learned skill, seated / N and the median time to
    seat each, and their ratio; the start itself as the skill says so; no start: nothing."""
    from primlafd_ros.cli.learn import learning_gained

    def trials(spec):
        return [{"seed": k, "success": ok, "duration_s": d} for k, (ok, d) in enumerate(spec)]
    ev = {"selected_iteration": 23, "successes": 3, "trials": trials([(True, 5.0), (True, 6.0), (True, 7.0)]),
          "seated_time_s_median": 6.0,
          "start": {"successes": 2, "trials": trials([(True, 8.0), (False, 20.0), (True, 9.0)]),
                    "seated_time_s_median": 8.5}}
    path = tmp_path / "evaluation.json"
    path.write_text(json.dumps(ev))
    g = learning_gained(path)
    assert g["text"] == ("start: 2/3 seated, median time to seat 8.5 s; "
                         "learned: 3/3 seated, median time to seat 6.0 s (x0.71)")
    assert g["time_ratio"] == pytest.approx(6.0 / 8.5)
    path.write_text(json.dumps({**ev, "selected_iteration": 1}))
    assert learning_gained(path)["text"].endswith("; learned = the start")
    path.write_text(json.dumps({k: v for k, v in ev.items() if k != "start"}))
    assert learning_gained(path) is None and learning_gained(tmp_path / "none.json") is None


@pytest.mark.parametrize("preset", ["paper", "learner"])
def test_the_train_command_runs_the_paper_and_learner_presets_as_they_are_named(tmp_path, preset):
    """`primlafd train --preset paper|learner` from the command line (2 x 1 trials, the Time
    objective: no demonstrations needed): the history records the preset's parts, fresh poses
    (neither pairs), and the paper's trials move Table 1 alone (the extension, speeds included, 0)."""
    import subprocess
    import sys
    out = tmp_path / preset
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "train", "--task", "round", "--preset", preset,
                        "--objective", "time", "--iterations", "2", "--trials", "1", "--eval-trials", "1",
                        "--time-limit", "4", "--out", str(out), "--quiet", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["preset"] == preset and summary["state"] == "finished" and summary["iterations"] == 2
    h = json.loads((out / "history.json").read_text())
    want = {**PRESETS[preset]}
    assert {k: h["config"][k] for k in want} == want
    assert "start_iterations" not in h                                         # fresh poses: no pool
    seeds = [t["seed"] for it in h["iterations"] for t in it["trials"]]
    assert len(set(seeds)) == 2
    from primlafd_ros.core.params import EXTENSION_NAMES
    for it in h["iterations"]:
        extension = [it["params"].get(n, 0.0) for n in EXTENSION_NAMES]
        assert (all(v == 0.0 for v in extension)) == (preset == "paper"), it["params"]
    assert "gained" not in summary                                              # no demonstration start to compare
