"""Training, in-process: the training loop of ``core.training_loop`` with each trial an in-process episode in a
worker process (one per core), recorded to its bag (10 Hz topics) and scored from that bag, as
the ``optimizer`` node scores the bags ``bag_recorder`` writes. Also where the objective of a
run is made: Time, or LfD from a fitted model, a directory of demonstration bags, or (neither
given) demonstrations recorded for the run into ``OUT/demos``."""
from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from primlafd_ros.core.learning.demo_prior import DemoSignals, estimate, in_nominal
from primlafd_ros.core.learning.objectives import LfdObjective, TimeObjective
from primlafd_ros.core.learning.pairing import time_above
from primlafd_ros.core.learning.parameterisation import Parameterisation
from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.primitives import PolicyConfig
from primlafd_ros.core.robot.description import RobotDescription, resolve_robot
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.learning.training_config import TrainingConfig
from primlafd_ros.core.learning.training_loop import Training, TrialJob, TrialOutcome, ensure_writable
from primlafd_ros.learning.engine import LocalEngine
from primlafd_ros.recording.demonstrations import N_DEMONSTRATIONS, ensure_demonstrations
from primlafd_ros.recording.episode_bag import EpisodeBag
from primlafd_ros.recording.ingestion import BagError, load_demonstrations, load_trajectory
from primlafd_ros.sim.episode import worker_runner


def make_objective(config: TrainingConfig, out_dir: str | Path, model: str | None = None,
                   demos: str | None = None, record=None, tasks_file=None,
                   robot: RobotDescription | None = None):
    """(objective, provenance, initial_params) of a run. The demonstrations (``demos``, or, when
    neither they nor a ``model`` are given, 10 recorded by ``record(task, n, dir)`` into
    OUT/demos) serve the LfD objective and the demonstration-informed initial design; the
    estimate is written to OUT/demo_params.yaml."""
    out = Path(out_dir)
    needs_demos = config.initial_design == "demonstrations" or (config.objective == "lfd" and not model)
    provenance: dict = {"objective": config.objective}
    trajectories = None
    if needs_demos:
        if not demos and model:
            raise ValueError("initial_design 'demonstrations' needs the demonstration bags (--demos DIR) as well "
                             "as the model, or --initial-design random")
        if not demos:
            demos = out / "demos"
            # ours to record: again (the same bags: the person and the seeds are fixed) if a
            # recording was cut short
            if record is None:
                ensure_demonstrations(config.task, N_DEMONSTRATIONS, demos, tasks_file=tasks_file, robot=robot)
            elif len(have := sorted(Path(demos).glob("*.mcap"))) < N_DEMONSTRATIONS:
                if not have:
                    record(config.task, N_DEMONSTRATIONS, demos)
                else:
                    raise ValueError(f"{demos} holds {len(have)} of {N_DEMONSTRATIONS} demonstrations (a recording "
                                     "cut short?): remove the folder to record them again, or pass --demos DIR")
        trajectories = load_demonstrations(demos)
        provenance.update({"demonstrations": str(demos), "n_demonstrations": len(trajectories)})
    initial = None
    if config.initial_design == "demonstrations":
        initial = demonstration_params(config, demos, out, tasks_file)
        provenance["initial_params"] = str(out / "demo_params.yaml")
    if config.objective == "time":
        return TimeObjective(episode_limit=config.episode_time_limit), provenance, initial
    if model:
        obj = LfdObjective.load(model).with_progress(config.progress)
        if config.progress and obj.terminal_mean is None:
            raise ValueError(f"objective model {model} has no terminal-state density (progress terms): refit it "
                             "with 'primlafd demos fit', or train with --no-progress")
        provenance.update({"model": str(model), "model_sha256": _sha(model)})
        return obj, provenance, initial
    obj = LfdObjective(progress=config.progress).fit(trajectories)
    path = out / "objective_model.json"
    obj.save(path)
    provenance.update({"model": str(path), "model_sha256": _sha(path)})
    return obj, provenance, initial


