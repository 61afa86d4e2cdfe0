"""The BO loop (core/learning/bo.py, core/learning/training_loop.py, core/learning/training_config.py), its search space and seeds, and in-process training."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from primlafd_ros.core.learning.bo import BayesianOptimizer

from primlafd_ros.core.learning.training_loop import Training, TrialOutcome

from primlafd_ros.core.learning.training_config import TrainingConfig, TrainingError
from primlafd_ros.core.learning.objectives import TimeObjective
from primlafd_ros.core.params import HIGH, LOW, NAMES, TABLE_1_NAMES, ParameterError, PrimitiveParams
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.core.learning.seeds import DEMONSTRATION_BASE, evaluation_seeds, training_seed


# ---------------------------------------------------------------------- the optimiser
def _sphere(u, optimum):
    return -float(np.sum((np.asarray(u) - optimum) ** 2))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_bo_beats_random_search_on_a_21d_function_with_a_known_optimum(seed):
    space = SearchSpace.table1()
    optimum = np.random.default_rng(100 + seed).uniform(0.2, 0.8, len(TABLE_1_NAMES))
    budget = 30
    opt = BayesianOptimizer(space, seed=seed, initial_points=10)
    best_bo = -np.inf
    for _ in range(budget):
        p = opt.ask()
        f = _sphere(opt.coords.to_unit(p), optimum)
        opt.tell(p, f)
        best_bo = max(best_bo, f)
    rng = np.random.default_rng(seed)
    best_random = max(_sphere(rng.uniform(size=len(TABLE_1_NAMES)), optimum) for _ in range(budget))
    assert best_bo > best_random + 0.2, (best_bo, best_random)


def test_unit_cube_mapping_is_linear_per_dimension_and_round_trips():
    space = SearchSpace.from_bounds({"search_amplitude_x": [0.002, 0.012], "insertion_stiffness_z": [100, 300]})
    p = space.from_unit([0.5] * len(NAMES))
    assert p.search_amplitude_x == pytest.approx(0.007) and p.insertion_stiffness_z == pytest.approx(200)
    assert p.contact_force_threshold == pytest.approx(5.5)            # unlisted: Table-1 range
    assert np.allclose(space.to_unit(space.from_unit(np.linspace(0, 1, len(NAMES)))), np.linspace(0, 1, len(NAMES)))


# ---------------------------------------------------------------------- search spaces
@pytest.mark.parametrize("bounds, words", [
    ({"search_amplitude_x": [0.01, 0.005]}, "min 0.01 > max 0.005"),
    ({"search_amplitude_q": [0, 1]}, "unknown parameter(s) search_amplitude_q"),
    ({"search_amplitude_x": [0, 0.5]}, "leaves its Table-1 range"),
    ({"search_amplitude_x": [0, float("nan")]}, "must be finite"),
    ({"search_amplitude_x": 3}, "must be [low, high]"),
])
def test_bad_search_spaces_are_refused_naming_the_problem(bounds, words):
    with pytest.raises(ParameterError, match=None) as exc:
        SearchSpace.from_bounds(bounds, "box.yaml")
    assert words in str(exc.value) and "box.yaml" in str(exc.value)


def test_zero_width_dimensions_are_widened_inside_table_1():
    space = SearchSpace.from_bounds({"search_exit_depth": [0.003, 0.003], "contact_displacement": [0.1, 0.1]})
    i, j = NAMES.index("search_exit_depth"), NAMES.index("contact_displacement")
    assert space.low[i] < 0.003 < space.high[i] and space.high[i] - space.low[i] == pytest.approx(0.0002)
    assert space.high[j] == pytest.approx(HIGH[j]) and space.low[j] < HIGH[j]
    assert all(lo < hi for lo, hi in zip(space.low, space.high))
    assert np.all(np.array(space.low) >= LOW) and np.all(np.array(space.high) <= HIGH)


def test_search_space_file_round_trip(tmp_path):
    f = tmp_path / "box.yaml"
    SearchSpace.from_bounds({"search_depth": [0.004, 0.01]}).save(f)
    assert SearchSpace.load(f).as_dict()["search_depth"] == [0.004, 0.01]
    (tmp_path / "bad.yaml").write_text("search_depth: [0.01, 0.004]\n")
    with pytest.raises(ParameterError, match="min"):
        SearchSpace.load(tmp_path / "bad.yaml")


# ---------------------------------------------------------------------- seeds
def test_training_evaluation_and_demonstration_seeds_never_overlap():
    train = {training_seed(s, i, t, 2) for s in range(3) for i in range(1, 41) for t in range(2)}
    evals = {x for s in range(3) for x in evaluation_seeds(s, 20)}
    demos = set(range(DEMONSTRATION_BASE, DEMONSTRATION_BASE + 100))
    assert len(train) == 240 and len(evals) == 60
    assert not train & evals and not train & demos and not evals & demos and not evals & set(range(20))


# ---------------------------------------------------------------------- the training loop
class SyntheticTrials:
    """A cheap trial: success where the search amplitude is large enough for the pose error."""

    def __init__(self, crash_at_call=None):
        self.calls, self.crash_at_call, self.seeds = 0, crash_at_call, []

    def __call__(self, jobs):
        self.calls += 1
        if self.calls == self.crash_at_call:
            raise KeyboardInterrupt("killed")
        out = []
        for j in jobs:
            self.seeds.append(j.seed)
            ok = j.params.search_amplitude_x > 0.005 + 0.004 * ((j.seed % 7) / 7)
            out.append(TrialOutcome(success=ok, duration_s=10.0 - 200 * j.params.search_amplitude_x if ok else 20.0,
                                    termination="seated" if ok else "time_limit"))
        return out


def _config(**kw):
    return TrainingConfig(**{"task": "round", "objective": "time", "iterations": 6, "trials_per_iteration": 2,
                             "evaluation_trials": 3, "initial_points": 3, "initial_design": "random",
                             "selection": "best_objective", **kw})


def test_training_records_each_iteration_and_picks_the_best_iterate(tmp_path):
    cfg = _config()
    summary = Training(cfg, TimeObjective(), SyntheticTrials(), tmp_path).run()
    h = json.loads((tmp_path / "history.json").read_text())
    assert [it["iteration"] for it in h["iterations"]] == list(range(1, 7))
    js = [it["objective"] for it in h["iterations"]]
    assert h["best_objective"] == max(js) and h["best_iteration"] == int(np.argmax(js)) + 1
    assert all(it["objective"] == pytest.approx(np.mean([t["objective"] for t in it["trials"]])) for it in h["iterations"])
    assert [it["best_objective"] for it in h["iterations"]] == list(np.maximum.accumulate(js))
    first = next((it["iteration"] for it in h["iterations"] if it["successes"]), None)
    assert h["first_success_iteration"] == first == summary["first_success_iteration"]
    best = PrimitiveParams.load(tmp_path / "best_params.yaml")
    assert best.as_dict() == pytest.approx(h["iterations"][h["best_iteration"] - 1]["params"])
    ev = json.loads((tmp_path / "evaluation.json").read_text())
    assert ev["seeds"] == evaluation_seeds(0, 3) and len(ev["trials"]) == 3 and h["status"] == "finished"


def test_a_killed_training_resumes_with_no_trial_lost_or_repeated(tmp_path):
    ref_dir, dir_ = tmp_path / "ref", tmp_path / "run"
    Training(_config(), TimeObjective(), SyntheticTrials(), ref_dir).run()
    crashing = SyntheticTrials(crash_at_call=4)          # dies during iteration 4
    with pytest.raises(KeyboardInterrupt):
        Training(_config(), TimeObjective(), crashing, dir_).run()
    assert len(json.loads((dir_ / "history.json").read_text())["iterations"]) == 3
    resumed = SyntheticTrials()
    Training(_config(), TimeObjective(), resumed, dir_).run()
    h, ref = (json.loads((d / "history.json").read_text()) for d in (dir_, ref_dir))
    seeds = [t["seed"] for it in h["iterations"] for t in it["trials"]]
    assert len(seeds) == len(set(seeds)) == 12
    assert seeds == [training_seed(0, i, t, 2) for i in range(1, 7) for t in range(2)]
    assert resumed.seeds[:2] == [training_seed(0, 4, 0, 2), training_seed(0, 4, 1, 2)]
    # the optimiser state was replayed: the resumed run proposes what the uninterrupted one did
    assert [it["params"] for it in h["iterations"]] == [it["params"] for it in ref["iterations"]]


def test_resuming_with_another_configuration_is_refused(tmp_path):
    Training(_config(iterations=2), TimeObjective(), SyntheticTrials(), tmp_path).run()
    with pytest.raises(TrainingError, match="another configuration"):
        Training(_config(task="triangle"), TimeObjective(), SyntheticTrials(), tmp_path).run()


def test_resuming_on_another_arm_is_refused(tmp_path):
    Training(_config(iterations=2), TimeObjective(), SyntheticTrials(), tmp_path,
             provenance={"robot": "/a/sim_assets/lrmate200id.yaml"}).run()
    with pytest.raises(TrainingError, match="arm 'lrmate200id.yaml', not 'ur5e.yaml'"):
        Training(_config(iterations=2), TimeObjective(), SyntheticTrials(), tmp_path,
                 provenance={"robot": "/b/ur5e.yaml"}).run()
    Training(_config(iterations=2), TimeObjective(), SyntheticTrials(), tmp_path,        # another checkout: same arm
             provenance={"robot": "/elsewhere/sim_assets/lrmate200id.yaml"}).run()


@pytest.mark.parametrize("kw, words", [({"iterations": 0}, "iterations must be a positive integer"),
                                       ({"objective": "speed"}, "unknown objective"),
                                       ({"seed": 1000}, "run seed"),
                                       ({"trials_per_iteration": -1}, "trials_per_iteration")])
def test_bad_training_configurations_are_refused(kw, words):
    with pytest.raises(ValueError, match=words):
        _config(**kw)


# ---------------------------------------------------------------------- in-process, real simulator
@pytest.mark.slow
def test_in_process_training_runs_real_episodes_and_scores_them_from_their_bags(tmp_path):
    from rosbags.highlevel import AnyReader
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "train", "--task", "rectangle", "--objective",
                        "lfd", "--iterations", "2", "--eval-trials", "2", "--time-limit", "4", "--workers", "2",
                        "--out", str(tmp_path), "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert {"first_success_iteration", "eval_success_rate", "best_objective", "wall_s"} <= set(out)
    assert "2/2" in r.stderr and "best J" in r.stderr                      # the progress bar
    h = json.loads((tmp_path / "history.json").read_text())
    assert len(list((tmp_path / "demos").glob("*.mcap"))) == 10
    from _reference import lfd_score
    from primlafd_ros.recording.ingestion import load_trajectory
    model = json.loads((tmp_path / "objective_model.json").read_text())
    for it in h["iterations"]:
        for t in it["trials"]:
            bag = tmp_path / t["bag"]
            with AnyReader([bag]) as reader:
                assert "/ee_pose" in {c.topic for c in reader.connections}
            # J is eq. 8 of the saved model on the bag's trajectory (computed independently, with scipy)
            assert t["objective"] == pytest.approx(lfd_score(model, load_trajectory(bag).states(), t["success"]),
                                                   rel=1e-9, abs=1e-7)
            assert t["duration_s"] <= 4.0 + 1e-6                 # --time-limit 4 ends every trial, seated or not
    assert out["best_objective"] == pytest.approx(max(it["objective"] for it in h["iterations"]))
    # the default design starts at the parameters read off the demonstrations; a skill file is left
    start = PrimitiveParams.load(tmp_path / "demo_params.yaml").as_dict()
    assert h["iterations"][0]["params"] == pytest.approx(start, abs=1e-12) and h["initial_params"] == start
    from primlafd_ros.core.learning.transfer import Skill
    skill = Skill.load(tmp_path / "skill.yaml")
    assert skill.task == "rectangle" and skill.eval_success_rate == out["eval_success_rate"]
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "plot", str(tmp_path), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    plots = json.loads(r.stdout)["plots"]
    assert len(plots) == 4 and all(open(p, "rb").read(8) == b"\x89PNG\r\n\x1a\n" for p in plots)
    assert sorted(Path(p).name for p in plots) == ["objective.png", "search_trace.png", "success.png", "time_to_seat.png"]


@pytest.mark.parametrize("args, words", [
    (["--task", "hexagon"], "unknown task"),
    (["--iterations", "0"], "iterations must be a positive integer"),
    (["--space", "{space}"], "min 0.02 > max 0.01"),
    (["--out", "{file}/run"], "not writable"),
])
def test_train_cli_bad_input_is_one_clear_line(tmp_path, args, words):
    (tmp_path / "space.yaml").write_text("search_depth: [0.02, 0.01]\n")
    (tmp_path / "file").write_text("")
    args = [a.format(space=tmp_path / "space.yaml", file=tmp_path / "file") for a in args]
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", "train", "--objective", "time", "--out",
                        str(tmp_path / "run"), *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr and words in r.stderr, r.stderr
