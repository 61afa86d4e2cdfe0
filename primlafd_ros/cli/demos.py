"""Commands on demonstrations: ``demos record``, ``demos capture``, ``demos fit``, ``score``."""
from __future__ import annotations

import json
import sys
import time

from primlafd_ros.cli.output import objective_scale
from primlafd_ros.core.learning.objectives import LfdObjective
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.recording.capture import KINESTHETIC_STIFFNESS, capture
from primlafd_ros.recording.demonstrations import record_demonstrations_in_process
from primlafd_ros.recording.ingestion import IngestionConfig, load_demonstrations, load_trajectory


def cmd_demos_record(args) -> int:
    lib = TaskLibrary.load(args.tasks_file)
    lib[args.task]
    if args.n <= 0:
        raise ValueError(f"-n must be positive, got {args.n}")
    t = time.perf_counter()
    if args.direct_out and not args.hand:
        raise ValueError("--direct-out records the hand's demonstrations the direct way too: it needs --hand")
    if args.in_process:
        if args.direct_out:
            raise ValueError("--direct-out is for recording over the node graph (a second recorder)")
        rows = record_demonstrations_in_process(args.task, args.n, args.out, args.first_seed, args.tasks_file,
                                                progress=None if args.json else (lambda r: print(json.dumps(r))),
                                                robot=args.robot, hand=args.hand)
    else:
        # lazy: rclpy is the optional ros extra; --in-process records without it
        from primlafd_ros.ros.demo_recording import record_demonstrations
        rows = record_demonstrations(args.task, args.n, args.out, args.first_seed, args.tasks_file or "",
                                     progress=(lambda s: None) if args.json else print, robot=args.robot,
                                     hand=args.hand, direct_dir=args.direct_out,
                                     in_loop_controller=args.in_loop_controller)
    if args.hand:
        summary = {"task": args.task, "recordings": len(rows), "out": str(args.out), "topics": "stock",
                   "mode": "in-process" if args.in_process else "ros", "wall_s": round(time.perf_counter() - t, 1)}
        print(json.dumps(summary) if args.json else
              f"{len(rows)} teaching recordings of {args.task} in {args.out} (joint states, wrench, clock only): "
              f"turn them into demonstrations with 'primlafd demos capture --task {args.task} --bag "
              f"{args.out}/*.mcap --out DIR', {summary['wall_s']} s")
        return 0
    lengths = [len(load_trajectory(r["bag"])) for r in rows]
    summary = {"task": args.task, "demonstrations": len(rows), "out": str(args.out),
               "mode": "in-process" if args.in_process else "ros",
               "mean_steps": sum(lengths) / len(lengths), "steps": lengths, "wall_s": round(time.perf_counter() - t, 1)}
    print(json.dumps(summary) if args.json else
          f"{len(rows)} demonstrations of {args.task} in {args.out}: {summary['mean_steps']:.1f} steps at 10 Hz "
          f"on average (the paper's: 43.5), {summary['wall_s']} s")
    return 0


def cmd_demos_capture(args) -> int:
    t = time.perf_counter()
    stiffness = [float(v) for v in args.stiffness.split(",")] if args.stiffness else KINESTHETIC_STIFFNESS
    result = capture(args.bag, args.task, args.out, description=args.robot,
                     library=TaskLibrary.load(args.tasks_file), hole=args.hole,
                     config=IngestionConfig.load(args.config), progress=None if args.json else
                     (lambda r: print(f"{r['bag']}: {r['steps']} steps from {r['source']} at {r['from_s']} s")),
                     stiffness=stiffness, hole_frame=args.hole_frame, base_frame=args.base_frame)
    for w in result.warnings:
        print(f"primlafd: warning: {w}", file=sys.stderr)
    out = {"task": args.task, "demonstrations": len(result.demonstrations), "out": str(args.out),
           "recordings": len(args.bag), "warnings": result.warnings, "wall_s": round(time.perf_counter() - t, 2),
           "bags": result.demonstrations}
    print(json.dumps(out) if args.json else f"{len(result.demonstrations)} demonstrations of {args.task} captured "
          f"from {len(args.bag)} recording(s) into {args.out} in {out['wall_s']} s")
    return 0


def cmd_demos_fit(args) -> int:
    demos = load_demonstrations(args.demos, IngestionConfig.load(args.config))
    t = time.perf_counter()
    model = LfdObjective(n_components=args.components, reg_covar=args.reg_covar).fit(demos)
    model.save(args.out)
    out = {"model": str(args.out), "demonstrations": len(demos), "transitions": sum(len(d) - 1 for d in demos),
           "fit_s": round(time.perf_counter() - t, 3)}
    print(json.dumps(out) if args.json else f"fitted K={args.components} on {out['transitions']} transitions "
          f"of {len(demos)} demonstrations in {out['fit_s']} s -> {args.out}")
    return 0


def cmd_score(args) -> int:
    lib = TaskLibrary.load(args.tasks_file)
    task = lib[args.task]
    model = LfdObjective.load(args.model)
    if args.progress is not None:
        model.progress = args.progress
    traj = load_trajectory(args.bag, IngestionConfig.load(args.config))
    t = time.perf_counter()
    success = task.is_seated(traj.position[-1])
    j = model.score(traj.states(), success)
    scale = objective_scale("lfd", model.progress, model.success_bonus)
    out = {"bag": str(args.bag), "steps": len(traj), "success": success, "log_likelihood": j - (model.success_bonus if success else 0.0),
           "objective": j, "progress": model.progress, "scale": scale,
           "score_ms": round(1e3 * (time.perf_counter() - t), 3)}
    print(json.dumps(out) if args.json else f"J = {j:.1f} (success {success}, over {len(traj)} states)\n  {scale}" +
          ("" if model.progress else "; train's default preset scores per state (--progress), near 100 for a seat"))
    return 0

