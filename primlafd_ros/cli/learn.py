"""Commands that learn: ``train``, ``adapt``, ``plot``, ``experiment``."""
from __future__ import annotations

import contextlib
import json
import os
import signal
from pathlib import Path

from primlafd_ros.cli.common import open_engine, training_config
from primlafd_ros.cli.output import ProgressBar, interrupted, j_text, objective_scale
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.learning.transfer import load_library, transfer
from primlafd_ros.learning.experiment import ExperimentConfig, run_experiment
from primlafd_ros.learning.plots import plot_run
from primlafd_ros.learning.training import train_in_process


def cmd_train(args) -> int:
    lib = TaskLibrary.load(args.tasks_file)
    lib[args.task]
    cfg = training_config(args)
    space = SearchSpace.load(args.space)
    return _train(args, cfg, space)


def _train(args, cfg, space, extra: dict | None = None) -> int:
    progress = ProgressBar() if not args.quiet else None
    cell = getattr(args, "cell", "sim")
    if cell != "sim" and not args.ros:
        raise SystemExit("--cell real trains over the node graph, as a real cell does: add --ros")
    if args.ros and (args.engine != "local" or args.address):
        raise SystemExit("--engine is for in-process trials; over the node graph the trials run on the graph")
    if args.ros:
        # lazy: rclpy is the optional ros extra; in-process training runs without it
        from primlafd_ros.ros.training_client import train_over_graph
        summary = train_over_graph(cfg, args.out, args.space or "", model=args.model, demos=args.demos,
                                   tasks_file=args.tasks_file or "", progress=progress,
                                   in_loop_controller=args.in_loop_controller, cell=cell, robot=args.robot)
    else:
        engine = open_engine(args)
        with engine or contextlib.nullcontext():
            summary = train_in_process(cfg, args.out, space, model=args.model, demos=args.demos,
                                       workers=args.workers or os.cpu_count() or 1, tasks_file=args.tasks_file,
                                       progress=progress, engine=engine, robot=args.robot)
    plots = []
    if summary["iteration"]:
        plots = plot_run(summary["out"], tasks_file=args.tasks_file)
    out = {"task": cfg.task, "objective": cfg.objective, "first_success_iteration": summary["first_success_iteration"],
           "eval_success_rate": summary["eval_success_rate"], "best_objective": summary["best_objective"],
           "best_iteration": summary["best_iteration"], "selected_iteration": summary.get("selected_iteration"),
           "iterations": summary["iteration"], "preset": args.preset,
           "successes": summary["successes"], "trials": summary["trials"], "state": summary["state"],
           "wall_s": summary["wall_s"], "out": summary["out"], "mode": "ros" if args.ros else "in-process",
           "plots": plots, **(extra or {})}
    gained = learning_gained(Path(out["out"]) / "evaluation.json")
    if gained is not None:
        out["gained"] = gained
    if args.json:
        print(json.dumps(out))
    else:
        rate = "-" if out["eval_success_rate"] is None else f"{out['eval_success_rate']:.0%}"
        print(f"{cfg.task} ({cfg.objective}): learned skill = iteration {out['selected_iteration'] or out['best_iteration']}, "
              f"success on {cfg.evaluation_trials} fresh poses: {rate}; first success at iteration "
              f"{out['first_success_iteration'] or 'none'}; {out['wall_s']:.0f} s\n"
              f"  best J {j_text(out['best_objective'])}: {objective_scale(cfg.objective, cfg.progress)}\n"
              + (f"  {gained['text']}\n" if gained is not None else "") +
              f"  learned parameters: {out['out']}/best_params.yaml; history.json, evaluation.json; "
              f"a bag per trial in {out['out']}/bags/\n"
              f"  plots: {', '.join(plots) or '-'}")
    return 0 if out["state"] == "finished" else 1


def learning_gained(evaluation: Path) -> dict | None:
    """What learning gained on the evaluation poses: the start and the learned skill, seated / N
    and median time to seat each (None without a demonstration start's evaluation)."""
    try:
        ev = json.loads(evaluation.read_text())
    except (OSError, ValueError):
        return None
    if ev.get("start") is None:
        return None

    def part(d):
        t = d.get("seated_time_s_median")
        return {"seated": d["successes"], "trials": len(d["trials"]), "seated_time_s_median": t,
                "text": f"{d['successes']}/{len(d['trials'])} seated, median time to seat " +
                        ("-" if t is None else f"{t:.1f} s")}

    start, learned = part(ev["start"]), part(ev)
    same = ev.get("selected_iteration") == 1
    ratio = None if not (start["seated_time_s_median"] and learned["seated_time_s_median"]) else \
        learned["seated_time_s_median"] / start["seated_time_s_median"]
    text = f"start: {start['text']}; " + ("learned = the start" if same else
                                          f"learned: {learned['text']}" + ("" if ratio is None else f" (x{ratio:.2f})"))
    return {"start": start, "learned": learned, "time_ratio": ratio, "text": text}


def cmd_adapt(args) -> int:
    task = TaskLibrary.load(args.tasks_file)[args.task]
    space, chosen, provenance = transfer(args.method, task.hole, load_library(args.library), args.L,
                                         exclude=args.task, save_to=Path(args.out) / "search_space.yaml")
    args.space = provenance["search_space"]
    if not args.quiet and not args.json:
        print(f"{args.method}: search space from " +
              ", ".join(f"{s.task} (d = {dist:.3f})" for s, dist in chosen) + f" -> {args.space}", flush=True)
    return _train(args, training_config(args), space, {"method": args.method, **provenance})


def cmd_plot(args) -> int:
    paths = plot_run(args.run_dir, tasks_file=args.tasks_file)
    print(json.dumps({"plots": paths}) if args.json else "\n".join(paths))
    return 0


def cmd_experiment(args) -> int:
    # SIGTERM (a scheduler, `kill`) and a SIGINT that arrives ignored (a script's background job)
    # stop it as Ctrl-C does: workers stopped, timing.json written, resumable
    signal.signal(signal.SIGTERM, interrupted)
    signal.signal(signal.SIGINT, interrupted)
    cfg = ExperimentConfig.load(args.config, workers=args.workers, tasks_file=args.tasks_file,
                                engine=args.engine, address=args.address, robot=args.robot_file)
    log = (lambda *_: None) if args.json else (lambda line: print(line, flush=True))
    summary = run_experiment(cfg, args.out, log=log)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"experiment: {summary['jobs']} jobs ({summary['ran']} run now) in {summary['wall_s']:.0f} s; "
              + (f"{len(summary['failed'])} failed" if summary["failed"] else
                 f"table {summary['out']}/table.md, report {summary['out']}/REPORT.md, figure {summary['out']}/figure.png"))
    return 1 if summary["failed"] else 0

