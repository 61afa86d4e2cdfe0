"""The paper's experiment (§4), end to end: Time vs LfD vs NoSim vs Full on the task library.

``run_experiment(config, out)``:

1. records each task's demonstrations once (in-process, the simulated person), into
   ``OUT/demos/<task>``;
2. learns every task with ``Time`` and ``LfD`` (``iterations`` x ``trials_per_iteration``, then
   ``evaluation_trials`` fresh poses), for each preset and run seed;
3. leave-one-out transfer: each task again with ``NoSim`` (box of all other tasks' skills) and
   ``Full`` (box of the ``L`` most similar ones), the library being the LfD skills of the *other*
   tasks learned with the same preset and run seed;
4. writes ``table.md``, ``table.csv``, ``figure.png``, ``curves.png``, ``similarity.png``, the
   search traces of the learned skills and ``REPORT.md``, every number read back from the runs'
   own ``history.json``.

Every job is one ``train_in_process`` run (the objects the ROS nodes wrap) in its own directory
``OUT/runs/<preset>/seed<s>/<method>/<task>``; jobs run on an engine (:mod:`primlafd_ros.learning.engine`:
local processes, one per core, or Ray tasks on a cluster) as soon as what they need is there. A
job is finished when its ``result.json`` exists, so a rerun after an interruption redoes nothing
finished (and an interrupted run, or a Ray task retried after its worker died, resumes from its
history). With several run seeds, REPORT.md judges each claim over tasks x seeds (paired sign
test, bootstrap intervals: :mod:`primlafd_ros.core.significance`).
"""
from __future__ import annotations

import csv
import json
import math
import os
import statistics
import time
import traceback
from collections import Counter
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from primlafd_ros.core.significance import t_interval
from primlafd_ros.core.yamlio import read_yaml

LEARNING = ("time", "lfd")
TRANSFER = ("nosim", "full")
METHODS = LEARNING + TRANSFER
LABELS = {"time": "Time", "lfd": "LfD", "nosim": "NoSim", "full": "Full"}
RESULT_FILE = "result.json"


class ExperimentError(ValueError):
    """An experiment configuration that cannot run, or an output directory that does not match it."""


