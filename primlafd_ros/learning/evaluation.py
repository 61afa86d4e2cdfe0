"""Skills evaluated on many hole poses: one in-process episode per (task, parameters, seed), in
worker processes (:mod:`.engine`: a local pool or Ray tasks); results in order. What
``primlafd evaluate`` and the benchmarks run."""
from __future__ import annotations

from primlafd_ros.core.params import PrimitiveParams
from primlafd_ros.core.skills.primitives import PolicyConfig
from primlafd_ros.core.robot.description import RobotDescription
from primlafd_ros.learning.engine import LocalEngine
from primlafd_ros.sim.episode import worker_runner


def _evaluate_one(job) -> dict:
    task, params_vector, seed, tasks_file, robot, policy = job
    runner = worker_runner(tasks_file, robot, policy)
    r = runner.run(task, PrimitiveParams.from_vector(params_vector), seed, record=False)
    return {"seed": seed, "success": r.success, "duration_s": r.duration_s, "termination": r.termination,
            "wall_s": r.wall_s, "sim_s": r.sim_s, "primitives": r.primitives,
            "hole_perturbation": runner.sim.hole_perturbation().tolist(),   # [m m m rad rad rad], ground truth
            "final_tip_in_hole": r.final_tip_in_hole, "safety": r.safety}


def evaluate(task: str, params: PrimitiveParams, seeds, workers: int = 1, tasks_file=None, engine=None,
             robot: RobotDescription | None = None, policy: PolicyConfig | None = None) -> list[dict]:
    """Run one episode per seed (in ``workers`` processes, or on ``engine``); the results in seed
    order. ``policy``: the primitives' time limit and exits (default :class:`PolicyConfig`; a skill
    file's: :attr:`.skill_file.SkillFile.policy`)."""
    return evaluate_sets(task, [params], seeds, workers, tasks_file, engine, robot, policy)[0]


def evaluate_sets(task: str, param_sets, seeds, workers: int = 1, tasks_file=None, engine=None,
                  robot: RobotDescription | None = None, policy: PolicyConfig | None = None) -> list[list[dict]]:
    """:func:`evaluate` for several parameter sets on the same seeds, in one pool of workers
    (one list of per-seed results per set, in the order given)."""
    seeds = [int(s) for s in seeds]
    rows = evaluate_jobs([(task, p, s) for p in param_sets for s in seeds], workers, tasks_file, engine, robot, policy)
    n = len(seeds)
    return [rows[i * n:(i + 1) * n] for i in range(len(param_sets))]


def evaluate_jobs(jobs, workers: int = 1, tasks_file=None, engine=None, robot: RobotDescription | None = None,
                  policy: PolicyConfig | None = None) -> list[dict]:
    """One episode per ``(task, params, seed)``, in ``workers`` spawned processes (or on the
    :mod:`~primlafd_ros.learning.engine` given); results in order."""
    jobs = [(task, p.vector(), int(seed), tasks_file, robot, policy) for task, p, seed in jobs]
    if engine is not None:
        return engine.map(_evaluate_one, jobs)
    if workers <= 1:
        return [_evaluate_one(j) for j in jobs]
    with LocalEngine(workers) as local:
        return local.map(_evaluate_one, jobs)
