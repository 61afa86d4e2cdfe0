"""What several commands share: the bag path checked, the engine, the training's configuration
from the command line (parameter sets by name and seed lists are core's: ``core.params.named_params``,
``core.seeds.parse_seeds``)."""
from __future__ import annotations

import os
from pathlib import Path

from primlafd_ros.core.learning.training_config import OVERRIDABLE, TrainingConfig


def check_bag_path(path: str) -> None:
    """``--bag``: an .mcap file in a writable directory (checked before any work)."""
    p = Path(path).expanduser()
    if p.suffix != ".mcap":
        raise ValueError(f"--bag must name an .mcap file, got {path}")
    if not p.parent.exists() or not os.access(p.parent, os.W_OK):
        raise PermissionError(f"cannot write the bag {p}: {p.parent} is not a writable directory")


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
                                      evaluation_trials=args.eval_trials, episode_time_limit=args.time_limit,
                                      **({} if getattr(args, "pose_error", None) is None else
                                         {"pose_error_mm": args.pose_error.mm, "pose_error_deg": args.pose_error.deg}))