@dataclass(frozen=True)
class ExperimentConfig:
    tasks: tuple = ()                       # empty: every task of the library
    presets: tuple = ("paper", "default")
    methods: tuple = METHODS
    seeds: tuple = (0,)
    iterations: int = 40
    trials_per_iteration: int = 2
    evaluation_trials: int = 20
    demonstrations: int = 10
    L: int = 3
    workers: int = 0                        # 0: one process per core (local), every CPU (ray)
    tasks_file: str | None = None
    robot: str | None = None                # robot description file (DH YAML or URDF); none: the FANUC
    engine: str = "local"                   # local | ray (primlafd_ros.learning.engine)
    address: str | None = None              # ray: HOST:PORT of a running cluster; none: Ray on this machine

    @classmethod
    def load(cls, path: str | Path, **overrides) -> "ExperimentConfig":
        d = read_yaml(path, "experiment configuration", ExperimentError)
        if not isinstance(d, dict):
            raise ExperimentError(f"experiment configuration {path}: expected a mapping")
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ExperimentError(f"experiment configuration {path}: unknown key(s) {', '.join(unknown)}; "
                                  f"known: {', '.join(sorted(known))}")
        d = {**d, **{k: v for k, v in overrides.items() if v is not None}}
        if d.get("tasks") in ("all", None):
            d["tasks"] = ()
        for k in ("tasks", "presets", "methods", "seeds"):
            if k in d:
                v = d[k]
                d[k] = tuple(v) if isinstance(v, (list, tuple)) else (v,)
        for key in ("tasks_file", "robot"):      # the config's relative to the config file, the caller's to cwd
            if d.get(key) is not None:
                f = Path(d[key]).expanduser()
                d[key] = str(f.resolve() if f.is_absolute() or overrides.get(key) is not None
                             else (Path(path).parent / f).resolve())
        try:
            return cls(**d).validated()
        except TypeError as exc:
            raise ExperimentError(f"experiment configuration {path}: {exc}") from None

    def validated(self) -> "ExperimentConfig":
        from primlafd_ros.core.bo import PRESETS, TrainingConfig
        from primlafd_ros.core.tasks import TaskLibrary
        lib = TaskLibrary.load(self.tasks_file)
        tasks = tuple(self.tasks) or tuple(lib.names())
        for t in tasks:
            lib[t]                                   # TaskError names an unknown task
        if len(set(tasks)) != len(tasks):
            raise ExperimentError(f"tasks listed twice: {list(tasks)}")
        for p in self.presets:
            if p not in PRESETS:
                raise ExperimentError(f"unknown preset {p!r}; use {', '.join(PRESETS)}")
        for m in self.methods:
            if m not in METHODS:
                raise ExperimentError(f"unknown method {m!r}; use {', '.join(METHODS)}")
        if set(self.methods) & set(TRANSFER):
            if "lfd" not in self.methods:
                raise ExperimentError("NoSim and Full transfer the LfD skills of the other tasks: methods need 'lfd'")
            if not isinstance(self.L, int) or not 1 <= self.L <= len(tasks) - 1:
                raise ExperimentError(f"L = {self.L!r}: leave-one-out over {len(tasks)} tasks has "
                                      f"{len(tasks) - 1} other task(s) to transfer from")
        for name in ("iterations", "trials_per_iteration", "demonstrations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ExperimentError(f"{name} must be a positive integer, got {v!r}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 0:
            raise ExperimentError(f"workers must be an integer >= 0 (0: one per core), got {self.workers!r}")
        from primlafd_ros.learning.engine import ENGINES
        if self.engine not in ENGINES:
            raise ExperimentError(f"unknown engine {self.engine!r}; use {' or '.join(ENGINES)}")
        if self.address is not None and self.engine != "ray":
            raise ExperimentError(f"address {self.address!r} is for engine: ray")
        for s in self.seeds:
            for p in self.presets:           # every field a run will get is checked before any work
                TrainingConfig.preset(p, task=tasks[0], seed=s, iterations=self.iterations,
                                      trials_per_iteration=self.trials_per_iteration,
                                      evaluation_trials=self.evaluation_trials)
        return ExperimentConfig(**{**asdict(self), "tasks": tasks, "presets": tuple(self.presets),
                                   "methods": tuple(m for m in METHODS if m in self.methods),
                                   "seeds": tuple(self.seeds)})

    def as_dict(self) -> dict:
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    def identity(self) -> dict:
        """What a resumed experiment must share with the one it continues: not where it runs."""
        return {k: v for k, v in self.as_dict().items() if k not in RUN_WHERE}


#: how and where the jobs run: a rerun may change these (same results, same files)
RUN_WHERE = ("workers", "engine", "address")
#: configuration keys newer than some experiment directories (absent there: the default)
ADDED_KEYS = ("robot",)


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


def run_job(job: Job, cfg: ExperimentConfig, out: str) -> dict:
    """One job, in whichever process runs it; writes its ``result.json`` last."""
    out_dir = Path(out)
    job_dir = out_dir / job.key
    t0 = time.perf_counter()
    _note_attempt(job_dir)
    from primlafd_ros.core.bo import TrainingConfig
    from primlafd_ros.core.tasks import TaskLibrary
    from primlafd_ros.learning.training import train_in_process
    if job.kind == "demos":
        from primlafd_ros.recording.demonstrations import record_demonstrations_in_process
        have = sorted(job_dir.glob("*.mcap"))
        if len(have) < cfg.demonstrations:
            record_demonstrations_in_process(job.task, cfg.demonstrations, job_dir, tasks_file=cfg.tasks_file,
                                             robot=cfg.robot)
        result = {"demonstrations": len(sorted(job_dir.glob("*.mcap")))}
    else:
        space, extra = None, {}
        if job.kind == "transfer":
            from primlafd_ros.core.transfer import Skill, transferred_space
            skills = [Skill.load(out_dir / Job("learn", o, job.preset, "lfd", job.seed).key / "skill.yaml")
                      for o in cfg.tasks if o != job.task]
            hole = TaskLibrary.load(cfg.tasks_file)[job.task].hole
            space, chosen = transferred_space(job.method, hole, skills, cfg.L, exclude=job.task)
            extra = {"source_tasks": [s.task for s, _ in chosen], "distances": [round(d, 6) for _, d in chosen]}
        objective = "time" if job.method == "time" else "lfd"
        tc = TrainingConfig.preset(job.preset, task=job.task, objective=objective, seed=job.seed,
                                   iterations=cfg.iterations, trials_per_iteration=cfg.trials_per_iteration,
                                   evaluation_trials=cfg.evaluation_trials)
        s = train_in_process(tc, job_dir, space=space, demos=str(out_dir / "demos" / job.task), workers=1,
                             tasks_file=cfg.tasks_file, robot=cfg.robot)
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
    import socket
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
        from primlafd_ros.learning.engine import open_engine
        engine = own = open_engine(cfg.engine, cfg.address, cfg.workers)
    out.mkdir(parents=True, exist_ok=True)
    if not cfg_file.exists():
        cfg_file.write_text(json.dumps(cfg.identity(), indent=1))
    where = engine.describe() if engine is not None else "-"
    log(f"experiment: {len(jobs)} jobs, {len(done)} already finished, {len(todo)} to run on {where}; output {out}")
    t0 = time.perf_counter()
    failed: dict[str, str] = {}
    timing = _load_timing(out)
    finished_before = len(done)
    try:
        if todo:
            _schedule(engine, todo, done, failed, cfg, out, log, t0)
    finally:                 # the wall time of an interrupted session counts too
        wall = time.perf_counter() - t0
        if own is not None:
            own.close()
        timing["sessions"].append({"jobs_run": len(done) - finished_before, "wall_s": round(wall, 1),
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


def _load_timing(out: Path) -> dict:
    p = out / "timing.json"
    return json.loads(p.read_text()) if p.exists() else {"sessions": []}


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
    from concurrent.futures import FIRST_COMPLETED, wait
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


# ---------------------------------------------------------------------------------------------- results
@dataclass
class RunRow:
    """One run, as read from its own history.json."""
    preset: str
    method: str
    task: str
    seed: int
    first_success_iteration: int | None
    success_rate: float | None
    cumulative_successes: list     # after each iteration
    evaluation_terminations: dict  # how the learned skill's evaluation trials ended
    training_terminations: dict    # how the training trials ended


def read_rows(cfg: ExperimentConfig, out: Path) -> list[RunRow]:
    rows = []
    for j in plan(cfg):
        if j.kind == "demos":
            continue
        d = out / j.key
        h = json.loads((d / "history.json").read_text())
        its = h["iterations"]
        first = next((it["iteration"] for it in its if it["successes"] > 0), None)
        if first != h.get("first_success_iteration"):
            raise ExperimentError(f"{d}/history.json: first success {h.get('first_success_iteration')} "
                                  f"does not match its iterations ({first})")
        ev = h.get("evaluation") or {}
        cum = list(np.cumsum([it["successes"] for it in its]).astype(int).tolist())
        ev_file = d / "evaluation.json"
        ev_trials = json.loads(ev_file.read_text()).get("trials", []) if ev_file.exists() else []
        rows.append(RunRow(j.preset, j.method, j.task, j.seed, first, ev.get("success_rate"), cum,
                           _tally(t["termination"] for t in ev_trials),
                           _tally(t["termination"] for it in its for t in it["trials"])))
    return rows


def _tally(names) -> dict:
    """{name: count}, most frequent first."""
    return dict(Counter(names).most_common())


def _mean_std(xs):
    xs = [x for x in xs if x is not None]
    if not xs:
        return None, None
    return statistics.fmean(xs), (statistics.stdev(xs) if len(xs) > 1 else 0.0)


@dataclass
class Cell:
    preset: str
    method: str
    task: str
    firsts: list               # per seed, None: no success within the iterations
    rates: list                # per seed
    limit: int = 40            # the run's iterations

    @property
    def never(self) -> int:
        return sum(f is None for f in self.firsts)

    @property
    def counted_firsts(self) -> list:
        """Iterations to the first success per seed, a run without one counted as iterations + 1."""
        return [f if f is not None else self.limit + 1 for f in self.firsts]

    @property
    def first_for_ranking(self) -> float:
        """Mean of :attr:`counted_firsts`."""
        return statistics.fmean(self.counted_firsts)

    @property
    def rate_mean(self):
        return _mean_std(self.rates)[0]


def cells(cfg: ExperimentConfig, rows: list[RunRow]) -> dict:
    out = {}
    for p in cfg.presets:
        for m in cfg.methods:
            for t in cfg.tasks:
                rs = sorted((r for r in rows if (r.preset, r.method, r.task) == (p, m, t)), key=lambda r: r.seed)
                out[(p, m, t)] = Cell(p, m, t, [r.first_success_iteration for r in rs],
                                      [r.success_rate for r in rs], limit=cfg.iterations)
    return out


def _fmt_first(c: Cell) -> str:
    if c.never == len(c.firsts):
        return "★"
    m, s = _mean_std(c.firsts)
    txt = f"{m:.1f}" if len(c.firsts) > 1 else f"{m:.0f}"
    if len(c.firsts) > 1:
        txt += f" ± {s:.1f}"
    if c.never:
        txt += f" ({c.never}★)"
    return txt


def _fmt_rate(c: Cell) -> str:
    m, s = _mean_std(c.rates)
    if m is None:
        return "-"
    return f"{100 * m:.0f} %" + (f" ± {100 * s:.0f}" if len(c.rates) > 1 else "")


def _r(x, nd):
    return "" if x is None else round(x, nd)


def _fmt_interval(c: Cell) -> str:
    flo, fhi = t_interval(c.counted_firsts)
    rlo, rhi = t_interval(c.rates)
    f = "-" if flo is None else f"{max(1.0, flo):.0f}-{min(c.limit + 1.0, fhi):.0f}"
    r = "-" if rlo is None else f"{100 * max(0.0, rlo):.0f}-{100 * min(1.0, rhi):.0f} %"
    return f"{f} / {r}"


def write_table(cfg: ExperimentConfig, cs: dict, out: Path) -> tuple[str, str]:
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["preset", "method", "task", "seeds", "first_success_per_seed", "first_success_mean",
                    "first_success_std", "runs_without_success", "success_rate_per_seed", "success_rate_mean",
                    "success_rate_std", "first_success_ci95_low", "first_success_ci95_high",
                    "success_rate_ci95_low", "success_rate_ci95_high"])
        for (p, m, t), c in cs.items():
            fm, fs = _mean_std(c.firsts)
            rm, rsd = _mean_std(c.rates)
            flo, fhi = t_interval(c.counted_firsts)
            rlo, rhi = t_interval(c.rates)
            w.writerow([p, LABELS[m], t, " ".join(map(str, cfg.seeds)),
                        " ".join("*" if x is None else str(x) for x in c.firsts),
                        _r(fm, 2), _r(fs, 2), c.never,
                        " ".join("" if x is None else f"{x:.2f}" for x in c.rates),
                        _r(rm, 4), _r(rsd, 4), _r(flo, 2), _r(fhi, 2),
                        _r(None if rlo is None else max(0.0, rlo), 4), _r(None if rhi is None else min(1.0, rhi), 4)])
    lines = [f"# Prim-LAfD experiment: {len(cfg.tasks)} tasks, {cfg.iterations} iterations x "
             f"{cfg.trials_per_iteration} trials, skill evaluated on {cfg.evaluation_trials} fresh poses, "
             f"run seed(s) {', '.join(map(str, cfg.seeds))}", "",
             "Each cell: iterations to the first success (★: none within "
             f"{cfg.iterations}) / success rate of the learned skill; mean ± sd over seeds where there are several.", ""]
    for p in cfg.presets:
        lines += [f"## preset `{p}`", "", "| task | " + " | ".join(LABELS[m] for m in cfg.methods) + " |",
                  "|---|" + "---:|" * len(cfg.methods)]
        for t in cfg.tasks:
            lines.append(f"| {t} | " + " | ".join(f"{_fmt_first(cs[(p, m, t)])} / {_fmt_rate(cs[(p, m, t)])}"
                                                   for m in cfg.methods) + " |")
        med = []
        for m in cfg.methods:
            cc = [cs[(p, m, t)] for t in cfg.tasks]
            firsts = [f for c in cc for f in c.counted_firsts]
            rates = [r for c in cc for r in c.rates if r is not None]
            med.append(f"{statistics.median(firsts):.0f} / {100 * statistics.median(rates):.0f} %" if rates else "-")
        lines += ["| **median** | " + " | ".join(med) + " |", ""]
        if len(cfg.seeds) > 1:
            lines += [f"95 % interval over the {len(cfg.seeds)} seeds (Student t, {len(cfg.seeds) - 1} degrees of "
                      "freedom; success clipped to 0-100 %): iterations to the first success (none counted as "
                      f"{cfg.iterations + 1}) / success rate", "",
                      "| task | " + " | ".join(LABELS[m] for m in cfg.methods) + " |", "|---|" + "---:|" * len(cfg.methods)]
            for t in cfg.tasks:
                lines.append(f"| {t} | " + " | ".join(_fmt_interval(cs[(p, m, t)]) for m in cfg.methods) + " |")
            lines.append("")
    lines.append(f"(median over tasks and seeds; a run with no success counts as {cfg.iterations + 1} iterations)")
    md = "\n".join(lines) + "\n"
    (out / "table.md").write_text(md)
    return str(out / "table.md"), str(out / "table.csv")


# ---------------------------------------------------------------------------------------------- figures
def write_figure(cfg: ExperimentConfig, cs: dict, out: Path) -> str:
    """The paper's results figure: learning (Time, LfD) and generalisation (LfD, NoSim, Full),
    iterations to the first success above, success rate below; presets side by side (hatched:
    paper)."""
    from primlafd_ros.learning.plots import _pyplot
    plt = _pyplot()
    panels = [("learning", [m for m in ("time", "lfd") if m in cfg.methods]),
              ("generalisation", [m for m in ("lfd", "nosim", "full") if m in cfg.methods])]
    panels = [p for p in panels if p[1] and (p[0] == "learning" or set(p[1]) & set(TRANSFER))]
    colours = {"time": "tab:gray", "lfd": "tab:blue", "nosim": "tab:orange", "full": "tab:green"}
    fig, axes = plt.subplots(2, len(panels), figsize=(8 * len(panels), 8), squeeze=False)
    x = np.arange(len(cfg.tasks))
    for col, (title, methods) in enumerate(panels):
        bars = [(p, m) for m in methods for p in cfg.presets]
        width = 0.8 / len(bars)
        for b, (p, m) in enumerate(bars):
            off = (b - (len(bars) - 1) / 2) * width
            cc = [cs[(p, m, t)] for t in cfg.tasks]
            hatch = "//" if p == "paper" else None
            label = f"{LABELS[m]} ({p})"
            firsts = [c.first_for_ranking for c in cc]
            fsd = [(_mean_std(c.firsts)[1] or 0.0) for c in cc]
            ax = axes[0, col]
            ax.bar(x + off, firsts, width, yerr=fsd if len(cfg.seeds) > 1 else None, color=colours[m],
                   alpha=0.55 if p == "paper" else 0.95, hatch=hatch, edgecolor="k", lw=0.4, label=label)
            for xi, c in zip(x, cc):
                if c.never == len(c.firsts):
                    ax.text(xi + off, cfg.iterations + 1.5, "★", ha="center", fontsize=9)
            ax = axes[1, col]
            rates = [100 * (c.rate_mean or 0.0) for c in cc]
            rsd = [100 * (_mean_std(c.rates)[1] or 0.0) for c in cc]
            ax.bar(x + off, rates, width, yerr=rsd if len(cfg.seeds) > 1 else None, color=colours[m],
                   alpha=0.55 if p == "paper" else 0.95, hatch=hatch, edgecolor="k", lw=0.4, label=label)
        axes[0, col].set(title=f"{title}: iterations to the first success (★: none)",
                         ylim=(0, 1.45 * (cfg.iterations + 2)),    # room for the legend above the bars
                         ylabel="iterations")
        axes[1, col].set(title=f"{title}: success rate of the learned skill ({cfg.evaluation_trials} trials)",
                         ylim=(0, 105), ylabel="success, %")
        for r in (0, 1):
            axes[r, col].set_xticks(x, cfg.tasks, rotation=30, ha="right")
            axes[r, col].grid(axis="y", alpha=0.3)
        axes[0, col].legend(fontsize=7, ncol=len(methods), loc="upper center")
    fig.suptitle(f"Prim-LAfD experiment — run seed(s) {', '.join(map(str, cfg.seeds))}; hatched: preset paper")
    fig.tight_layout()
    path = out / "figure.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def write_curves(cfg: ExperimentConfig, rows: list[RunRow], out: Path) -> str:
    """Learning curves: training successes so far against iteration, mean over tasks and seeds."""
    from primlafd_ros.learning.plots import _pyplot
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(cfg.presets), figsize=(6.5 * len(cfg.presets), 4.5), squeeze=False)
    colours = {"time": "tab:gray", "lfd": "tab:blue", "nosim": "tab:orange", "full": "tab:green"}
    for ax, p in zip(axes[0], cfg.presets):
        for m in cfg.methods:
            curves = [r.cumulative_successes for r in rows if (r.preset, r.method) == (p, m)]
            if not curves:
                continue
            n = max(len(c) for c in curves)
            arr = np.array([c + [c[-1]] * (n - len(c)) for c in curves], dtype=float)
            it = np.arange(1, n + 1)
            style = {"time": "--", "lfd": "-", "nosim": ":", "full": "-."}[m]     # tells overlapping curves apart
            ax.plot(it, arr.mean(axis=0), style, color=colours[m], lw=1.8, label=LABELS[m])
            ax.fill_between(it, arr.min(axis=0), arr.max(axis=0), color=colours[m], alpha=0.12)
        ax.set(title=f"preset {p}: mean over tasks and seeds (band: min-max)",
               xlabel="iteration", ylabel=f"training successes so far ({cfg.trials_per_iteration} trials per iteration)")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    path = out / "curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def write_similarity(cfg: ExperimentConfig, out: Path) -> str:
    from primlafd_ros.core.similarity import distance_matrix
    from primlafd_ros.core.tasks import TaskLibrary
    from primlafd_ros.learning.plots import plot_similarity
    lib = TaskLibrary.load(cfg.tasks_file)
    holes = [lib[t].hole for t in cfg.tasks]
    return plot_similarity(list(cfg.tasks), holes, distance_matrix(holes), out / "similarity.png")


def write_traces(cfg: ExperimentConfig, out: Path) -> list[str]:
    """The search trace (Lissajous, eq. 6) of each learned LfD skill, first run seed, each preset."""
    from primlafd_ros.learning.plots import load_history, plot_search_trace
    paths = []
    tdir = out / "traces"
    tdir.mkdir(exist_ok=True)
    for p in cfg.presets:
        for t in cfg.tasks:
            run = out / Job("learn", t, p, "lfd", cfg.seeds[0]).key
            tmp = tdir / f"_{p}_{t}"
            tmp.mkdir(exist_ok=True)
            got = plot_search_trace(load_history(run), run, tmp, cfg.tasks_file)
            if got:
                dest = tdir / f"{p}_{t}.png"
                Path(got).replace(dest)
                paths.append(str(dest))
            tmp.rmdir()
    return paths


# ---------------------------------------------------------------------------------------------- report
COMPARABLE = 0.10       # "comparable success": within 10 percentage points
HOLDS, NOT_SHOWN, FAILS = "HOLDS", "NOT SHOWN", "DOES NOT HOLD"


def paired(cfg: ExperimentConfig, cs: dict, preset: str, a: str, b: str) -> dict:
    """Method ``a`` against ``b`` on every (task, seed) pair of one preset: for each metric the
    per-pair differences (positive: ``a`` better), the sign test, the mean difference and its
    bootstrap 95 % interval. Iterations to the first success: a run with none counts as
    iterations + 1; success rate: of the learned skill's evaluation trials."""
    from primlafd_ros.core.significance import bootstrap_interval, sign_test
    firsts, rates = [], []
    for t in cfg.tasks:
        ca, cb = cs[(preset, a, t)], cs[(preset, b, t)]
        firsts += [fb - fa for fa, fb in zip(ca.counted_firsts, cb.counted_firsts)]
        for ra, rb in zip(ca.rates, cb.rates):
            if ra is not None and rb is not None:
                rates.append(ra - rb)
    out = {}
    for name, d in (("first_success", firsts), ("success_rate", rates)):
        if d:
            out[name] = {"diffs": d, "test": sign_test(d), "mean": float(np.mean(d)),
                         "interval": bootstrap_interval(d)}
    return out


def _metric_text(name: str, m: dict) -> str:
    unit, scale = ("iterations fewer", 1) if name == "first_success" else ("points of success", 100)
    lo, hi = m["interval"]
    return (f"{'first success' if name == 'first_success' else 'success rate'}: {m['test'].describe()}; "
            f"mean {scale * m['mean']:+.1f} {unit} (95 % bootstrap {scale * lo:+.1f} .. {scale * hi:+.1f})")


def _beats(cfg, cs, preset, a, b, metrics, claim, need_all: bool) -> dict:
    """``a`` beats ``b``: HOLDS when the sign test (p < 0.05) favours ``a`` on every metric
    (``need_all``) or on at least one; DOES NOT HOLD when one favours ``b``; else NOT SHOWN."""
    pr = paired(cfg, cs, preset, a, b)
    v = {m: pr[m]["test"].verdict() for m in metrics if m in pr}
    if any(x == "worse" for x in v.values()):
        holds = FAILS
    elif v and (all(x == "better" for x in v.values()) if need_all else any(x == "better" for x in v.values())):
        holds = HOLDS
    else:
        holds = NOT_SHOWN
    rule = (f"paired sign test over tasks x seeds ({len(cfg.tasks)} x {len(cfg.seeds)} pairs), p < 0.05: "
            f"{LABELS[a]} significantly better in {'both metrics' if need_all else 'at least one metric'} "
            f"and significantly worse in none; significantly worse in one: does not hold; else not shown")
    return {"claim": claim, "rule": rule, "verdict": holds, "holds": holds == HOLDS,
            "evidence": "; ".join(_metric_text(m, pr[m]) for m in metrics if m in pr)}


def claims(cfg: ExperimentConfig, cs: dict, preset: str) -> list[dict]:
    """The paper's claims (§4), each judged over tasks x run seeds of one preset by a stated rule."""
    from primlafd_ros.core.significance import bootstrap_interval
    T = list(cfg.tasks)
    c = lambda m, t: cs[(preset, m, t)]  # noqa: E731
    res = []
    has = set(cfg.methods)
    n, runs = len(T), len(T) * len(cfg.seeds)
    if {"time", "lfd"} <= has:
        res.append(_beats(cfg, cs, preset, "lfd", "time", ("first_success", "success_rate"),
                          "LfD beats Time on almost all tasks in both metrics", need_all=True))
        never = [t for t in T if c("time", t).never == len(c("time", t).firsts)]
        some = [t for t in T if 0 < c("time", t).never < len(c("time", t).firsts)]
        res.append({"claim": "Time finds no success within the iterations on some tasks (paper: parallelogram, RJ45)",
                    "rule": "at least one task on which no Time run of any seed succeeded during training",
                    "verdict": HOLDS if never else FAILS, "holds": bool(never),
                    "evidence": f"Time never succeeded on: {', '.join(never) or 'none'}"
                                + (f"; on some seeds only: {', '.join(some)}" if some else "")})
        failed = [(t, s) for t in T for s, f in zip(cfg.seeds, c("lfd", t).firsts) if f is None]
        res.append({"claim": "LfD reaches a successful trial on all tasks",
                    "rule": "every LfD run (every task, every seed) has a successful training trial",
                    "verdict": HOLDS if not failed else FAILS, "holds": not failed,
                    "evidence": f"{runs - len(failed)} of {runs} runs"
                                + (f"; none on {', '.join(f'{t} (seed {s})' for t, s in failed)}" if failed else "")})
    if {"full", "lfd"} <= has:
        pr = paired(cfg, cs, preset, "full", "lfd")
        fewer = pr["first_success"]["test"].verdict()
        lo, hi = pr["success_rate"]["interval"] if "success_rate" in pr else (-math.inf, -math.inf)
        holds = (FAILS if fewer == "worse" or hi < -COMPARABLE else
                 HOLDS if fewer == "better" and lo > -COMPARABLE else NOT_SHOWN)
        res.append({"claim": "Full needs fewer iterations than LfD at comparable or better success",
                    "rule": "iterations: paired sign test over tasks x seeds favours Full (p < 0.05); success: the "
                            f"bootstrap 95 % interval of the mean difference Full - LfD lies above -{100 * COMPARABLE:.0f} "
                            "points. Does not hold: LfD significantly fewer, or the interval lies below "
                            f"-{100 * COMPARABLE:.0f}",
                    "verdict": holds, "holds": holds == HOLDS,
                    "evidence": "; ".join(_metric_text(m, pr[m]) for m in ("first_success", "success_rate") if m in pr)})
        firsts = [f for t in T for f in c("full", t).counted_firsts]
        med = float(np.median(firsts))
        mlo, mhi = bootstrap_interval(firsts, np.median)
        holds = HOLDS if mhi <= 10 else FAILS if mlo > 10 else NOT_SHOWN
        found = [f for f in firsts if f <= cfg.iterations]
        res.append({"claim": "Full adapts in as few as 15 iterations on average (target here: median <= 10)",
                    "rule": "median over tasks x seeds of Full's iterations to the first success (none: "
                            f"{cfg.iterations + 1}); holds when its bootstrap 95 % interval lies at or below 10, "
                            "does not hold when it lies above",
                    "verdict": holds, "holds": holds == HOLDS,
                    "evidence": f"median {med:.1f} (95 % bootstrap {mlo:.1f} .. {mhi:.1f}) over {len(firsts)} runs"
                                + (f", mean {statistics.fmean(found):.1f} over the {len(found)} that succeeded"
                                   if found else ", no run succeeded")})
    if {"full", "nosim"} <= has:
        res.append(_beats(cfg, cs, preset, "full", "nosim", ("first_success", "success_rate"),
                          "Full beats NoSim on all tasks", need_all=False))
    return res


def _merge(tallies) -> dict:
    return dict(sum((Counter(t) for t in tallies), Counter()).most_common())


def _share(t: dict) -> str:
    n = sum(t.values())
    return ", ".join(f"{k} {100 * v / n:.0f} %" for k, v in t.items()) + f" (of {n})" if n else "-"


def write_report(cfg: ExperimentConfig, cs: dict, rows: list[RunRow], out: Path) -> str:
    timing = _load_timing(out)
    wall = sum(s["wall_s"] for s in timing["sessions"])
    sessions = ", ".join(f"{s['jobs_run']} jobs in {s['wall_s']:.0f} s on {s['workers']} "
                         f"{'Ray CPUs' if s.get('engine') == 'ray' else 'processes'}" for s in timing["sessions"])
    lines = ["# Prim-LAfD experiment: does each claim of the paper hold here?", "",
             f"Configuration: {json.dumps(cfg.as_dict())}", "",
             f"Wall time: {wall:.0f} s over {len(timing['sessions'])} session(s) "
             f"({sessions}); "
             f"{os.cpu_count()} cores.", "",
             "Every number comes from the runs' own `history.json` (OUT/runs/<preset>/seed<s>/<method>/<task>/); "
             "the table is `table.md`, the figure `figure.png`. Seeds: training trials, evaluation poses and "
             "demonstrations are drawn from disjoint seed ranges (core/seeds.py).", ""]
    for p in cfg.presets:
        lines += [f"## preset `{p}`", ""]
        for r in claims(cfg, cs, p):
            lines += [f"- **{r['claim']}** — {r['verdict']} here. {r['evidence']}. (rule: {r['rule']})"]
        lines += ["", "How the trials ended (what a failing method gets wrong):", "",
                  "| method | training trials | the learned skills' evaluation trials |", "|---|---|---|"]
        for m in cfg.methods:
            rs = [r for r in rows if (r.preset, r.method) == (p, m)]
            lines.append(f"| {LABELS[m]} | {_share(_merge(r.training_terminations for r in rs))} | "
                         f"{_share(_merge(r.evaluation_terminations for r in rs))} |")
        lines.append("")
    lines += ["## How to read this", "",
              "- `paper` is the paper's method as written (skopt GP-EI over the Table-1 box, eq. 8 summed over the "
              "trajectory, random initial points, best-J skill); `default` is this package's learning "
              "configuration (trust region, demonstration start, feasible coordinates, progress terms, GP-mean "
              "skill). Both see the same demonstrations, hole poses and evaluation poses.",
              "- A claim that does not hold is a finding about this simulated cell and this implementation, "
              "not something tuned away: nothing is set per task.",
              "- Terminations: `seated` is a success; `no_contact` the move-until-contact primitive ran its "
              "displacement without touching; `time_limit` the episode's 20 s ran out (mostly still searching); "
              "others are named after the primitive that ended the episode (core/primitives.py).", ""]
    findings = out / "FINDINGS.md"
    if findings.exists():
        lines += ["## Findings (hand-written, from this run)", "", findings.read_text().strip(), ""]
    (out / "REPORT.md").write_text("\n".join(lines))
    return str(out / "REPORT.md")


def write_outputs(cfg: ExperimentConfig, out: Path) -> list[str]:
    rows = read_rows(cfg, out)
    cs = cells(cfg, rows)
    paths = list(write_table(cfg, cs, out))
    paths.append(write_figure(cfg, cs, out))
    paths.append(write_curves(cfg, rows, out))
    if len(cfg.tasks) > 1:
        paths.append(write_similarity(cfg, out))
    paths += write_traces(cfg, out)
    paths.append(write_report(cfg, cs, rows, out))
    return paths
