"""Training, in-process: the BO loop of ``core.bo`` with each trial an in-process episode in a
worker process (one per core), recorded to its bag (10 Hz topics) and scored from that bag, as
the ``optimizer`` node scores the bags ``bag_recorder`` writes. Also where the objective of a
run is made: Time, or LfD from a fitted model, a directory of demonstration bags, or (neither
given) demonstrations recorded for the run into ``OUT/demos``."""
from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Sequence

from .core.bo import TrainingConfig, TrialJob, TrialOutcome
from .core.objectives import LfdObjective, TimeObjective
from .core.params import PrimitiveParams

N_DEMONSTRATIONS = 10


def make_objective(config: TrainingConfig, out_dir: str | Path, model: str | None = None,
                   demos: str | None = None, record=None, tasks_file=None):
    """(objective, provenance). ``record(task, n, dir)`` records demonstrations when LfD has
    neither a model nor a directory of demonstrations."""
    if config.objective == "time":
        return TimeObjective(episode_limit=config.episode_time_limit), {"objective": "time"}
    out = Path(out_dir)
    if model:
        obj = LfdObjective.load(model)
        return obj, {"objective": "lfd", "model": str(model), "model_sha256": _sha(model)}
    from .ingestion import load_demonstrations
    if not demos:
        demos = out / "demos"
        if not sorted(demos.glob("*.mcap")):
            if record is None:
                from .demonstrations import record_demonstrations_in_process
                record_demonstrations_in_process(config.task, N_DEMONSTRATIONS, demos, tasks_file=tasks_file)
            else:
                record(config.task, N_DEMONSTRATIONS, demos)
    trajectories = load_demonstrations(demos)
    obj = LfdObjective().fit(trajectories)
    path = out / "objective_model.json"
    obj.save(path)
    return obj, {"objective": "lfd", "demonstrations": str(demos), "n_demonstrations": len(trajectories),
                 "model": str(path), "model_sha256": _sha(path)}


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def trial_outcome(bag_path: str | Path, success: bool, duration_s: float, termination: str, wall_s: float,
                  failed_attempts=()) -> TrialOutcome:
    """A trial's outcome with its 10 Hz states read back from its bag (both paths score this)."""
    from .ingestion import load_trajectory
    return TrialOutcome(success=bool(success), duration_s=float(duration_s), termination=termination,
                        states=load_trajectory(bag_path).states(), failed_attempts=list(failed_attempts),
                        wall_s=float(wall_s))


def _run_trial(job) -> TrialOutcome:
    from .episode import worker_runner
    from .ros.episode_bag import EpisodeBag
    task, tasks_file, time_limit, vector, seed, bag_path = job
    runner = worker_runner(tasks_file, time_limit)
    Path(bag_path).parent.mkdir(parents=True, exist_ok=True)
    bag = EpisodeBag(bag_path, runner.sim.joint_names, full_rate=False)
    t = time.perf_counter()
    try:
        r = runner.run(task, PrimitiveParams.from_vector(vector), seed, record=False, on_step=bag)
    finally:
        bag.close()
    return trial_outcome(bag_path, r.success, r.duration_s, r.termination, time.perf_counter() - t)


class InProcessTrials:
    """``run_trials(jobs)`` for :class:`core.bo.Training`: episodes in ``workers`` processes."""

    def __init__(self, task: str, run_dir: str | Path, time_limit: float, tasks_file=None, workers: int = 1):
        self.task, self.run_dir, self.time_limit = task, Path(run_dir), float(time_limit)
        self.tasks_file, self.workers = tasks_file, max(1, int(workers))
        self._pool = None

    def __call__(self, jobs: Sequence[TrialJob]) -> list[TrialOutcome]:
        work = [(self.task, self.tasks_file, self.time_limit, j.params.vector(), j.seed, str(self.run_dir / j.bag))
                for j in jobs]
        if self.workers == 1 or len(work) == 1:
            return [_run_trial(w) for w in work]
        if self._pool is None:
            import multiprocessing as mp
            self._pool = mp.get_context("spawn").Pool(self.workers)
        return self._pool.map(_run_trial, work, chunksize=1)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if exc[0] is not None and self._pool is not None:
            self._pool.terminate()
        self.close()


def train_in_process(config: TrainingConfig, out_dir: str | Path, space=None, model=None, demos=None,
                     workers: int = 1, tasks_file=None, progress=None) -> dict:
    from .core.bo import Training, ensure_writable
    from .core.tasks import TaskLibrary
    TaskLibrary.load(tasks_file)[config.task]           # unknown task: a clear error before any work
    out = ensure_writable(Path(out_dir).expanduser())
    t = time.perf_counter()
    objective, provenance = make_objective(config, out, model, demos, tasks_file=tasks_file)
    provenance["mode"] = "in-process"
    with InProcessTrials(config.task, out, config.episode_time_limit, tasks_file, workers) as trials:
        summary = Training(config, objective, trials, out, space, progress, provenance=provenance).run()
    summary["setup_s"] = round(time.perf_counter() - t - summary["wall_s"], 1)
    return summary