def demonstration_params(config: TrainingConfig, demos: str | Path, out: Path, tasks_file=None) -> PrimitiveParams:
    """The parameters read off the demonstration bags (core.demo_prior), saved to OUT."""
    nominal = TaskLibrary.load(tasks_file)[config.task].nominal_hole_pose.matrix()
    files = sorted(Path(demos).glob("*.mcap"))
    signals = []
    for f in files:
        t = load_trajectory(f, signals=True)
        signals.append(DemoSignals(t.position, t.force, t.target_position, t.stiffness,
                                   in_nominal(t.position, t.hole_pose, nominal), t.rotation, t.target_rotation,
                                   np.einsum("ji,jk,nkl->nil", nominal[:3, :3], t.hole_pose[:3, :3], t.rotation)))
    params, source = estimate(signals, Parameterisation(SearchSpace.table1(), config.parameterisation, config.learned_names),
                              [f.name for f in files], config.episode_time_limit)
    params.save(out / "demo_params.yaml")
    return params


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def trial_outcome(bag_path: str | Path, success: bool, duration_s: float, termination: str, wall_s: float,
                  failed_attempts=()) -> TrialOutcome:
    """A trial's outcome with its 10 Hz states and its seconds above the force limit
    (:func:`.core.learning.pairing.time_above`) read back from its bag (both paths score this;
    a bag without the wrench, target and stiffness topics: no force time)."""
    try:
        traj = load_trajectory(bag_path, signals=True)
        force_time = time_above(traj.time, traj.force)
    except BagError:
        traj, force_time = load_trajectory(bag_path), None
    return TrialOutcome(success=bool(success), duration_s=float(duration_s), termination=termination,
                        states=traj.states(), failed_attempts=list(failed_attempts),
                        wall_s=float(wall_s), force_time_s=force_time)


def _run_trial(job) -> TrialOutcome:
    task, tasks_file, policy, vector, seed, bag_path, robot = job
    runner = worker_runner(tasks_file, robot, policy)
    Path(bag_path).parent.mkdir(parents=True, exist_ok=True)
    bag = EpisodeBag(bag_path, runner.sim.joint_names, full_rate=False)
    t = time.perf_counter()
    try:
        r = runner.run(task, PrimitiveParams.from_vector(vector), seed, record=False, on_step=bag)
    finally:
        bag.close()
    return trial_outcome(bag_path, r.success, r.duration_s, r.termination, time.perf_counter() - t)


class InProcessTrials:
    """``run_trials(jobs)`` for :class:`core.training_loop.Training`: episodes in this process (``workers`` = 1),
    in ``workers`` local processes, or on the ``engine`` given (:mod:`primlafd_ros.learning.engine`)."""

    def __init__(self, task: str, run_dir: str | Path, policy: PolicyConfig, tasks_file=None, workers: int = 1,
                 engine=None, robot: RobotDescription | None = None):
        self.task, self.run_dir, self.policy = task, Path(run_dir), policy    # TrainingConfig.policy()
        self.tasks_file, self.workers, self.robot = tasks_file, max(1, int(workers)), robot
        self.engine, self._own = engine, None

    def __call__(self, jobs: Sequence[TrialJob]) -> list[TrialOutcome]:
        work = [(self.task, self.tasks_file, self.policy, j.params.vector(), j.seed, str(self.run_dir / j.bag),
                 self.robot) for j in jobs]
        engine = self.engine
        if engine is None:
            if self.workers == 1 or len(work) == 1:
                return [_run_trial(w) for w in work]
            if self._own is None:
                self._own = LocalEngine(self.workers)
            engine = self._own
        return engine.map(_run_trial, work)

    def close(self, cancel: bool = False) -> None:
        if self._own is not None:                 # an engine given by the caller is the caller's to close
            self._own.close(cancel)
            self._own = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *_):
        self.close(cancel=exc_type is not None)


def train_in_process(config: TrainingConfig, out_dir: str | Path, space=None, model=None, demos=None,
                     workers: int = 1, tasks_file=None, progress=None, engine=None,
                     robot: RobotDescription | None = None) -> dict:
    task = TaskLibrary.load(tasks_file)[config.task]    # unknown task: a clear error before any work
    out = ensure_writable(Path(out_dir).expanduser())
    t = time.perf_counter()
    objective, provenance, initial = make_objective(config, out, model, demos, tasks_file=tasks_file, robot=robot)
    provenance["mode"] = "in-process"
    provenance["robot"] = (robot or resolve_robot()).source
    with InProcessTrials(config.task, out, config.policy(), tasks_file, workers, engine, robot) as trials:
        summary = Training(config, objective, trials, out, space, progress, provenance=provenance,
                           initial_params=initial, hole=task.hole).run()
    summary["setup_s"] = round(time.perf_counter() - t - summary["wall_s"], 1)
    return summary
