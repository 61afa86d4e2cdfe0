"""The experiment's configuration (``config/experiment.yaml``): tasks, methods, presets, run
seeds, budgets, where it runs; each key checked with a message naming it."""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.learning.training_config import PRESETS, TrainingConfig
from primlafd_ros.core.resources import read_yaml
from primlafd_ros.learning.engine import ENGINES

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
