"""The paper preset's primitives end only by the exit conditions of eq. 4-7 (issue 35): a move that
never feels eta holds its target to the time limit, and the trial's J (eq. 8) counts every state;
the default preset keeps its early exits (``no_contact``, ``alignment_timeout``). A skill file
says which exits it was learned with; ``evaluate``, ``episode`` and the policy node use them, and
the graph runs a paper trial as the in-process path does."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from primlafd_ros.core.learning.objectives import LfdObjective
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.primitives import FreeSpaceAlignment, MoveUntilContact, PolicyConfig, TaskObservation
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.learning.skill_file import SkillFileError, check_exits, read_skill, write_ros_parameters
from primlafd_ros.core.learning.training_config import TrainingConfig, TrainingError
from primlafd_ros.learning.training import _run_trial

REPO = Path(__file__).resolve().parents[1]
EXPERT = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")


def _obs(t, z, fz=0.0):
    return TaskObservation(t=t, position=np.array([0.0, 0.0, z]), rotation=np.eye(3), force=np.array([0.0, 0.0, fz]))


def test_the_presets_choose_the_exits():
    assert TrainingConfig.preset("paper", task="round").paper_exits
    assert not TrainingConfig.preset("default", task="round").paper_exits
    assert TrainingConfig.preset("default", task="round", primitives="paper").paper_exits   # eq. 4-7 exactly
    assert TrainingConfig.preset("paper", task="round", episode_time_limit=8.0).policy() == \
        PolicyConfig(time_limit=8.0, paper_exits=True)


@pytest.mark.parametrize("paper", [False, True])
def test_move_until_contact_and_alignment_exit_only_as_the_preset_says(paper):
    c = PolicyConfig(paper_exits=paper)
    move = MoveUntilContact(EXPERT.replace(contact_displacement=0.002), c)
    move.enter(_obs(0.0, 0.01))
    late = 0.002 / c.speed("contact") + c.contact_settle + 5.0          # long after the trajectory's end
    assert move.exit(_obs(late, 0.008)) == (None if paper else "no_contact")
    assert np.allclose(move.target(_obs(late, 0.008))[0], [0.0, 0.0, 0.008])      # holds x_enter - delta
    assert move.exit(_obs(late, 0.008, fz=EXPERT.contact_force_threshold + 1)) == "contact"   # eq. 5's exit
    align = FreeSpaceAlignment(c)
    align.enter(_obs(0.0, 0.05))
    assert align.exit(_obs(c.alignment_timeout + 1.0, 0.05)) == (None if paper else "alignment_timeout")


@pytest.mark.slow
def test_in_physics_a_move_that_never_touches_runs_to_the_time_limit_and_j_counts_every_state(tmp_path):
    """Round, hand-check pose 3: delta = 2 mm from 10 mm above the plate never touches. Under the
    paper's exits the trial runs its 8 s and J = log p(xi) (eq. 8, the paper preset's objective)
    sums all 80 transitions; under the default's it ends ``no_contact`` early with fewer states."""
    params = EXPERT.replace(contact_displacement=0.002)
    limit = 8.0

    def trial(p, seed, paper, name):
        policy = PolicyConfig(time_limit=limit, paper_exits=paper)
        return _run_trial(("round", None, policy, p.vector(), seed, str(tmp_path / f"{name}.mcap"), None))

    paper = trial(params, 3, True, "paper")
    default = trial(params, 3, False, "default")
    print("paper", paper.termination, paper.duration_s, len(paper.states),
          "default", default.termination, default.duration_s, len(default.states))
    assert paper.termination == "time_limit" and paper.duration_s == pytest.approx(limit, abs=0.1 + 1e-9)
    assert not paper.success and len(paper.states) >= limit * PolicyConfig.rate
    assert default.termination == "no_contact" and default.duration_s < limit - 2.0
    assert len(default.states) < len(paper.states) - 20
    demos = [trial(EXPERT, s, True, f"expert{s}").states for s in (0, 1)]
    model = LfdObjective(progress=False, n_components=4).fit(demos)
    s = paper.states
    per_state = float(model.marginal_logpdf(s[:1])[0]) + float(model.conditional_logpdf(s[1:], s[:-1]).sum())
    assert model.score_trial(False, paper.duration_s, s) == pytest.approx(per_state)      # every state, summed
    assert model.score_trial(False, paper.duration_s, s[:len(default.states)]) != pytest.approx(per_state)


