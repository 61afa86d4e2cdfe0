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

from primlafd_ros.core.demonstrator import Demonstrator
from primlafd_ros.core.seeds import DEMONSTRATION_BASE


def record_demonstrations_in_process(task: str, n: int, out_dir: str | Path, first_seed: int = DEMONSTRATION_BASE,
                                     tasks_file=None, max_attempts: int | None = None, progress=None,
                                     robot=None, hand: bool = False) -> list[dict]:
    from primlafd_ros.core.demonstrator import HandModel
    from primlafd_ros.sim.episode import worker_runner
    from primlafd_ros.recording.episode_bag import EpisodeBag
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
