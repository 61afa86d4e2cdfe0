"""Bayesian optimisation of the primitive parameters (paper §3.3, experiment §4.2).

* :class:`BayesianOptimizer` — ask/tell over scikit-optimize's ``Optimizer`` (a GP, Expected
  Improvement), on the unit cube of a :class:`SearchSpace`: every parameter is mapped linearly to
  [0, 1] of its box, so a GP length scale (bounded to [0.01, 100]) is a fraction of each box
  whatever the parameter's unit. The kernel is a Matern 5/2 with *one* length scale shared by the
  21 dimensions (``kernel="isotropic"``, the default) plus a fitted noise term: with <= 40 points
  the 21 length scales of skopt's default ARD kernel (``kernel="ard"``) cannot be identified, the
  fit drives most of them to their bounds and EI then proposes corners of the box. On a 21-D
  sphere with 30 evaluations (test_bo.py) ARD did no better than random search (best 1.23-1.60
  vs random 1.04-1.30, 4 seeds) while the isotropic kernel reached 0.38-0.60. It *maximises* J:
  skopt minimises, so it is told -J.
* :class:`Training` — N iterations x T trials: an iteration's objective is the mean J over its T
  trials, each on a freshly sampled hole pose (:mod:`.seeds`); the learned skill is chosen by
  ``selection`` (the paper's: the iterate with the best J; the default: the demonstration start
  unless the GP is sure an iterate beats it, :meth:`.TrustRegionOptimizer.recommend_over`), then
  evaluated on fresh poses. The trials themselves are run by a callable
  (in-process or over the node graph), so this loop is the same for both. The history is JSON,
  written atomically after every iteration; a run resumes from it with no trial lost or repeated
  (an interrupted iteration is run again from its start, its trials were never recorded).
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from primlafd_ros.core.params import NAMES, TABLE_1_NAMES, PrimitiveParams
from primlafd_ros.core.parameterisation import PARAMETERISATIONS, Parameterisation
from primlafd_ros.core.search_space import SearchSpace
from primlafd_ros.core.trust_region import TrustRegionOptimizer
from primlafd_ros.core.seeds import check_run_seed, evaluation_seeds, training_seed

OBJECTIVES = ("lfd", "time")
OPTIMIZERS = ("trust_region", "gp")

#: named learning configurations: ``default`` is the product's, ``paper`` the paper-faithful one
PRESETS = {
    "default": {"optimizer": "trust_region", "parameterisation": "feasible", "progress": True,
                "initial_design": "demonstrations", "selection": "confident", "primitives": "guided"},
    "paper": {"optimizer": "gp", "parameterisation": "linear", "progress": False, "initial_design": "random",
              "selection": "best_objective", "primitives": "paper"},
}
#: which primitives a configuration learns: ``guided`` (the 21 of Table 1 and the extension: the
#: search that feels for the opening, the insertion the torque aligns) or ``paper`` (eq. 4-7, Table 1)
PRIMITIVES = {"guided": NAMES, "paper": TABLE_1_NAMES}
SELECTIONS = ("confident", "model", "best_objective")
INITIAL_DESIGNS = ("demonstrations", "random")


class TrainingError(RuntimeError):
    """Training cannot go on (a node stopped answering and did not come back, bad output dir...)."""


class BayesianOptimizer:
    """``ask() -> PrimitiveParams``, ``tell(params, objective)``; maximises the objective.
    ``parameterisation`` is how its unit cube maps onto the box (:mod:`.parameterisation`)."""

    KERNELS = ("isotropic", "ard")

    def __init__(self, space: SearchSpace, seed: int = 0, initial_points: int = 10, acq_func: str = "EI",
                 kernel: str = "isotropic", parameterisation: str = "linear", names=TABLE_1_NAMES):
        from skopt import Optimizer
        from skopt.space import Real
        if kernel not in self.KERNELS:
            raise ValueError(f"unknown kernel {kernel!r}; use one of {', '.join(self.KERNELS)}")
        self.space = space
        self.coords = Parameterisation(space, parameterisation, names)
        self._opt = Optimizer([Real(0.0, 1.0, name=n) for n in self.coords.names], base_estimator=_gp(kernel, seed),
                              acq_func=acq_func, n_initial_points=int(initial_points), random_state=int(seed))
        self.told = 0

    def ask(self) -> PrimitiveParams:
        return self.coords.from_unit(self._opt.ask())

    def tell(self, params: PrimitiveParams, objective: float) -> None:
        if not math.isfinite(objective):
            raise ValueError(f"objective must be finite, got {objective}")
        self._opt.tell(self.coords.to_unit(params), -float(objective))
        self.told += 1


def make_optimizer(config: "TrainingConfig", space: SearchSpace, initial_params: PrimitiveParams | None = None):
    """The ask/tell optimiser a training configuration names (``initial_params``: the centre of
    a demonstration-informed initial design)."""
    if config.optimizer == "gp":
        return BayesianOptimizer(space, config.seed, config.initial_points, kernel=config.kernel,
                                 parameterisation=config.parameterisation, names=config.learned_names)
    if config.initial_design == "demonstrations" and initial_params is None:
        raise TrainingError("initial_design 'demonstrations' needs the parameters read off the demonstrations")
    return TrustRegionOptimizer(Parameterisation(space, config.parameterisation, config.learned_names), config.seed,
                                config.initial_points, length_init=config.region,
                                perturbed_dims=config.perturbed_dims,
                                initial_centre=initial_params if config.initial_design == "demonstrations" else None)


def _gp(kernel: str, seed: int):
    if kernel == "ard":
        return "GP"                      # skopt's own: Matern 5/2 with one length scale per dimension
    from skopt.learning import GaussianProcessRegressor
    from skopt.learning.gaussian_process.kernels import ConstantKernel, Matern
    k = ConstantKernel(1.0, (0.01, 1000.0)) * Matern(length_scale=1.0, length_scale_bounds=(0.01, 100.0), nu=2.5)
    return GaussianProcessRegressor(kernel=k, normalize_y=True, noise="gaussian", n_restarts_optimizer=2,
                                    random_state=int(seed))


@dataclass(frozen=True)
class TrainingConfig:
    task: str
    objective: str = "lfd"
    iterations: int = 40
    trials_per_iteration: int = 2
    seed: int = 0
    evaluation_trials: int = 20
    initial_points: int = 10
    episode_time_limit: float = 20.0      # s of sim time per trial
    kernel: str = "isotropic"             # the GP's kernel (BayesianOptimizer.KERNELS)
    optimizer: str = "trust_region"       # OPTIMIZERS: trust-region BO, or skopt's global GP-EI (paper)
    parameterisation: str = "feasible"    # core.parameterisation: feasible (warped) or linear (paper)
    progress: bool = True                 # LfD progress terms (core.objectives); off in the paper
    initial_design: str = "demonstrations"  # start at parameters read off the demos (core.demo_prior), or random
    selection: str = "confident"          # the skill: the start unless the GP is sure an iterate beats it,
                                          # the iterate of best GP mean ("model"), or of best J (paper)
    region: float = 0.4                   # trust region: initial side in the unit cube (core.trust_region)
    perturbed_dims: float = 5.0           # trust region: coordinates moved per candidate, on average
    retest_iterations: int = 0            # the last N iterations re-run the incumbent (best GP mean) instead of asking
    primitives: str = "guided"            # PRIMITIVES: guided (Table 1 + extension) or paper (eq. 4-7, Table 1)

    @classmethod
    def preset(cls, name: str, **overrides) -> "TrainingConfig":
        """A configuration from a named preset (:data:`PRESETS`), any field overridden."""
        if name not in PRESETS:
            raise ValueError(f"unknown preset {name!r}; use one of {', '.join(PRESETS)}")
        return cls(**{**PRESETS[name], **overrides})

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {self.objective!r}; use one of {', '.join(OBJECTIVES)}")
        for name in ("iterations", "trials_per_iteration"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not isinstance(self.evaluation_trials, int) or self.evaluation_trials < 0:
            raise ValueError(f"evaluation_trials must be an integer >= 0, got {self.evaluation_trials!r}")
        if not isinstance(self.initial_points, int) or self.initial_points < 1:
            raise ValueError(f"initial_points must be a positive integer, got {self.initial_points!r}")
        if not (math.isfinite(self.episode_time_limit) and self.episode_time_limit > 0):
            raise ValueError(f"episode_time_limit must be positive, got {self.episode_time_limit!r}")
        if self.kernel not in BayesianOptimizer.KERNELS:
            raise ValueError(f"unknown kernel {self.kernel!r}; use one of {', '.join(BayesianOptimizer.KERNELS)}")
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"unknown optimizer {self.optimizer!r}; use one of {', '.join(OPTIMIZERS)}")
        if self.parameterisation not in PARAMETERISATIONS:
            raise ValueError(f"unknown parameterisation {self.parameterisation!r}; "
                             f"use one of {', '.join(PARAMETERISATIONS)}")
        if self.initial_design not in INITIAL_DESIGNS:
            raise ValueError(f"unknown initial_design {self.initial_design!r}; use one of {', '.join(INITIAL_DESIGNS)}")
        if self.initial_design == "demonstrations" and self.optimizer != "trust_region":
            raise ValueError("initial_design 'demonstrations' needs optimizer 'trust_region' "
                             "(skopt's GP-EI draws its own random initial points)")
        if not (0 < self.region <= 1.6) or not (1 <= self.perturbed_dims <= 21):
            raise ValueError(f"region must be in (0, 1.6] and perturbed_dims in [1, 21], got "
                             f"{self.region!r}, {self.perturbed_dims!r}")
        if self.selection not in SELECTIONS:
            raise ValueError(f"unknown selection {self.selection!r}; use one of {', '.join(SELECTIONS)}")
        if self.selection in ("model", "confident") and self.optimizer != "trust_region":
            raise ValueError(f"selection {self.selection!r} needs optimizer 'trust_region'")
        r = self.retest_iterations
        if isinstance(r, bool) or not isinstance(r, int) or not 0 <= r < self.iterations:
            raise ValueError(f"retest_iterations must be an integer in [0, iterations), got {r!r}")
        if r and self.selection == "best_objective":
            raise ValueError("retest_iterations needs selection 'model' or 'confident' (the incumbent is the best GP mean)")
        if not isinstance(self.progress, bool):
            raise ValueError(f"progress must be true or false, got {self.progress!r}")
        if self.primitives not in PRIMITIVES:
            raise ValueError(f"unknown primitives {self.primitives!r}; use one of {', '.join(PRIMITIVES)}")
        check_run_seed(self.seed)
        training_seed(self.seed, self.iterations, self.trials_per_iteration - 1, self.trials_per_iteration)

    @property
    def learned_names(self) -> tuple:
        """The parameters the optimiser moves (the others stay 0: :mod:`.params`)."""
        return PRIMITIVES[self.primitives]

    def identity(self) -> dict:
        """What a resumed run must share with the run it continues (iterations may grow)."""
        d = asdict(self)
        d.pop("iterations")
        d.pop("evaluation_trials")
        return d


@dataclass
class TrialJob:
    params: PrimitiveParams
    seed: int
    bag: str                 # relative to the run directory


@dataclass
class TrialOutcome:
    success: bool
    duration_s: float
    termination: str
    states: np.ndarray | None = field(default=None, repr=False)   # 10 Hz states for the objective
    failed_attempts: list = field(default_factory=list)             # [{reason}] of attempts retried
    wall_s: float = 0.0
    audit: dict = field(default_factory=dict)    # a real cell's trial: who judged it, the ground truth if any, ...


#: run_trials(jobs) -> outcomes, one per job, in order
TrialRunner = Callable[[Sequence[TrialJob]], Sequence[TrialOutcome]]


def ensure_writable(directory: str | Path) -> Path:
    """Create the run directory if needed; TrainingError if it cannot be written."""
    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise TrainingError(f"output directory {out} is not writable: {exc.strerror or exc}") from None
    return out


def _write_json(path: Path, doc: dict) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    os.replace(tmp, path)


class Training:
    """The loop of §4.2; ``run()`` returns the summary and leaves in ``out_dir``:
    ``history.json``, ``best_params.yaml``, ``evaluation.json`` and the runner's bags."""

    def __init__(self, config: TrainingConfig, objective, run_trials: TrialRunner, out_dir: str | Path,
                 space: SearchSpace | None = None, progress: Callable[[dict], None] | None = None,
                 should_stop: Callable[[], bool] | None = None, provenance: dict | None = None,
                 initial_params: PrimitiveParams | None = None, hole=None):
        self.config, self.objective, self.run_trials = config, objective, run_trials
        self.initial_params = initial_params
        self.hole = hole            # the task's hole outline: a finished run writes OUT/skill.yaml
        self.space = space or SearchSpace.table1()
        self.out = Path(out_dir)
        self.progress = progress or (lambda event: None)
        self.should_stop = should_stop or (lambda: False)
        self.provenance = provenance or {}
        self.history_path = self.out / "history.json"

    # ------------------------------------------------------------------ history
    def _new_history(self) -> dict:
        return {"config": asdict(self.config), "search_space": self.space.as_dict(),
                "search_space_source": self.space.source, "provenance": self.provenance,
                "initial_params": None if self.initial_params is None else self.initial_params.as_dict(),
                "iterations": [], "first_success_iteration": None, "best_iteration": None,
                "best_objective": None, "status": "running", "wall_s": 0.0}

    def _load_history(self) -> dict:
        ensure_writable(self.out)
        if not self.history_path.exists():
            return self._new_history()
        try:
            h = json.loads(self.history_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise TrainingError(f"cannot resume from {self.history_path}: {exc}") from None
        # a history from before the extension of Table 1 ran the paper's primitives on the 21
        old = TrainingConfig(**{"primitives": "paper", **h["config"]}).identity()
        space_now = self.space.as_dict()
        if set(h["search_space"]) == set(TABLE_1_NAMES):
            space_now = {n: space_now[n] for n in TABLE_1_NAMES}
        if old != self.config.identity() or h["search_space"] != space_now:
            diff = {k: (old.get(k), v) for k, v in self.config.identity().items() if old.get(k) != v}
            raise TrainingError(f"{self.out} holds a training of another configuration "
                                f"({diff or 'search space differs'}): use another output directory")
        now = None if self.initial_params is None else self.initial_params.as_dict()
        if h.get("initial_params") != now:
            raise TrainingError(f"{self.out} was started from other initial parameters (other demonstrations?): "
                                "use another output directory")
        h["config"] = asdict(self.config)
        return h

    def _save(self, h: dict) -> None:
        _write_json(self.history_path, h)

    # ------------------------------------------------------------------ the loop
    def run(self) -> dict:
        cfg = self.config
        t_start = time.perf_counter()
        h = self._load_history()
        wall_before = float(h.get("wall_s", 0.0))
        opt = make_optimizer(cfg, self.space, self.initial_params)
        for it in h["iterations"]:                       # replay: same optimiser state as before
            if it.get("retest_of") is None:
                opt.ask()
            opt.tell(PrimitiveParams(it["params"]), it["objective"])
        h["status"] = "running"
        while len(h["iterations"]) < cfg.iterations:
            if self.should_stop():
                h["status"] = "cancelled"
                break
            i = len(h["iterations"]) + 1
            retest_of = None
            if i > cfg.iterations - cfg.retest_iterations:
                # re-run the incumbent: its repeats average the trial noise out of the GP mean that
                # names the skill; a lucky incumbent drops and the next best gets re-run
                retest_of = opt.recommend() + 1
                params = PrimitiveParams(h["iterations"][retest_of - 1]["params"])
            else:
                params = opt.ask()
            t_it = time.perf_counter()
            jobs = [TrialJob(params, training_seed(cfg.seed, i, t, cfg.trials_per_iteration),
                             f"bags/iter_{i:03d}_trial_{t + 1}.mcap") for t in range(cfg.trials_per_iteration)]
            outcomes = self.run_trials(jobs)
            trials = [self._trial_record(j, o) for j, o in zip(jobs, outcomes)]
            j_mean = float(np.mean([t["objective"] for t in trials]))
            opt.tell(params, j_mean)
            if h["best_objective"] is None or j_mean > h["best_objective"]:
                h["best_objective"], h["best_iteration"] = j_mean, i
            if h["first_success_iteration"] is None and any(t["success"] for t in trials):
                h["first_success_iteration"] = i
            h["iterations"].append({"iteration": i, "params": params.as_dict(), "trials": trials,
                                    "objective": j_mean, "successes": sum(t["success"] for t in trials),
                                    "retest_of": retest_of,
                                    "best_objective": h["best_objective"], "best_iteration": h["best_iteration"],
                                    "wall_s": round(time.perf_counter() - t_it, 3)})
            h["wall_s"] = round(wall_before + time.perf_counter() - t_start, 3)
            self._save(h)
            self.progress(self._event(h, "training"))
        if h["status"] == "running" and h["iterations"]:
            if cfg.selection == "confident":
                # against the demonstration start (iteration 1); with no start nothing can beat the
                # best GP mean by a margin, so that is the skill
                start = self.initial_params is not None and cfg.initial_design == "demonstrations"
                h["selected_iteration"] = (opt.recommend_over(0) if start else opt.recommend()) + 1
            elif cfg.selection == "model":
                h["selected_iteration"] = opt.recommend() + 1
            else:
                h["selected_iteration"] = h["best_iteration"]
            best = PrimitiveParams(h["iterations"][h["selected_iteration"] - 1]["params"])
            best.save(self.out / "best_params.yaml")
            if not self.should_stop():
                h["evaluation"] = self._evaluate(best, h)
                h["status"] = "finished"
                if self.hole is not None:
                    self._write_skill(best, h)
            else:
                h["status"] = "cancelled"
        h["wall_s"] = round(wall_before + time.perf_counter() - t_start, 3)
        self._save(h)
        event = self._event(h, h["status"])
        self.progress(event)
        return event

    def _write_skill(self, best: PrimitiveParams, h: dict) -> None:
        from primlafd_ros.core.transfer import SKILL_FILE, Skill
        Skill(task=self.config.task, hole=self.hole, params=best, objective=self.config.objective,
              eval_success_rate=h["evaluation"]["success_rate"],
              provenance={"run": str(self.out.resolve()), "selected_iteration": h["selected_iteration"],
                          "first_success_iteration": h["first_success_iteration"],
                          "search_space": self.space.source, "config": asdict(self.config)}
              ).save(self.out / SKILL_FILE)

    def _trial_record(self, job: TrialJob, o: TrialOutcome) -> dict:
        j = float(self.objective.score_trial(o.success, o.duration_s, o.states))
        if not math.isfinite(j):
            raise TrainingError(f"objective of trial seed {job.seed} is not finite ({j})")
        return {"seed": job.seed, "success": bool(o.success), "duration_s": round(float(o.duration_s), 4),
                "termination": o.termination, "objective": j, "bag": job.bag,
                "steps": None if o.states is None else int(len(o.states)),
                "failed_attempts": list(o.failed_attempts), "wall_s": round(o.wall_s, 3),
                **({"audit": dict(o.audit)} if o.audit else {})}

    def _evaluate(self, best: PrimitiveParams, h: dict) -> dict:
        cfg = self.config
        path = self.out / "evaluation.json"
        seeds = evaluation_seeds(cfg.seed, cfg.evaluation_trials)
        if path.exists():
            done = json.loads(path.read_text())
            if done.get("seeds") == seeds and done.get("params") == best.as_dict():
                return _evaluation_summary(done)
        self.progress({**self._event(h, "evaluating"), "evaluation_trials": len(seeds)})
        jobs = [TrialJob(best, s, f"bags/eval_{k + 1:02d}.mcap") for k, s in enumerate(seeds)]
        outcomes = self.run_trials(jobs) if jobs else []
        trials = [self._trial_record(j, o) for j, o in zip(jobs, outcomes)]
        ok = [t for t in trials if t["success"]]
        doc = {"task": cfg.task, "best_iteration": h["best_iteration"], "selected_iteration": h["selected_iteration"],
               "selection": cfg.selection, "params": best.as_dict(), "seeds": seeds,
               "trials": trials, "successes": len(ok), "success_rate": len(ok) / len(trials) if trials else None,
               "mean_duration_s": float(np.mean([t["duration_s"] for t in ok])) if ok else None}
        _write_json(path, doc)
        return _evaluation_summary(doc)

    def _event(self, h: dict, state: str) -> dict:
        cfg, its = self.config, h["iterations"]
        done = len(its)
        per_trial = (sum(it["wall_s"] for it in its) / (done * cfg.trials_per_iteration)) if done else None
        remaining = (cfg.iterations - done) * cfg.trials_per_iteration + \
            (cfg.evaluation_trials if "evaluation" not in h else 0)
        ev = h.get("evaluation") or {}
        return {"state": state, "task": cfg.task, "objective": cfg.objective, "iteration": done,
                "iterations": cfg.iterations, "best_objective": h["best_objective"],
                "best_iteration": h["best_iteration"], "selected_iteration": h.get("selected_iteration"),
                "first_success_iteration": h["first_success_iteration"],
                "successes": sum(it["successes"] for it in its), "trials": done * cfg.trials_per_iteration,
                "eta_s": None if per_trial is None or state in ("finished", "cancelled") else round(per_trial * remaining, 1),
                "eval_success_rate": ev.get("success_rate"), "wall_s": h["wall_s"], "out": str(self.out)}


def _evaluation_summary(doc: dict) -> dict:
    return {"success_rate": doc["success_rate"], "successes": doc["successes"], "trials": len(doc["trials"])}