def _skill_yaml(tmp_path, primitives: str, limit: float = 20.0):
    """A skill.yaml as training writes it (its provenance holds the run's TrainingConfig)."""
    cfg = TrainingConfig.preset(primitives, task="round", episode_time_limit=limit)
    doc = {"task": "round", "hole": [[0.0, 0.0]], "params": EXPERT.as_dict(),
           "provenance": {"config": {"episode_time_limit": cfg.episode_time_limit, "primitives": cfg.primitives}}}
    path = tmp_path / f"skill_{primitives}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_a_skill_file_says_which_exits_it_was_learned_with(tmp_path):
    paper = read_skill(_skill_yaml(tmp_path, "paper", 8.0), "round")
    assert paper.policy == PolicyConfig(time_limit=8.0, paper_exits=True)
    assert read_skill(_skill_yaml(tmp_path, "default"), "round").policy == PolicyConfig()
    ros = read_skill(write_ros_parameters(tmp_path / "skill_params.yaml", EXPERT, "round", paper.policy), "round")
    assert ros.policy == paper.policy and ros.params == EXPERT             # the --params-file carries them
    flat = tmp_path / "best_params.yaml"
    EXPERT.save(flat)
    assert read_skill(flat, "round").policy is None                        # the file does not say
    check_exits(paper, PolicyConfig(paper_exits=True))
    with pytest.raises(SkillFileError, match="paper_exits:=true"):
        check_exits(paper, PolicyConfig())


@pytest.mark.slow
def test_evaluate_and_episode_run_a_paper_skill_with_its_exits(tmp_path):
    """``primlafd evaluate --params skill.yaml`` of a paper skill: the paper's exits and the
    skill's time limit (a never-touching skill runs to it), unless ``--exits`` says otherwise."""
    skill = _skill_yaml(tmp_path, "paper", 8.0)
    doc = yaml.safe_load(skill.read_text())
    doc["params"] = EXPERT.replace(contact_displacement=0.002).as_dict()
    skill.write_text(yaml.safe_dump(doc))

    def cli(*args):
        r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", *args, "--json"], capture_output=True,
                           text=True, cwd=REPO, timeout=300)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout.strip().splitlines()[-1])

    ev = cli("evaluate", "--task", "round", "--params", str(skill), "--seeds", "3", "--workers", "1")
    assert ev["exits"] == "paper" and ev["time_limit_s"] == 8.0 and ev["failures"] == {"3": "time_limit"}
    ep = cli("episode", "--task", "round", "--params", str(skill), "--seed", "3", "--exits", "default")
    assert ep["exits"] == "default" and ep["termination"] == "no_contact"


