"""Commands that run the arm: ``robot``, ``episode``, ``evaluate``, ``sim-bench``."""
from __future__ import annotations

import contextlib
import dataclasses
import json
import os
from pathlib import Path

from primlafd_ros.cli.common import check_bag_path, open_engine
from primlafd_ros.cli.output import felt, loop_line, rounded_times
from primlafd_ros.core.robot.pose_error import Perturbation
from primlafd_ros.core.skills.primitives import PolicyConfig
from primlafd_ros.core.skills.production import SkillStats
from primlafd_ros.core.learning.seeds import parse_seeds
from primlafd_ros.core.learning.skill_file import SkillFile, named_skill
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.learning.evaluation import evaluate
from primlafd_ros.learning.failures import classify
from primlafd_ros.recording.episode_bag import EpisodeBag
from primlafd_ros.sim.arm_check import arm_report
from primlafd_ros.sim.bench import bare_physics_rate
from primlafd_ros.sim.episode import EpisodeRunner
from primlafd_ros.sim.simulator import Simulator


def cmd_robot(args) -> int:
    """The arm model of ``--robot`` at a task's start pose: what to check before trusting a new arm."""
    robot = args.robot
    out = arm_report(robot, TaskLibrary.load(args.tasks_file), args.task)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{robot.name} ({robot.kind}, {robot.source}) holding the {out['task']} peg at its start pose")
    for j, qd in zip(out["joints"], out["start_q_deg"]):
        print(f"  {j['name']:22s} q {qd:9.3f} deg  range [{j['lower_deg']:8.2f}, {j['upper_deg']:8.2f}]  "
              f"effort {j['effort']:6.1f} N m  link mass {j['mass']:.3f} kg")
    print(f"  TCP (peg tip) {out['tcp_position']} m, tool axis {out['tcp_z_axis']}")
    print(f"  Jacobian condition number {out['jacobian_condition']}")
    print(f"  gravity torques {out['gravity_torques']} N m ({out['gravity_share_of_limit']} of the limits)")
    print(f"  task-space inertia diagonal {out['task_inertia_diagonal']} (kg, kg m^2)")
    return 0


def policy_for(args, skill: SkillFile) -> PolicyConfig:
    """The primitives' settings for ``--params`` and ``--exits``: a skill file's own (the time limit
    and exits it was learned under, :attr:`.skill_file.SkillFile.policy`), else the defaults;
    ``--exits paper|default`` overrides its exits, ``--pose-error`` the bound it was learned for
    (and the simulated hole's error)."""
    policy = skill.policy or PolicyConfig()
    if args.exits != "skill":
        policy = dataclasses.replace(policy, paper_exits=args.exits == "paper")
    if getattr(args, "pose_error", None) is not None:
        policy = dataclasses.replace(policy, pose_error=args.pose_error)
    return policy


def exits_name(policy: PolicyConfig) -> str:
    return "paper" if policy.paper_exits else "default"


def cmd_episode(args) -> int:
    lib = TaskLibrary.load(args.tasks_file)
    lib[args.task]
    skill = named_skill(args.params, args.task)
    params, policy = skill.params, policy_for(args, skill)
    if args.bag:
        check_bag_path(args.bag)
    if args.ros:
        # lazy: rclpy is the optional ros extra; the in-process episode runs without it
        from primlafd_ros.ros.episode_client import run_episode_ros
        r = run_episode_ros(args.task, params, args.seed, tasks_file=args.tasks_file or "", bag=args.bag,
                            in_loop_controller=args.in_loop_controller, robot=args.robot, real_time=args.real_time,
                            rate=args.rate, realtime_priority=args.realtime_priority, policy=policy)
        out = {k: r[k] for k in ("task", "seed", "success", "duration_s", "termination", "rtf", "wall_s",
                                 "policy_success", "misses", "primitives", "final_tip_in_hole")}
        out["mode"] = "ros, real time" if args.real_time else "ros"
        if args.real_time:
            out["loop"], out["scheduling"] = r["loop"], r["scheduling"]
        out["in_loop_controller"] = args.in_loop_controller
        if args.bag:
            out["bag"] = r["bag"]
    else:
        sim = Simulator(lib, description=args.robot, perturbation=Perturbation.of(policy.pose_error))
        recorder = None
        if args.bag:
            recorder = EpisodeBag(args.bag, sim.joint_names)
        try:
            res = EpisodeRunner(sim, policy).run(args.task, params, args.seed, on_step=recorder)
        finally:
            bag = recorder.close() if recorder else None
        out = res.summary()
        out["mode"] = "in-process"
        if bag:
            out["bag"] = bag
    out["exits"] = exits_name(policy)
    out = rounded_times(out)
    if args.json:
        print(json.dumps(out))
    else:
        verdict = "SUCCESS" if out["success"] else "failure"
        print(f"{args.task} seed {args.seed} ({out['mode']}, {out['exits']} exits): {verdict} after "
              f"{out['duration_s']:.2f} s sim "
              f"(termination: {out['termination']}), {out['rtf']:.1f}x real time")
        for p in out["primitives"]:
            t_exit = "-" if p["t_exit"] is None else f"{p['t_exit']:.2f}"
            print(f"  {p['name']:10s} {p['t_enter']:6.2f} -> {t_exit:>6s} s  {p['reason'] or ''}{felt(p)}")
        tip = [round(v * 1e3, 2) for v in out["final_tip_in_hole"]]
        print(f"  final peg tip in the true hole frame: {tip} mm")
        if out.get("loop"):
            print("  " + loop_line(out["loop"], out["scheduling"]))
        if out.get("bag"):
            print(f"  bag: {out['bag']['path']} ({out['bag']['messages']} messages)")
    return 0


