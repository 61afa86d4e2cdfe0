"""The LfD objective is dense where the time objective is sparse (paper §3.3), on real trials."""
from __future__ import annotations

import numpy as np
import pytest

from primlafd_ros.core.skills.demonstrator import Demonstrator
from primlafd_ros.core.learning.objectives import LfdObjective, TimeObjective
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.sim.episode import EpisodeRunner
from primlafd_ros.recording.ingestion import IngestionConfig, states
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.robot.pose_error import Perturbation
from primlafd_ros.sim.simulator import Simulator

TASK = "rectangle"
COLUMNS = IngestionConfig.load().state


def _states(result):
    t = result.trajectory
    return states(np.array(t.position), t.rotations(), COLUMNS)


class OffsetHole(Perturbation):
    """The hole exactly ``dx`` (m) from where the robot believes it is."""

    def __init__(self, dx: float):
        super().__init__()
        object.__setattr__(self, "dx", dx)

    def sample(self, seed):
        return np.array([self.dx, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def episodes():
    runner = EpisodeRunner()
    demos = [runner.run(TASK, None, 10_000 + i, skill=lambda info, hole, i=i: Demonstrator(info.task, hole, i))
             for i in range(12)]
    assert all(d.success for d in demos)
    # failed trials by construction: a search that can never exit (zeta > gamma) around the
    # believed hole, which is 1 mm or 15 mm from the real one
    expert = PrimitiveParams.load(config_path("expert_params.yaml"), key=TASK)
    stuck = expert.replace(search_depth=0.004, search_exit_depth=0.008,
                           search_amplitude_x=0.0005, search_amplitude_y=0.0005)
    trials = {}
    for dx in (0.001, 0.015):
        r = EpisodeRunner(Simulator(perturbation=OffsetHole(dx)))
        trials[dx] = [r.run(TASK, stuck, s) for s in (1, 2)]
    return demos, trials[0.001], trials[0.015]


@pytest.mark.slow
def test_failed_trial_near_the_hole_outscores_one_far_away_only_under_lfd(episodes):
    demos, near, far = episodes
    model = LfdObjective(n_components=25, reg_covar=0.3).fit([_states(d) for d in demos[:10]])
    time_j = TimeObjective()
    for n, f in zip(near, far):
        assert not n.success and not f.success
        d_near = np.hypot(*n.final_tip_in_hole[:2]) * 1e3
        d_far = np.hypot(*f.final_tip_in_hole[:2]) * 1e3
        assert d_near < 2.0 and d_far > 13.0, (d_near, d_far)
        assert len(n.trajectory) == len(f.trajectory), "same length: both run to the time limit"
        assert model.score(_states(n), False) > model.score(_states(f), False)
        assert time_j.score(False, n.duration_s) == time_j.score(False, f.duration_s)
    held_out = [model.score(_states(d), True) for d in demos[10:]]
    failed = [model.score(_states(t), False) for t in near + far]
    assert min(held_out) > max(failed)