def test_over_the_graph_a_paper_trial_runs_to_its_limit_and_the_graph_refuses_other_exits(start_node, ros_client,
                                                                                         tmp_path):
    """``primitive_policy`` with ``paper_exits:=true``: the never-touching trial of the physics test
    above runs to its limit (4 s here) as in-process; the node refuses a skill learned with the default's exits, and
    the optimizer refuses to train the default's primitives on it, each naming ``paper_exits``."""
    import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)
    from primlafd_ros.ros.episode_client import run_episode_graph
    from primlafd_ros.ros.training_client import follow_training
    limit, params = 4.0, EXPERT.replace(contact_displacement=0.002)
    start_node("mujoco_bridge", task="round", seed=3, in_loop_controller=True)
    start_node("primitive_policy", task="round", use_sim_time=True, time_limit=limit, paper_exits=True)
    start_node("optimizer", task="round", objective="time", initial_design="random",   # the default preset: guided
               iterations=2, trials_per_iteration=1, evaluation_trials=1, output_dir=str(tmp_path / "run"))
    ros_client.wait_for_services(["/primitive_policy/execute", "/mujoco_bridge/reset", "/optimizer/start_training"],
                                 30)
    graph = run_episode_graph(ros_client, params, seed=3, timeout=180)
    here = _run_trial(("round", None, PolicyConfig(time_limit=limit, paper_exits=True), params.vector(), 3,
                       str(tmp_path / "here.mcap"), None))
    assert graph["termination"] == here.termination == "time_limit", graph
    assert graph["duration_s"] == pytest.approx(here.duration_s, abs=0.11)
    [res] = ros_client.set_parameters("primitive_policy", skill=str(_skill_yaml(tmp_path, "default")))
    assert not res.successful and "paper_exits:=false" in res.reason
    with pytest.raises(TrainingError, match="paper_exits"):
        follow_training(ros_client, timeout=60)
    assert not (tmp_path / "run" / "history.json").exists()               # refused before any trial


def test_a_trial_that_never_touched_is_classed_so_under_either_exits():
    """benchmarks/experiment_endings.py's measure of how the paper preset's skills end."""
    from primlafd_ros.learning.failures import classify
    aligned = {"name": "alignment", "reason": "aligned", "t_exit": 1.6}
    row = {"success": False, "final_tip_in_hole": [0.0, 0.0, 0.01]}
    held = [aligned, {"name": "contact", "reason": None, "t_exit": None}]              # the paper's exits
    ended = [aligned, {"name": "contact", "reason": "no_contact", "t_exit": 2.8}]      # the default's
    assert classify({**row, "termination": "time_limit", "primitives": held}) == "never_touched"
    assert classify({**row, "termination": "no_contact", "primitives": ended}) == "never_touched"
    touched = [aligned, {"name": "contact", "reason": "contact", "t_exit": 2.2},
               {"name": "search", "reason": None}]
    assert classify({**row, "termination": "time_limit", "primitives": touched}) == "never_engaged"
    assert classify({**row, "termination": "time_limit", "primitives": [{"name": "alignment", "reason": None}]}) == "time"


def test_the_training_endings_table_gives_lfd_log_p_per_state_only_for_the_summed_objective():
    """Eq. 8 summed ranks a full-length failure against a short success by how many states each
    has; the REPORT's per-state column takes that away: (J - B * success) / the 10 Hz states."""
    from primlafd_ros.learning.experiment.endings import log_p_per_state, training_table
    seated = {"class": "seated", "objective": -500.0, "success": True, "duration_s": 10.0}
    jammed = {"class": "jammed", "objective": -1400.0, "success": False, "duration_s": 20.0}
    assert log_p_per_state(seated) == pytest.approx(-6.0)           # (-500 - 100) / 100 states
    assert log_p_per_state(jammed) == pytest.approx(-7.0)           # -1400 / 200: J ranks it lower, per state it is close
    rows = [{"method": "lfd", "per_trial": [seated, jammed], "reproduced": True},
            {"method": "time", "per_trial": [{**jammed, "objective": -30.0}], "reproduced": True}]
    summed = training_table(rows, summed_lfd=True).splitlines()
    assert summed[2].startswith("| lfd | seated | 1 |") and summed[2].endswith("| -6.00 |")
    assert next(l for l in summed if l.startswith("| lfd | jammed")).endswith("| -7.00 |")
    assert next(l for l in summed if l.startswith("| time | jammed")).endswith("| – |")
    assert all(not l.endswith("-6.00 |") for l in training_table(rows).splitlines())   # progress J: no column value