def cmd_evaluate(args) -> int:
    lib = TaskLibrary.load(args.tasks_file)
    names = lib.names() if args.task == "all" else args.task.split(",")
    for n in names:
        lib[n]
    seeds = parse_seeds(args.seeds)
    if args.trials_out:
        out = Path(args.trials_out).expanduser()
        if not out.parent.exists() or not os.access(out.parent, os.W_OK) or (out.exists() and not os.access(out, os.W_OK)):
            raise PermissionError(f"cannot write --trials-out {out}: not a writable file in a writable directory")
    workers = args.workers or os.cpu_count() or 1
    skills = {n: named_skill(args.params, n) for n in names}     # a bad file: an error before any work
    params = {n: s.params for n, s in skills.items()}
    policy = policy_for(args, skills[names[0]])                   # one file: the same settings for every task
    engine = open_engine(args)
    with engine or contextlib.nullcontext():
        for n in names:
            rows = evaluate(n, params[n], seeds, workers, args.tasks_file, engine, args.robot, policy)
            _print_evaluation(args, n, rows, policy)
    return 0


def trial_line(task: str, row: dict) -> dict:
    """One evaluated trial as ``--trials-out`` writes it (the failure class: :mod:`.learning.failures`)."""
    return {"task": task, "seed": row["seed"], "success": row["success"], "termination": row["termination"],
            "called": row["termination"] == "seated", "duration_s": round(row["duration_s"], 3),
            "failure_class": classify(row), "hole_perturbation": [round(v, 6) for v in row["hole_perturbation"]]}


def seat_times(rows: list) -> dict:
    """Terminations and the time to seat (median, p90; null when none) over the trials seated and
    called so, as a cell's production statistics count them (:class:`.core.skills.production.SkillStats`)."""
    stats = SkillStats("evaluate", window=max(1, len(rows)))
    for r in rows:
        stats.record(r["success"] and r["termination"] == "seated", r["termination"], r["duration_s"])
    s = stats.summary()
    return {"seated_time_s_median": None if s["seat_time_median_s"] is None else round(s["seat_time_median_s"], 2),
            "seated_time_s_p90": None if s["seat_time_p90_s"] is None else round(s["seat_time_p90_s"], 2),
            "terminations": dict(sorted(s["terminations"].items()))}


def _print_evaluation(args, n: str, rows: list, policy: PolicyConfig) -> None:
    ok = [r for r in rows if r["success"]]
    out = {"task": n, "params": args.params, "seeds": args.seeds, "successes": len(ok), "trials": len(rows),
           "success_rate": len(ok) / len(rows),
           "mean_duration_s": round(sum(r["duration_s"] for r in ok) / len(ok), 2) if ok else None,
           **seat_times(rows),
           "false_seats": sum(r["termination"] == "seated" and not r["success"] for r in rows),
           "failures": {str(r["seed"]): r["termination"] for r in rows if not r["success"]},
           "exits": exits_name(policy), "pose_error": policy.pose_error.text(), "time_limit_s": policy.time_limit,
           "rtf_median": round(sorted(r["sim_s"] / r["wall_s"] for r in rows)[len(rows) // 2], 1)}
    if args.trials_out:
        with open(args.trials_out, "a") as f:
            for r in rows:
                f.write(json.dumps(trial_line(n, r)) + "\n")
    print(json.dumps(out) if args.json else
          f"{n:14s} {out['successes']:3d}/{out['trials']}  time to seat median {out['seated_time_s_median']} s "
          f"p90 {out['seated_time_s_p90']} s  failures {out['failures'] or '-'}  "
          f"({out['exits']} exits, pose error {out['pose_error']})")


def cmd_sim_bench(args) -> int:
    lib = TaskLibrary.load(args.tasks_file)
    names = lib.names() if args.task == "all" else [args.task]
    for n in names:
        lib[n]  # unknown task: a clear error before any work
    sim = Simulator(lib, perturbation=Perturbation(0.0, 0.0), description=args.robot)
    for n in names:
        r = bare_physics_rate(n, seconds=args.seconds, repeats=args.repeats, sim=sim)
        print(json.dumps(r) if args.json else
              f"{n:14s} {r['pieces']:3d} plate pieces  {r['steps_per_s']:8d} steps/s  "
              f"({r['mean_contacts']} contacts/step, {r['steps_per_s'] / 1000:.1f}x real time)")
    return 0

