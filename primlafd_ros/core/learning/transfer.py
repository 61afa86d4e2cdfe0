"""Search-space transfer to a new hole shape (paper §3.4, eq. 10-11; Perrone et al. 2019).

* :class:`Skill` — a learned skill: its task, the hole polygon, the learned parameters, the
  objective, its evaluation and provenance. A *skill library* is a directory holding
  ``skill.yaml`` files (every training writes one into its run directory), at any depth.
* :func:`similar_tasks` — the L learned tasks whose hole contours are nearest to the new one by
  the turning-function distance (:mod:`.similarity`), one skill per task (a task learned more
  than once contributes its skill of best evaluation success).
* :func:`search_space` — eq. 11: the bounding box of those skills' parameters, per parameter
  [min, max]; dimensions where the skills agree are widened to 1 % of their Table-1 range and
  everything stays inside Table 1 (:class:`.search_space.SearchSpace`).
* ``Full`` = the box of the L most similar tasks; ``NoSim`` (ablation) = the box of all other
  learned tasks, whatever their shape.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import yaml

from primlafd_ros.core.params import NAMES, ParameterError, PrimitiveParams
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.core.tasks.similarity import distance, turning_function
from primlafd_ros.core.resources import read_yaml

METHODS = ("full", "nosim")
SKILL_FILE = "skill.yaml"


class LibraryError(ValueError):
    """A skill library that cannot serve: unreadable skill, too few skills, bad polygon."""


@dataclass(frozen=True)
class Skill:
    task: str
    hole: np.ndarray                  # (n, 2) hole outline, m, hole frame
    params: PrimitiveParams
    objective: str = "lfd"
    eval_success_rate: float | None = None
    provenance: dict = field(default_factory=dict)
    source: str = ""                  # the file it was read from

    def to_dict(self) -> dict:
        return {"task": self.task, "hole": np.asarray(self.hole).tolist(), "params": self.params.as_dict(),
                "objective": self.objective, "eval_success_rate": self.eval_success_rate,
                "provenance": self.provenance}

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Skill":
        d = read_yaml(path, "skill", LibraryError)
        try:
            return cls(task=str(d["task"]), hole=np.asarray(d["hole"], dtype=float),
                       params=PrimitiveParams(d["params"]), objective=str(d.get("objective", "lfd")),
                       eval_success_rate=d.get("eval_success_rate"), provenance=d.get("provenance") or {},
                       source=str(path))
        except (KeyError, TypeError, ValueError, ParameterError) as exc:
            raise LibraryError(f"skill {path}: {exc}") from None


def load_library(directory: str | Path) -> list[Skill]:
    """Every ``skill.yaml`` under ``directory``; LibraryError if there is none or one is bad."""
    root = Path(directory)
    if not root.is_dir():
        raise LibraryError(f"skill library {root} is not a directory")
    files = sorted(root.rglob(SKILL_FILE))
    if not files:
        raise LibraryError(f"skill library {root} holds no {SKILL_FILE} (train a task with --out inside it)")
    return [Skill.load(f) for f in files]


def best_per_task(skills: Sequence[Skill]) -> dict[str, Skill]:
    """One skill per task: the one of best evaluation success (then the first found)."""
    out: dict[str, Skill] = {}
    for s in skills:
        old = out.get(s.task)
        if old is None or (s.eval_success_rate or 0.0) > (old.eval_success_rate or 0.0):
            out[s.task] = s
    return out


def similar_tasks(new_hole, skills: Sequence[Skill], L: int = 3, exclude: str | None = None) -> list[tuple[Skill, float]]:
    """The ``L`` nearest learned tasks to ``new_hole`` (vertex list), nearest first, with their
    distances; the task ``exclude`` (the new task itself, in leave-one-out) is left out."""
    if not isinstance(L, int) or L < 1:
        raise LibraryError(f"L must be a positive integer, got {L!r}")
    tf = turning_function(new_hole, "new task's hole")
    per_task = {t: s for t, s in best_per_task(skills).items() if t != exclude}
    if len(per_task) < L:
        raise LibraryError(f"the library has {len(per_task)} learned task(s) other than {exclude!r} "
                           f"({', '.join(sorted(per_task)) or 'none'}); L = {L} needs at least {L}")
    ranked = sorted(((s, distance(tf, turning_function(s.hole, f"hole of {t}"))) for t, s in per_task.items()),
                    key=lambda sd: (sd[1], sd[0].task))
    return ranked[:L]


def search_space(skills: Sequence[Skill], source: str = "transferred") -> SearchSpace:
    """Eq. 11: the bounding box of the skills' parameters (widened where they agree)."""
    if not skills:
        raise LibraryError("a transferred search space needs at least one skill")
    v = np.array([s.params.vector() for s in skills])
    bounds = {n: [float(lo), float(hi)] for n, lo, hi in zip(NAMES, v.min(axis=0), v.max(axis=0))}
    return SearchSpace.from_bounds(bounds, source)


def transferred_space(method: str, new_hole, skills: Sequence[Skill], L: int = 3,
                      exclude: str | None = None) -> tuple[SearchSpace, list[tuple[Skill, float]]]:
    """(space, the skills it came from with their distances) for ``full`` or ``nosim``."""
    if method not in METHODS:
        raise LibraryError(f"unknown method {method!r}; use one of {', '.join(METHODS)}")
    if method == "full":
        chosen = similar_tasks(new_hole, skills, L, exclude)
    else:
        tf = turning_function(new_hole, "new task's hole")
        others = [s for t, s in sorted(best_per_task(skills).items()) if t != exclude]
        if not others:
            raise LibraryError(f"the library has no learned task other than {exclude!r}")
        chosen = [(s, distance(tf, turning_function(s.hole, f"hole of {s.task}"))) for s in others]
    names = ", ".join(s.task for s, _ in chosen)
    return search_space([s for s, _ in chosen], f"{method} from {names}"), chosen


def transfer(method: str, new_hole, skills: Sequence[Skill], L: int = 3, exclude: str | None = None,
             save_to: str | Path | None = None) -> tuple[SearchSpace, list[tuple[Skill, float]], dict]:
    """Adaptation's first half, as ``adapt`` and the experiment's transfer jobs do it: the
    transferred space (:func:`transferred_space`), the skills it came from, and the provenance a
    run records (source tasks, distances). With ``save_to`` the space is written there as YAML and
    read back, the file a graph's optimizer node is given (``search_space`` in the provenance)."""
    space, chosen = transferred_space(method, new_hole, skills, L, exclude)
    provenance = {"source_tasks": [s.task for s, _ in chosen], "distances": [round(d, 6) for _, d in chosen]}
    if save_to is not None:
        path = Path(save_to).expanduser()
        path.parent.mkdir(parents=True, exist_ok=True)
        space.save(path)
        space = SearchSpace.load(path)
        provenance["search_space"] = str(path)
    return space, chosen, provenance
