"""The paper preset's primitives end only by the exit conditions of eq. 4-7 (issue 35): a move that
never feels eta holds its target to the time limit, and the trial's J (eq. 8) counts every state;
the default preset keeps its early exits (``no_contact``, ``alignment_timeout``)."""
from __future__ import annotations

import numpy as np
import pytest

from primlafd_ros.core.objectives import LfdObjective
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.primitives import FreeSpaceAlignment, MoveUntilContact, PolicyConfig, TaskObservation
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.training_config import TrainingConfig
from primlafd_ros.learning.training import _run_trial

EXPERT = PrimitiveParams.load(config_path("expert_params.yaml"), key="round")


def _obs(t, z, fz=0.0):
    return TaskObservation(t=t, position=np.array([0.0, 0.0, z]), rotation=np.eye(3), force=np.array([0.0, 0.0, fz]))


def test_the_presets_choose_the_exits():
    assert TrainingConfig.preset("paper", task="round").paper_exits
    assert not TrainingConfig.preset("default", task="round").paper_exits
    assert TrainingConfig.preset("default", task="round", primitives="paper").paper_exits   # eq. 4-7 exactly


@pytest.mark.parametrize("paper", [False, True])
def test_move_until_contact_and_alignment_exit_only_as_the_preset_says(paper):
    c = PolicyConfig(paper_exits=paper)
    move = MoveUntilContact(EXPERT.replace(contact_displacement=0.002), c)
    move.enter(_obs(0.0, 0.01))
    late = 0.002 / c.contact_speed + c.contact_settle + 5.0          # long after the trajectory's end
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
        return _run_trial(("round", None, limit, p.vector(), seed, str(tmp_path / f"{name}.mcap"), None, paper))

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
