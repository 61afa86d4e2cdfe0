"""The experiment's jobs run and scheduled on an engine (:func:`run_experiment`): each job one ``train_in_process`` run in its own directory, finished when its ``result.json``
exists, so a rerun redoes nothing finished."""
from __future__ import annotations

import json
import os
import socket
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import fields
from pathlib import Path

from primlafd_ros.core.robot.description import resolve_robot
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.learning.training_config import TrainingConfig
from primlafd_ros.core.learning.transfer import Skill, transfer
from primlafd_ros.learning.engine import open_engine
from primlafd_ros.learning.experiment.config import (
    ADDED_KEYS,
    RESULT_FILE,
    RUN_WHERE,
    ExperimentConfig,
    ExperimentError,
)
from primlafd_ros.learning.experiment.plan import Job, plan
from primlafd_ros.learning.experiment.report import write_outputs
from primlafd_ros.learning.experiment.results import load_timing
from primlafd_ros.learning.training import train_in_process
from primlafd_ros.recording.demonstrations import ensure_demonstrations


def run_job(job: Job, cfg: ExperimentConfig, out: str) -> dict:
    """One job, in whichever process runs it; writes its ``result.json`` last."""
    out_dir = Path(out)
    job_dir = out_dir / job.key
    t0 = time.perf_counter()
    _note_attempt(job_dir)
    robot = resolve_robot(cfg.robot)
    if job.kind == "demos":
        have = ensure_demonstrations(job.task, cfg.demonstrations, job_dir, tasks_file=cfg.tasks_file, robot=robot)
        result = {"demonstrations": len(have)}
    else:
        space, extra = None, {}
        if job.kind == "transfer":
            skills = [Skill.load(out_dir / Job("learn", o, job.preset, "lfd", job.seed).key / "skill.yaml")
                      for o in cfg.tasks if o != job.task]
            hole = TaskLibrary.load(cfg.tasks_file)[job.task].hole
            space, _, extra = transfer(job.method, hole, skills, cfg.L, exclude=job.task)
        objective = "time" if job.method == "time" else "lfd"
        tc = TrainingConfig.preset(job.preset, task=job.task, objective=objective, seed=job.seed,
                                   iterations=cfg.iterations, trials_per_iteration=cfg.trials_per_iteration,
                                   evaluation_trials=cfg.evaluation_trials)
        s = train_in_process(tc, job_dir, space=space, demos=str(out_dir / "demos" / job.task), workers=1,
                             tasks_file=cfg.tasks_file, robot=robot)
        if s["state"] != "finished":
            raise RuntimeError(f"{job.key}: training ended {s['state']!r}")
        result = {k: s.get(k) for k in ("first_success_iteration", "eval_success_rate", "successes", "trials")}
        result.update(extra)
    result.update({"job": job.key, "kind": job.kind, "task": job.task, "preset": job.preset,
                   "method": job.method, "seed": job.seed, "wall_s": round(time.perf_counter() - t0, 1),
                   "pid": os.getpid()})
    tmp = job_dir / (RESULT_FILE + ".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(job_dir / RESULT_FILE)
    return result


def _note_attempt(job_dir: Path) -> None:
    """``worker.json``: which process on which host runs the job, and how many times it was started
    (a retry after a lost worker counts up; the run resumes from its history)."""
    job_dir.mkdir(parents=True, exist_ok=True)
    p = job_dir / "worker.json"
    try:
        attempt = int(json.loads(p.read_text()).get("attempt", 0)) + 1
    except (OSError, ValueError, AttributeError):
        attempt = 1
    tmp = job_dir / "worker.json.tmp"
    tmp.write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "attempt": attempt,
                               "started": time.strftime("%Y-%m-%d %H:%M:%S")}))
    tmp.replace(p)


