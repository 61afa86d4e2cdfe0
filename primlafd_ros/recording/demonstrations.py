"""Demonstrations recorded in-process: the simulated person (``core.demonstrator``) driven by the
same runner, controller and simulator as an in-process trial, one MCAP bag each with the
topics the node graph records (``episode_bag.py``), so ingestion reads both alike. Hole
poses use the demonstration seeds (``core.seeds``); a demonstration that fails is dropped. Each
bag is written as ``NAME.mcap.part`` and renamed when it is complete, so a recording killed
half-way leaves complete bags only.
``hand=True``: kinesthetic teaching, the person's hand (``core.demonstrator.HandModel``) pulls
the teaching handle with the controller in teach mode, and each bag holds only the stock topics
(``EpisodeBag(stock=True)``) for ``demos capture``.
Over the node graph the same is done by ``ros/demo_recording.py``."""
from __future__ import annotations

import os
from pathlib import Path

from primlafd_ros.core.skills.demonstrator import Demonstrator, HandModel
from primlafd_ros.core.robot.description import RobotDescription
from primlafd_ros.core.learning.seeds import DEMONSTRATION_BASE
from primlafd_ros.recording.episode_bag import EpisodeBag
from primlafd_ros.sim.episode import worker_runner

#: demonstrations per task (the paper's 10)
N_DEMONSTRATIONS = 10


def record_demonstrations_in_process(task: str, n: int, out_dir: str | Path, first_seed: int = DEMONSTRATION_BASE,
                                     tasks_file=None, max_attempts: int | None = None, progress=None,
                                     robot: RobotDescription | None = None, hand: bool = False) -> list[dict]:
    """``n`` demonstrations of ``task`` into ``out_dir``, one bag each (rows: bag, seed, ...)."""
    out = Path(out_dir).expanduser().resolve()
    out.mkdir(parents=True, exist_ok=True)
    runner = worker_runner(tasks_file, robot=robot)
    for stale in out.glob("*.mcap.part"):          # left by a recording that was killed
        stale.unlink()
    done, attempt = [], 0
    while len(done) < n and attempt < (max_attempts or 2 * n):
        seed, person = first_seed + attempt, attempt
        path = out / f"{task}_{'teach' if hand else 'demo'}_{len(done):02d}.mcap"
        part = path.with_name(path.name + ".part")
        bag = EpisodeBag(part, runner.sim.joint_names, full_rate=False, stock=hand)
        try:
            r = runner.run(task, None, seed, record=False, on_step=bag, hand=HandModel() if hand else None,
                           skill=lambda info, hole, person=person: Demonstrator(info.task, hole, person))
        finally:
            info = bag.close()
        attempt += 1
        row = {"bag": str(path), "seed": seed, "success": r.success, "duration_s": round(r.duration_s, 3),
               "messages": info["messages"], "wall_s": round(r.wall_s, 2)}
        if r.success:
            os.replace(part, path)
            done.append(row)
        else:
            part.unlink(missing_ok=True)
        if progress:
            progress(row)
    if len(done) < n:
        raise RuntimeError(f"only {len(done)} of {n} demonstrations of {task} succeeded in {attempt} attempts")
    return done


def ensure_demonstrations(task: str, n: int, out_dir: str | Path, tasks_file=None,
                          robot: RobotDescription | None = None) -> list[Path]:
    """The ``n`` demonstration bags of ``task`` in ``out_dir``, recorded in-process if fewer are
    there (again, all of them: the person and the seeds are fixed, so a recording cut short gives
    the same bags)."""
    if len(sorted(Path(out_dir).glob("*.mcap"))) < n:
        record_demonstrations_in_process(task, n, out_dir, tasks_file=tasks_file, robot=robot)
    return sorted(Path(out_dir).glob("*.mcap"))
