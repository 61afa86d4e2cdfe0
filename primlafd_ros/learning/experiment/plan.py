"""The experiment's jobs: the demonstrations of each task, every (preset, run seed, method, task)
run, each after the jobs it needs (:func:`plan`)."""
from __future__ import annotations

from dataclasses import dataclass, field

from primlafd_ros.learning.experiment.config import TRANSFER, ExperimentConfig


@dataclass(frozen=True)
class Job:
    kind: str            # demos | learn | transfer
    task: str
    preset: str = ""
    method: str = ""
    seed: int = 0
    deps: tuple = field(default=(), compare=False)

    @property
    def key(self) -> str:
        if self.kind == "demos":
            return f"demos/{self.task}"
        return f"runs/{self.preset}/seed{self.seed}/{self.method}/{self.task}"


def plan(cfg: ExperimentConfig) -> list[Job]:
    """Every job of the experiment, each after the jobs it needs."""
    jobs = [Job("demos", t) for t in cfg.tasks]
    needs_demos = {t: (f"demos/{t}",) for t in cfg.tasks}
    for seed in cfg.seeds:            # seed by seed: an interrupted experiment holds whole seeds first
        for preset in cfg.presets:
            for m in (m for m in ("lfd", "time") if m in cfg.methods):
                jobs += [Job("learn", t, preset, m, seed, needs_demos[t]) for t in cfg.tasks]
        for preset in cfg.presets:
            for m in (m for m in TRANSFER if m in cfg.methods):
                for t in cfg.tasks:
                    lib = tuple(Job("learn", o, preset, "lfd", seed).key for o in cfg.tasks if o != t)
                    jobs.append(Job("transfer", t, preset, m, seed, needs_demos[t] + lib))
    return jobs
