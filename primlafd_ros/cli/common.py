"""What several commands share: parameter sets by name, seed lists, the engine, the training's
configuration from the command line."""
from __future__ import annotations

import os
from pathlib import Path

from primlafd_ros.core.params import ParameterError, PrimitiveParams
from primlafd_ros.core.resources import config_path
from primlafd_ros.core.training_config import OVERRIDABLE, TrainingConfig
from primlafd_ros.core.yamlio import read_yaml


def load_params(spec: str, task: str) -> PrimitiveParams:
    """``expert`` (config/expert_params.yaml, the task's entry), ``mid`` (Table-1 mid-range) or a
    file: one flat parameter set, or a mapping of task name -> parameter set."""
    if spec == "expert":
        return PrimitiveParams.load(config_path("expert_params.yaml"), key=task)
    if spec == "mid":
        return PrimitiveParams.mid_range()
    return PrimitiveParams.load(spec, key=task if _is_per_task(spec, task) else None)


def _is_per_task(path: str, task: str) -> bool:
    doc = read_yaml(path, "parameter file", ParameterError)
    return isinstance(doc, dict) and isinstance(doc.get(task), dict)


def check_bag_path(path: str) -> None:
    """``--bag``: an .mcap file in a writable directory (checked before any work)."""
    p = Path(path).expanduser()
    if p.suffix != ".mcap":
        raise ValueError(f"--bag must name an .mcap file, got {path}")
    if not p.parent.exists() or not os.access(p.parent, os.W_OK):
        raise PermissionError(f"cannot write the bag {p}: {p.parent} is not a writable directory")


def parse_seeds(text: str) -> list[int]:
    """``0-19`` or ``0,3,7`` or ``5``."""
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        try:
            out += list(range(int(a), int(b) + 1)) if b else [int(a)]
        except ValueError:
            raise ValueError(f"bad seed list {text!r}: use e.g. 0-19 or 0,3,7") from None
    return out


def open_engine(args):
    """The engine ``--engine`` names, or None: today's local path (in this process with one worker)."""
    if args.engine == "local" and not args.address:
        return None
    # lazy: --engine ray needs the optional ray extra (and its 0.7 s import)
    from primlafd_ros.learning.engine import open_engine as open_named
    return open_named(args.engine, args.address, args.workers or 0)


def training_config(args) -> TrainingConfig:
    """The training ``train``, ``adapt`` and ``graph`` were asked for: the preset, the overrides
    given (:data:`core.training_config.OVERRIDABLE`), the run's fields."""
    return TrainingConfig.from_preset(args.preset, {k: getattr(args, k, None) for k in OVERRIDABLE},
                                      task=args.task, objective=args.objective, iterations=args.iterations,
                                      trials_per_iteration=args.trials, seed=args.seed,
                                      evaluation_trials=args.eval_trials, episode_time_limit=args.time_limit)