def _run_job_safely(job: Job, cfg: ExperimentConfig, out: str) -> dict:
    try:
        return run_job(job, cfg, out)
    except Exception as exc:                       # reported by the scheduler; the others go on
        return {"job": job.key, "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}


def is_done(out: Path, job: Job) -> bool:
    return (out / job.key / RESULT_FILE).is_file()


def run_experiment(cfg: ExperimentConfig, out: str | Path, log=print, engine=None) -> dict:
    """Run (or resume) the whole experiment on ``engine`` (default: the one ``cfg`` names); then
    write every output. Returns a summary."""
    out = Path(out).expanduser().resolve()
    cfg_file = out / "experiment.json"
    if cfg_file.exists():
        old = json.loads(cfg_file.read_text())
        # keys added since it was written (robot) hold their defaults there
        old = {**{f.name: f.default for f in fields(ExperimentConfig) if f.name in ADDED_KEYS},
               **{k: v for k, v in old.items() if k not in RUN_WHERE}}
        if old != cfg.identity():
            diff = {k: (old.get(k), v) for k, v in cfg.identity().items() if old.get(k) != v}
            raise ExperimentError(f"{out} holds an experiment with another configuration {diff}; "
                                  "use a new --out directory")
    jobs = plan(cfg)
    done = {j.key for j in jobs if is_done(out, j)}
    todo = [j for j in jobs if j.key not in done]
    own = None
    if engine is None and todo:          # an engine that cannot start: one error, nothing written
        engine = own = open_engine(cfg.engine, cfg.address, cfg.workers)
    out.mkdir(parents=True, exist_ok=True)
    if not cfg_file.exists():
        cfg_file.write_text(json.dumps(cfg.identity(), indent=1))
    where = engine.describe() if engine is not None else "-"
    log(f"experiment: {len(jobs)} jobs, {len(done)} already finished, {len(todo)} to run on {where}; output {out}")
    t0 = time.perf_counter()
    failed: dict[str, str] = {}
    timing = load_timing(out)
    finished_before = len(done)
    try:
        if todo:
            _schedule(engine, todo, done, failed, cfg, out, log, t0)
    finally:                 # the wall time of an interrupted sitting counts too
        wall = time.perf_counter() - t0
        if own is not None:
            own.close()
        if todo:         # a rerun with nothing left only rewrites the outputs: not a sitting
            timing["sittings"].append({"jobs_run": len(done) - finished_before, "wall_s": round(wall, 1),
                                       "workers": engine.slots if engine else cfg.workers or os.cpu_count() or 1,
                                       "engine": engine.name if engine else cfg.engine,
                                       "date": time.strftime("%Y-%m-%d %H:%M:%S")})
            (out / "timing.json").write_text(json.dumps(timing, indent=1))
    outputs = write_outputs(cfg, out) if not failed else []
    if failed:
        log(f"experiment: {len(failed)} job(s) failed or could not start; rerun the same command to retry them:")
        for k, why in failed.items():
            log(f"  {k}: {why}")
    return {"out": str(out), "jobs": len(jobs), "ran": len(done) - finished_before, "failed": failed,
            "wall_s": round(wall, 1), "outputs": outputs}


def _schedule(engine, todo, done, failed, cfg, out, log, t0) -> None:
    pending = list(todo)
    running = {}
    try:
        _drive(engine, pending, running, done, failed, cfg, out, log, t0)
    except BaseException:
        # Ctrl-C or a crash here: stop the workers now (their runs resume from their histories)
        engine.close(cancel=True)
        log(f"experiment: stopped with {len(running)} job(s) running; rerun the same command to resume")
        raise


def _drive(engine, pending, running, done, failed, cfg, out, log, t0) -> None:
    n_total, n_done = len(pending), 0
    while pending or running:
        for j in list(pending):
            if len(running) >= engine.slots:
                break
            if any(d in failed for d in j.deps):
                failed[j.key] = "needs " + ", ".join(d for d in j.deps if d in failed)
                pending.remove(j)
            elif all(d in done for d in j.deps):
                running[engine.submit(_run_job_safely, j, cfg, str(out))] = j
                pending.remove(j)
        if not running:
            for j in pending:
                failed[j.key] = "its inputs never finished"
            break
        finished, _ = wait(running, return_when=FIRST_COMPLETED)
        for f in finished:
            j = running.pop(f)
            try:
                r = f.result()
            except Exception as exc:           # the worker was lost more often than the engine retries
                r = {"job": j.key, "error": f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}",
                     "traceback": traceback.format_exc()}
            n_done += 1
            el = time.perf_counter() - t0
            if "error" in r:
                failed[j.key] = r["error"]
                (out / j.key).mkdir(parents=True, exist_ok=True)
                (out / j.key / "error.txt").write_text(r["traceback"])
                log(f"[{n_done}/{n_total} {el:6.0f} s] FAILED {j.key}: {r['error']}")
                continue
            done.add(j.key)
            what = (f"first success {r.get('first_success_iteration') or '*'}, "
                    f"skill {r['eval_success_rate']:.0%}" if j.kind != "demos" else
                    f"{r['demonstrations']} demonstrations")
            eta = el / n_done * (n_total - n_done)
            log(f"[{n_done}/{n_total} {el:6.0f} s, ~{eta:4.0f} s left] {j.key}: {what} ({r['wall_s']:.0f} s)")
