"""The training loop of §4.2 (:class:`Training`): N iterations x T trials: an iteration's
objective is the mean J over its T trials, each on a freshly sampled hole pose (:mod:`.seeds`);
the learned skill is chosen by ``selection`` (the paper's: the iterate with the best J; with
fresh poses and a demonstration start: the start unless the GP is sure an iterate beats it,
:meth:`.TrustRegionOptimizer.recommend_over`) or, with the default's common poses, is a
candidate verified on every seat of the start's pool, else the start (:func:`.pairing.select`);
then it is evaluated on fresh poses. The trials
themselves are run by a callable (in-process or over the node graph), so this loop is the same
for both. The history is JSON, written atomically after every iteration; a run resumes from it
with no trial lost or repeated (an interrupted iteration is run again from its start, its
trials were never recorded).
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

from primlafd_ros.core.learning.bo import BayesianOptimizer
from primlafd_ros.core.learning.pairing import Pool, most_promising, records, select
from primlafd_ros.core.learning.parameterisation import Parameterisation
from primlafd_ros.core.params import TABLE_1_NAMES, PrimitiveParams
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.core.learning.seeds import evaluation_seeds, training_seed
from primlafd_ros.core.learning.skill_file import ROS_PARAMETERS_FILE, write_ros_parameters
from primlafd_ros.core.learning.training_config import TrainingConfig, TrainingError
from primlafd_ros.core.learning.transfer import SKILL_FILE, Skill
from primlafd_ros.core.learning.trust_region import TrustRegionOptimizer


def make_optimizer(config: TrainingConfig, space: SearchSpace, initial_params: PrimitiveParams | None = None):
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
    force_time_s: float | None = None            # s the contact force spent above 20 N (:func:`.pairing.time_above`)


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
        # (and one from before time to seat was paired, on the seats alone)
        old = TrainingConfig(**{"primitives": "paper", "pairing": "fresh", "paired_objective": "seats",
                                **h["config"]}).identity()
        space_now = self.space.as_dict()
        if set(h["search_space"]) == set(TABLE_1_NAMES):
            space_now = {n: space_now[n] for n in TABLE_1_NAMES}
        if old != self.config.identity() or h["search_space"] != space_now:
            diff = {k: (old.get(k), v) for k, v in self.config.identity().items() if old.get(k) != v}
            raise TrainingError(f"{self.out} holds a training of another configuration "
                                f"({diff or 'search space differs'}): use another output directory")
        then_arm, now_arm = (h.get("provenance") or {}).get("robot"), self.provenance.get("robot")
        if then_arm and now_arm and Path(then_arm).name != Path(now_arm).name:
            raise TrainingError(f"{self.out} holds a training on the arm {Path(then_arm).name!r}, not "
                                f"{Path(now_arm).name!r}: resume it with the robot it began with, or use another "
                                f"output directory")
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
            opt.tell(PrimitiveParams(it["params"]), it.get("told", it["objective"]))
        if cfg.paired:             # the pool and the race are sized when the run begins (iterations may grow)
            h.setdefault("start_iterations", cfg.start_iterations)
            h.setdefault("racing_iterations", cfg.racing_iterations)
        retests = h.get("racing_iterations", 0) or cfg.retest_iterations
        h["status"] = "running"
        while len(h["iterations"]) < cfg.iterations:
            if self.should_stop():
                h["status"] = "cancelled"
                break
            i = len(h["iterations"]) + 1
            retest_of = None
            if cfg.paired and not h.get("pool_closed") and i > h["start_iterations"]:
                # a pool where the start never failed shows nothing to learn from: it grows, up to
                # max_start_iterations, until the start fails once; then it is closed for good
                # (timed, the start's time to seat is there to learn from: closed at once)
                shown = cfg.timed or \
                    any(not t["success"] for it in h["iterations"][:h["start_iterations"]] for t in it["trials"])
                if not shown and i <= cfg.max_start_iterations:
                    h["start_iterations"] = i
                else:
                    h["pool_closed"] = True
            in_pool = cfg.paired and i <= h["start_iterations"]
            pool = Pool.from_history(h) if cfg.paired and not in_pool else None
            verify = None
            if pool is not None and i > cfg.iterations - retests:
                # verify the most promising candidate on the pool seats it has not met (:mod:`.pairing`)
                last = h["iterations"][-1]
                racing = cfg.timed and len(h["iterations"]) > cfg.iterations - retests
                verify = most_promising(records(h["iterations"], h["start_iterations"], pool, cfg.timed), pool,
                                        current=last.get("retest_of") if racing else None)
            if in_pool and i > 1:
                retest_of = 1                            # the start again, on the pool's next poses
                params = PrimitiveParams(h["iterations"][0]["params"])
            elif verify is not None:
                retest_of = verify.iteration
                params = PrimitiveParams(h["iterations"][retest_of - 1]["params"])
            elif i > cfg.iterations - retests and pool is None:
                # re-run the incumbent: its repeats average the trial noise out of the GP mean that
                # names the skill; a lucky incumbent drops and the next best gets re-run
                retest_of = opt.recommend() + 1
                params = PrimitiveParams(h["iterations"][retest_of - 1]["params"])
            else:
                params = opt.ask()             # (common pairing, nothing left to verify: the race asks on)
            t_it = time.perf_counter()
            paired = None
            if pool is not None:
                seeds, weights = pool.draw_seats(verify, cfg.trials_per_iteration) if verify is not None else \
                    pool.draw(i - h["start_iterations"] - 1, cfg.trials_per_iteration)
                paired = {"weights": weights, "start_objectives": [pool.objective[s] for s in seeds],
                          "start_successes": [pool.success[s] for s in seeds],
                          **({"start_durations": [pool.duration.get(s) for s in seeds]} if cfg.timed else {})}
            else:
                seeds = [training_seed(cfg.seed, i, t, cfg.trials_per_iteration)
                         for t in range(cfg.trials_per_iteration)]
            jobs = [TrialJob(params, seed, f"bags/iter_{i:03d}_trial_{t + 1}.mcap") for t, seed in enumerate(seeds)]
            outcomes = self.run_trials(jobs)
            trials = [self._trial_record(j, o) for j, o in zip(jobs, outcomes)]
            j_mean = float(np.mean([t["objective"] for t in trials]))
            told = j_mean
            if cfg.paired:
                told = 0.0 if in_pool else pool.difference(
                    seeds, [t["success"] for t in trials], weights,
                    *(([t["duration_s"] for t in trials], [t.get("force_time_s") for t in trials]) if cfg.timed else ()))
            opt.tell(params, told)
            if h["best_objective"] is None or j_mean > h["best_objective"]:
                h["best_objective"], h["best_iteration"] = j_mean, i
            if h["first_success_iteration"] is None and any(t["success"] for t in trials):
                h["first_success_iteration"] = i
            h["iterations"].append({"iteration": i, "params": params.as_dict(), "trials": trials,
                                    "objective": j_mean, "successes": sum(t["success"] for t in trials),
                                    "retest_of": retest_of,
                                    **({"told": told, "paired": paired} if cfg.paired else {}),
                                    "best_objective": h["best_objective"], "best_iteration": h["best_iteration"],
                                    "wall_s": round(time.perf_counter() - t_it, 3)})
            h["wall_s"] = round(wall_before + time.perf_counter() - t_start, 3)
            self._save(h)
            self.progress(self._event(h, "training"))
        if h["status"] == "running" and h["iterations"]:
            if cfg.paired and len(h["iterations"]) > h["start_iterations"]:
                pool = Pool.from_history(h)    # a verified candidate, else the start (:func:`.pairing.select`)
                recs = records(h["iterations"], h["start_iterations"], pool, cfg.timed)
                h["selected_iteration"], h["selection"] = select(recs, pool), "verified"
                h["verification"] = [r.summary(pool) for r in recs.values() if r.gains(pool)]
            elif cfg.selection == "confident":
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
        Skill(task=self.config.task, hole=self.hole, params=best, objective=self.config.objective,
              eval_success_rate=h["evaluation"]["success_rate"],
              provenance={"run": str(self.out.resolve()), "selected_iteration": h["selected_iteration"],
                          "first_success_iteration": h["first_success_iteration"],
                          "search_space": self.space.source, "config": asdict(self.config),
                          **({"robot": self.provenance["robot"]} if self.provenance.get("robot") else {})}
              ).save(self.out / SKILL_FILE)
        write_ros_parameters(self.out / ROS_PARAMETERS_FILE, best, self.config.task,   # --params-file
                             self.config.policy())

    def _trial_record(self, job: TrialJob, o: TrialOutcome) -> dict:
        j = float(self.objective.score_trial(o.success, o.duration_s, o.states))
        if not math.isfinite(j):
            raise TrainingError(f"objective of trial seed {job.seed} is not finite ({j})")
        return {"seed": job.seed, "success": bool(o.success), "duration_s": round(float(o.duration_s), 4),
                "termination": o.termination,
                "force_time_s": None if o.force_time_s is None else round(float(o.force_time_s), 4), "objective": j, "bag": job.bag,
                "steps": None if o.states is None else int(len(o.states)),
                "failed_attempts": list(o.failed_attempts), "wall_s": round(o.wall_s, 3),
                **({"audit": dict(o.audit)} if o.audit else {})}

    def _evaluate(self, best: PrimitiveParams, h: dict) -> dict:
        """The skill on fresh poses; with a demonstration start that is not the skill, the start
        too on the same poses (what learning gained: seats and time to seat, the main job's last lines)."""
        cfg = self.config
        path = self.out / "evaluation.json"
        seeds = evaluation_seeds(cfg.seed, cfg.evaluation_trials)
        start = PrimitiveParams(h["iterations"][0]["params"]) if cfg.initial_design == "demonstrations" else None
        if path.exists():
            done = json.loads(path.read_text())
            if done.get("seeds") == seeds and done.get("params") == best.as_dict() and \
                    (start is None or "start" in done):
                return _evaluation_summary(done)
        self.progress({**self._event(h, "evaluating"), "evaluation_trials": len(seeds)})
        trials = self._run_on(best, seeds, "eval")
        doc = {"task": cfg.task, "best_iteration": h["best_iteration"], "selected_iteration": h["selected_iteration"],
               "selection": h.get("selection", cfg.selection), "params": best.as_dict(), "seeds": seeds,
               "trials": trials, **_seats(trials)}
        if start is not None:
            start_trials = trials if h["selected_iteration"] == 1 else self._run_on(start, seeds, "eval_start")
            doc["start"] = {"iteration": 1, "params": start.as_dict(), "trials": start_trials, **_seats(start_trials)}
        _write_json(path, doc)
        return _evaluation_summary(doc)

    def _run_on(self, params: PrimitiveParams, seeds: list, prefix: str) -> list[dict]:
        jobs = [TrialJob(params, s, f"bags/{prefix}_{k + 1:02d}.mcap") for k, s in enumerate(seeds)]
        outcomes = self.run_trials(jobs) if jobs else []
        return [self._trial_record(j, o) for j, o in zip(jobs, outcomes)]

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


def _seats(trials: list[dict]) -> dict:
    """Seats, success rate, and the time to seat (median and mean over the seated trials) of evaluation trials."""
    ok = [t["duration_s"] for t in trials if t["success"]]
    return {"successes": len(ok), "success_rate": len(ok) / len(trials) if trials else None,
            "mean_duration_s": float(np.mean(ok)) if ok else None,
            "seated_time_s_median": float(np.median(ok)) if ok else None,
            "wrench_limit_ends": sum(str(t["termination"]).startswith("fault") for t in trials)}


def _evaluation_summary(doc: dict) -> dict:
    out = {"success_rate": doc["success_rate"], "successes": doc["successes"], "trials": len(doc["trials"]),
           "seated_time_s_median": doc.get("seated_time_s_median")}
    if doc.get("start") is not None:
        st = doc["start"]
        out["start"] = {"successes": st["successes"], "trials": len(st["trials"]),
                        "seated_time_s_median": st.get("seated_time_s_median")}
    return out
