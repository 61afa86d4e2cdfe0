"""The ``primlafd`` command."""
from __future__ import annotations

import argparse
import json
import os
import sys

from primlafd_ros.core.geometry import GeometryError
from primlafd_ros.core.params import ParameterError, PrimitiveParams
from primlafd_ros.core.tasks import TaskError, TaskLibrary
from primlafd_ros.core.resources import config_path


def _bag_error():
    try:
        from primlafd_ros.recording.bags import BagError
        return (BagError,)
    except ImportError:          # mcap missing: there are no bags to get wrong
        return ()

def _training_error():
    from primlafd_ros.core.bo import TrainingError
    return TrainingError


USER_ERRORS = (_training_error(), TaskError, GeometryError, ParameterError, ValueError, FileNotFoundError, PermissionError,
               RuntimeError, TimeoutError, *_bag_error())


def load_params(spec: str, task: str) -> PrimitiveParams:
    """``expert`` (config/expert_params.yaml, the task's entry), ``mid`` (Table-1 mid-range) or a
    file: one flat parameter set, or a mapping of task name -> parameter set."""
    if spec == "expert":
        return PrimitiveParams.load(config_path("expert_params.yaml"), key=task)
    if spec == "mid":
        return PrimitiveParams.mid_range()
    return PrimitiveParams.load(spec, key=task if _is_per_task(spec, task) else None)


def _is_per_task(path: str, task: str) -> bool:
    from primlafd_ros.core.yamlio import read_yaml
    doc = read_yaml(path, "parameter file", ParameterError)
    return isinstance(doc, dict) and isinstance(doc.get(task), dict)


def _writable(path: str) -> None:
    from pathlib import Path
    p = Path(path).expanduser()
    if p.suffix != ".mcap":
        raise ValueError(f"--bag must name an .mcap file, got {path}")
    if not p.parent.exists() or not os.access(p.parent, os.W_OK):
        raise PermissionError(f"cannot write the bag {p}: {p.parent} is not a writable directory")


def cmd_episode(args) -> int:
    lib = TaskLibrary.load(args.tasks_file)
    lib[args.task]
    params = load_params(args.params, args.task)
    if args.bag:
        _writable(args.bag)
    if args.ros:
        from primlafd_ros.ros.episode_client import run_episode_ros
        r = run_episode_ros(args.task, params, args.seed, tasks_file=args.tasks_file or "", bag=args.bag,
                            in_loop_controller=args.in_loop_controller, robot=args.robot or "")
        out = {k: r[k] for k in ("task", "seed", "success", "duration_s", "termination", "rtf", "wall_s",
                                 "policy_success", "misses", "primitives", "final_tip_in_hole")}
        out["mode"] = "ros"
        out["in_loop_controller"] = args.in_loop_controller
        if args.bag:
            out["bag"] = r["bag"]
    else:
        from primlafd_ros.sim.episode import EpisodeRunner
        from primlafd_ros.sim.scene import robot_description
        from primlafd_ros.sim.simulator import Simulator
        sim = Simulator(lib, description=robot_description(args.robot))
        recorder = None
        if args.bag:
            from primlafd_ros.recording.episode_bag import EpisodeBag
            recorder = EpisodeBag(args.bag, sim.joint_names)
        try:
            res = EpisodeRunner(sim).run(args.task, params, args.seed, on_step=recorder)
        finally:
            bag = recorder.close() if recorder else None
        out = res.summary()
        out["mode"] = "in-process"
        if bag:
            out["bag"] = bag
    if args.json:
        print(json.dumps(out))
    else:
        verdict = "SUCCESS" if out["success"] else "failure"
        print(f"{args.task} seed {args.seed} ({out['mode']}): {verdict} after {out['duration_s']:.2f} s sim "
              f"(termination: {out['termination']}), {out['rtf']:.1f}x real time")
        for p in out["primitives"]:
            t_exit = "-" if p["t_exit"] is None else f"{p['t_exit']:.2f}"
            print(f"  {p['name']:10s} {p['t_enter']:6.2f} -> {t_exit:>6s} s  {p['reason'] or ''}{_felt(p)}")
        tip = [round(v * 1e3, 2) for v in out["final_tip_in_hole"]]
        print(f"  final peg tip in the true hole frame: {tip} mm")
        if out.get("bag"):
            print(f"  bag: {out['bag']['path']} ({out['bag']['messages']} messages)")
    return 0


def cmd_tasks(args) -> int:
    lib = TaskLibrary.load(args.tasks_file)
    rows = [lib[n].summary() for n in lib]
    if args.json:
        print(json.dumps({"source": lib.source, "tasks": rows}))
        return 0
    print(f"{'task':14s} {'peg vertices':>12s} {'hole vertices':>13s} {'clearance mm':>12s} {'depth mm':>8s}  description")
    for r in rows:
        print(f"{r['name']:14s} {len(r['peg']):12d} {len(r['hole']):13d} {r['clearance_mm']:12.3f} "
              f"{r['depth'] * 1e3:8.1f}  {r['description']}")
    print(f"({len(rows)} tasks from {lib.source})")
    return 0


def cmd_robot(args) -> int:
    """The arm model of ``--robot`` at a task's start pose: what to check before trusting a new arm."""
    import math

    import numpy as np
    from primlafd_ros.sim.arm_model import MujocoArmModel
    from primlafd_ros.sim.scene import robot_description
    from primlafd_ros.sim.simulator import Simulator
    robot = robot_description(args.robot)
    lib = TaskLibrary.load(args.tasks_file)
    task = lib[args.task]
    q = Simulator(lib, description=robot).start_q(args.task)       # names the robot if out of reach
    s = MujocoArmModel.for_task(task, robot).state(q, np.zeros(len(q)))
    sv = np.linalg.svd(s.jacobian, compute_uv=False)
    out = {"robot": robot.name, "source": robot.source, "kind": robot.kind, "task": task.name,
           "joints": [{"name": link.name, "lower_deg": round(math.degrees(link.lower), 2),
                       "upper_deg": round(math.degrees(link.upper), 2), "effort": link.effort,
                       "mass": link.mass} for link in robot.links],
           "tool": {"ft_sensor_mass": robot.ft_sensor["mass"], "gripper_mass": robot.gripper["mass"],
                    "control_timestep": robot.control["timestep"]},
           "start_q_deg": np.round(np.degrees(q), 3).tolist(),
           "tcp_position": np.round(s.position, 6).tolist(),
           "tcp_z_axis": np.round(s.rotation[:, 2], 6).tolist(),
           "jacobian_condition": round(float(sv[0] / sv[-1]), 2),
           "gravity_torques": np.round(s.gravity, 4).tolist(),
           "gravity_share_of_limit": np.round(np.abs(s.gravity) / robot.torque_limits, 3).tolist(),
           "task_inertia_diagonal": np.round(np.diag(s.task_inertia), 4).tolist()}
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{robot.name} ({robot.kind}, {robot.source}) holding the {task.name} peg at its start pose")
    for j, qd in zip(out["joints"], out["start_q_deg"]):
        print(f"  {j['name']:22s} q {qd:9.3f} deg  range [{j['lower_deg']:8.2f}, {j['upper_deg']:8.2f}]  "
              f"effort {j['effort']:6.1f} N m  link mass {j['mass']:.3f} kg")
    print(f"  TCP (peg tip) {out['tcp_position']} m, tool axis {out['tcp_z_axis']}")
    print(f"  Jacobian condition number {out['jacobian_condition']}")
    print(f"  gravity torques {out['gravity_torques']} N m ({out['gravity_share_of_limit']} of the limits)")
    print(f"  task-space inertia diagonal {out['task_inertia_diagonal']} (kg, kg m^2)")
    return 0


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


def _engine_arguments(s, default="local") -> None:
    """Where the in-process work runs (primlafd_ros.learning.engine)."""
    s.add_argument("--engine", choices=("local", "ray"), default=default,
                   help="local: processes on this machine; ray: Ray tasks (a Ray of its own on 127.0.0.1, "
                        "or the cluster at --address)" + ("" if default else " (default: the config's engine)"))
    s.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="with --engine ray: the head node of a running Ray cluster")


def _open_engine(args):
    """The engine ``--engine`` names, or None: today's local path (in this process with one worker)."""
    if args.engine == "local" and not args.address:
        return None
    from primlafd_ros.learning.engine import open_engine
    return open_engine(args.engine, args.address, args.workers or 0)


def cmd_evaluate(args) -> int:
    import contextlib
    import os
    from primlafd_ros.sim.episode import evaluate
    lib = TaskLibrary.load(args.tasks_file)
    names = lib.names() if args.task == "all" else args.task.split(",")
    for n in names:
        lib[n]
    seeds = parse_seeds(args.seeds)
    workers = args.workers or os.cpu_count() or 1
    params = {n: load_params(args.params, n) for n in names}     # a bad file: an error before any work
    engine = _open_engine(args)
    with engine or contextlib.nullcontext():
        for n in names:
            _print_evaluation(args, n, evaluate(n, params[n], seeds, workers, args.tasks_file, engine, args.robot))
    return 0


def _print_evaluation(args, n: str, rows: list) -> None:
    ok = [r for r in rows if r["success"]]
    out = {"task": n, "params": args.params, "seeds": args.seeds, "successes": len(ok), "trials": len(rows),
           "success_rate": len(ok) / len(rows),
           "mean_duration_s": round(sum(r["duration_s"] for r in ok) / len(ok), 2) if ok else None,
           "failures": {str(r["seed"]): r["termination"] for r in rows if not r["success"]},
           "rtf_median": round(sorted(r["sim_s"] / r["wall_s"] for r in rows)[len(rows) // 2], 1)}
    print(json.dumps(out) if args.json else
          f"{n:14s} {out['successes']:3d}/{out['trials']}  mean time {out['mean_duration_s']} s  "
          f"failures {out['failures'] or '-'}")


def cmd_demos_record(args) -> int:
    import time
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
        from primlafd_ros.recording.demonstrations import record_demonstrations_in_process
        rows = record_demonstrations_in_process(args.task, args.n, args.out, args.first_seed, args.tasks_file,
                                                progress=None if args.json else (lambda r: print(json.dumps(r))),
                                                robot=args.robot, hand=args.hand)
    else:
        from primlafd_ros.ros.demo_recording import record_demonstrations
        rows = record_demonstrations(args.task, args.n, args.out, args.first_seed, args.tasks_file or "",
                                     progress=(lambda s: None) if args.json else print, robot=args.robot or "",
                                     hand=args.hand, direct_dir=args.direct_out)
    if args.hand:
        summary = {"task": args.task, "recordings": len(rows), "out": str(args.out), "topics": "stock",
                   "mode": "in-process" if args.in_process else "ros", "wall_s": round(time.perf_counter() - t, 1)}
        print(json.dumps(summary) if args.json else
              f"{len(rows)} teaching recordings of {args.task} in {args.out} (joint states, wrench, clock only): "
              f"turn them into demonstrations with 'primlafd demos capture --task {args.task} --bag "
              f"{args.out}/*.mcap --out DIR', {summary['wall_s']} s")
        return 0
    from primlafd_ros.recording.ingestion import load_trajectory
    lengths = [len(load_trajectory(r["bag"])) for r in rows]
    summary = {"task": args.task, "demonstrations": len(rows), "out": str(args.out),
               "mode": "in-process" if args.in_process else "ros",
               "mean_steps": sum(lengths) / len(lengths), "steps": lengths, "wall_s": round(time.perf_counter() - t, 1)}
    print(json.dumps(summary) if args.json else
          f"{len(rows)} demonstrations of {args.task} in {args.out}: {summary['mean_steps']:.1f} steps at 10 Hz "
          f"on average (the paper's: 43.5), {summary['wall_s']} s")
    return 0


def cmd_demos_capture(args) -> int:
    import time
    from primlafd_ros.recording.capture import KINESTHETIC_STIFFNESS, capture
    from primlafd_ros.recording.ingestion import IngestionConfig
    from primlafd_ros.sim.scene import robot_description
    t = time.perf_counter()
    stiffness = [float(v) for v in args.stiffness.split(",")] if args.stiffness else KINESTHETIC_STIFFNESS
    result = capture(args.bag, args.task, args.out, description=robot_description(args.robot),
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
    import time
    from primlafd_ros.core.objectives import LfdObjective
    from primlafd_ros.recording.ingestion import IngestionConfig, load_demonstrations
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
    import time
    from primlafd_ros.core.objectives import LfdObjective
    from primlafd_ros.recording.ingestion import IngestionConfig, load_trajectory
    lib = TaskLibrary.load(args.tasks_file)
    task = lib[args.task]
    model = LfdObjective.load(args.model)
    traj = load_trajectory(args.bag, IngestionConfig.load(args.config))
    t = time.perf_counter()
    success = task.is_seated(traj.position[-1])
    j = model.score(traj.states(), success)
    out = {"bag": str(args.bag), "steps": len(traj), "success": success, "log_likelihood": j - (model.success_bonus if success else 0.0),
           "objective": j, "score_ms": round(1e3 * (time.perf_counter() - t), 3)}
    print(json.dumps(out) if args.json else f"J = {j:.1f} (log p = {out['log_likelihood']:.1f}, success {success}) "
          f"over {len(traj)} steps")
    return 0


class ProgressBar:
    """One line per training event on a pipe; one line rewritten in place on a terminal."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()

    def __call__(self, e: dict) -> None:
        n, total = e["iteration"], e["iterations"]
        width = 20
        filled = int(width * n / total) if total else width
        best = "-" if e["best_objective"] is None else f"{e['best_objective']:.1f}"
        first = e["first_success_iteration"] or "-"
        eta = "" if e.get("eta_s") is None else f"  ETA {int(e['eta_s']) // 60}:{int(e['eta_s']) % 60:02d}"
        line = (f"{e['task']} [{'#' * filled}{'.' * (width - filled)}] {n}/{total}  best J {best}  "
                f"successes {e['successes']}/{e['trials']}  first success {first}{eta}  ({e['state']})")
        if e["state"] == "finished" and e.get("eval_success_rate") is not None:
            line += f"  evaluation {e['eval_success_rate']:.0%}"
        if self.tty:
            self.stream.write("\r" + line.ljust(110) + ("\n" if e["state"] in ("finished", "cancelled") else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def _felt(record: dict) -> str:
    """What a guided primitive felt, for the episode's one-line-per-primitive summary."""
    d = record.get("detail") or {}
    if "engagements" in d:
        at = ", ".join(f"{e['t']:.1f} s ({e['depth'] * 1e3:.1f} mm)" for e in d["engagements"])
        return f"  [lead tilt {d['tilt_deg']:.1f} deg; engaged {len(d['engagements'])}x{': ' + at if at else ''}]"
    if "yaw_alignment_deg" in d:
        return f"  [yaw turned {d['yaw_alignment_deg']:+.1f} deg by the torque]"
    return ""


def training_config(args):
    from primlafd_ros.core.bo import TrainingConfig
    overrides = {k: getattr(args, k) for k in ("optimizer", "parameterisation", "progress", "initial_design",
                                               "retest_iterations", "primitives")
                 if getattr(args, k, None) is not None}
    return TrainingConfig.preset(args.preset, task=args.task, objective=args.objective, iterations=args.iterations,
                                 trials_per_iteration=args.trials, seed=args.seed,
                                 evaluation_trials=args.eval_trials, episode_time_limit=args.time_limit,
                                 **overrides)


def cmd_train(args) -> int:
    from primlafd_ros.core.search_space import SearchSpace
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
        from primlafd_ros.ros.training_client import train_over_graph
        summary = train_over_graph(cfg, args.out, args.space or "", model=args.model, demos=args.demos,
                                   tasks_file=args.tasks_file or "", progress=progress,
                                   in_loop_controller=args.in_loop_controller, cell=cell, robot=args.robot or "")
    else:
        import contextlib
        from primlafd_ros.learning.training import train_in_process
        engine = _open_engine(args)
        with engine or contextlib.nullcontext():
            summary = train_in_process(cfg, args.out, space, model=args.model, demos=args.demos,
                                       workers=args.workers or os.cpu_count() or 1, tasks_file=args.tasks_file,
                                       progress=progress, engine=engine, robot=args.robot)
    plots = []
    if summary["iteration"]:
        from primlafd_ros.learning.plots import plot_run
        plots = plot_run(summary["out"], tasks_file=args.tasks_file)
    out = {"task": cfg.task, "objective": cfg.objective, "first_success_iteration": summary["first_success_iteration"],
           "eval_success_rate": summary["eval_success_rate"], "best_objective": summary["best_objective"],
           "best_iteration": summary["best_iteration"], "selected_iteration": summary.get("selected_iteration"),
           "iterations": summary["iteration"], "preset": args.preset,
           "successes": summary["successes"], "trials": summary["trials"], "state": summary["state"],
           "wall_s": summary["wall_s"], "out": summary["out"], "mode": "ros" if args.ros else "in-process",
           "plots": plots, **(extra or {})}
    if args.json:
        print(json.dumps(out))
    else:
        rate = "-" if out["eval_success_rate"] is None else f"{out['eval_success_rate']:.0%}"
        print(f"{cfg.task} ({cfg.objective}): learned skill = iteration {out['selected_iteration'] or out['best_iteration']}, "
              f"success on {cfg.evaluation_trials} fresh poses: {rate}; first success at iteration "
              f"{out['first_success_iteration'] or 'none'}; {out['wall_s']:.0f} s\n"
              f"  learned parameters: {out['out']}/best_params.yaml; history.json, evaluation.json; "
              f"a bag per trial in {out['out']}/bags/\n"
              f"  plots: {', '.join(plots) or '-'}")
    return 0 if out["state"] == "finished" else 1


def _interrupted(*_):
    raise KeyboardInterrupt


def cmd_graph(args) -> int:
    import signal
    import tempfile
    import time
    from pathlib import Path
    from primlafd_ros.ros.graph import Graph, ros_environment
    from primlafd_ros.ros.training_client import ensure_demonstrations, start_training_graph
    lib = TaskLibrary.load(args.tasks_file)
    lib[args.task]
    cfg = training_config(args)
    env = ros_environment()
    out = Path(args.out).expanduser().resolve()
    # what `train` does: the demonstrations the objective or the initial design needs, recorded
    # over the graph (the simulated person and bag_recorder) before the training graph starts
    ensure_demonstrations(cfg, out, args.model, args.demos, args.tasks_file or "", args.robot or "",
                          announce=lambda text: print(text + " ...", flush=True))
    (out / "logs").mkdir(parents=True, exist_ok=True)
    logs = tempfile.mkdtemp(prefix="graph_", dir=out / "logs")     # the nodes' logs stay with the run
    # SIGTERM and SIGINT stop the graph, also when SIGINT arrives ignored from the parent (a
    # script's background job): like `ros2 launch`, the supervisor always answers Ctrl-C
    signal.signal(signal.SIGTERM, _interrupted)
    signal.signal(signal.SIGINT, _interrupted)
    with Graph(log_dir=logs, env=env) as graph:
        start_training_graph(graph, cfg, out, args.space or "", args.model, args.demos, args.tasks_file or "",
                             in_loop_controller=args.in_loop_controller, robot=args.robot or "")
        print(f"graph for task {cfg.task}: {', '.join(f'{n.name} (pid {n.pid})' for n in graph.nodes)}\n"
              f"  logs in {logs}; runs in {out}\n"
              f"  in another shell:\n"
              f"    export ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} "
              f"ROS_AUTOMATIC_DISCOVERY_RANGE={env['ROS_AUTOMATIC_DISCOVERY_RANGE']}\n"
              f"    primlafd training start      # or: ros2 service call /optimizer/start_training std_srvs/srv/Trigger\n"
              f"    primlafd training follow     # or: ros2 topic echo /optimizer/progress\n"
              f"    primlafd training cancel     # or: ros2 service call /optimizer/cancel std_srvs/srv/Trigger\n"
              f"  Ctrl-C stops all of them.", flush=True)
        try:
            while not graph.dead():
                time.sleep(0.5)
            print("primlafd graph: " + "; ".join(graph.dead()), file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print("stopping the graph", file=sys.stderr)
    return 0


def cmd_training(args) -> int:
    """Talk to a running optimizer node (``primlafd graph``, the launch file)."""
    from std_srvs.srv import Trigger
    from primlafd_ros.ros.graph import ros_environment
    from primlafd_ros.ros.client import RosClient
    from primlafd_ros.ros.training_client import follow_training
    ros_environment()
    with RosClient() as client:
        if args.action == "cancel":
            answer = client.call(Trigger, "/optimizer/cancel", timeout=args.timeout)
            print(answer.message)
            return 0 if answer.success else 1
        if args.action == "start" and not args.follow:
            answer = client.call_retrying(Trigger, "/optimizer/start_training", timeout=args.timeout)
            print(answer.message)
            return 0 if answer.success else 2

        bar = ProgressBar()

        def show(event):
            if args.json:
                print(json.dumps(event), flush=True)
            else:
                bar(event)
        last = follow_training(client, progress=show, start=args.action == "start")
        print(json.dumps(last))
        return 0 if last["state"] == "finished" else 1


def cmd_library(args) -> int:
    from primlafd_ros.core.transfer import best_per_task, load_library
    skills = load_library(args.directory)
    chosen = {id(s) for s in best_per_task(skills).values()}
    rows = [{"task": s.task, "objective": s.objective, "eval_success_rate": s.eval_success_rate,
             "first_success_iteration": s.provenance.get("first_success_iteration"),
             "used_for_transfer": id(s) in chosen, "skill": s.source} for s in skills]
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"{len(rows)} skill(s) in {args.directory} ({len(chosen)} task(s); * = the one transfer uses)")
    for r in rows:
        rate = "-" if r["eval_success_rate"] is None else f"{r['eval_success_rate']:.0%}"
        print(f" {'*' if r['used_for_transfer'] else ' '} {r['task']:14s} {r['objective']:5s} success {rate:>5s}  "
              f"first success {r['first_success_iteration'] or '-'}  {r['skill']}")
    return 0


def cmd_similarity(args) -> int:
    from primlafd_ros.core.similarity import distance_matrix
    from primlafd_ros.core.transfer import best_per_task, load_library
    if args.library:
        shapes = {t: s.hole for t, s in sorted(best_per_task(load_library(args.library)).items())}
    else:
        lib = TaskLibrary.load(args.tasks_file)
        shapes = {n: lib[n].hole for n in lib.names()}
    names = list(shapes)
    d = distance_matrix([shapes[n] for n in names])
    plot = None
    if args.plot:
        from primlafd_ros.learning.plots import plot_similarity
        plot = plot_similarity(names, [shapes[n] for n in names], d, args.plot)
    if args.json:
        print(json.dumps({"tasks": names, "distance": d.round(6).tolist(), "plot": plot}))
        return 0
    width = max(7, max(len(n) for n in names))
    print(" " * width + " " + " ".join(f"{n[:width]:>{width}}" for n in names))
    for n, row in zip(names, d):
        print(f"{n:>{width}} " + " ".join(f"{v:{width}.3f}" for v in row))
    if plot:
        print(f"heat map and turning functions: {plot}")
    return 0


def cmd_adapt(args) -> int:
    from pathlib import Path
    from primlafd_ros.core.transfer import load_library, transferred_space
    lib = TaskLibrary.load(args.tasks_file)
    task = lib[args.task]
    space, chosen = transferred_space(args.method, task.hole, load_library(args.library), args.L, exclude=args.task)
    out = Path(args.out).expanduser()
    out.mkdir(parents=True, exist_ok=True)
    space_file = out / "search_space.yaml"
    space.save(space_file)
    args.space = str(space_file)
    if not args.quiet and not args.json:
        print(f"{args.method}: search space from " +
              ", ".join(f"{s.task} (d = {dist:.3f})" for s, dist in chosen) + f" -> {space_file}", flush=True)
    from primlafd_ros.core.search_space import SearchSpace
    return _train(args, training_config(args), SearchSpace.load(space_file),
                  {"method": args.method, "source_tasks": [s.task for s, _ in chosen],
                   "distances": [round(dist, 6) for _, dist in chosen], "search_space": str(space_file)})


def cmd_experiment(args) -> int:
    import signal
    from primlafd_ros.learning.experiment import ExperimentConfig, run_experiment
    # SIGTERM (a scheduler, `kill`) and a SIGINT that arrives ignored (a script's background job)
    # stop it as Ctrl-C does: workers stopped, timing.json written, resumable
    signal.signal(signal.SIGTERM, _interrupted)
    signal.signal(signal.SIGINT, _interrupted)
    cfg = ExperimentConfig.load(args.config, workers=args.workers, tasks_file=args.tasks_file,
                                engine=args.engine, address=args.address, robot=args.robot)
    log = (lambda *_: None) if args.json else (lambda line: print(line, flush=True))
    summary = run_experiment(cfg, args.out, log=log)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"experiment: {summary['jobs']} jobs ({summary['ran']} run now) in {summary['wall_s']:.0f} s; "
              + (f"{len(summary['failed'])} failed" if summary["failed"] else
                 f"table {summary['out']}/table.md, report {summary['out']}/REPORT.md, figure {summary['out']}/figure.png"))
    return 1 if summary["failed"] else 0


def cmd_plot(args) -> int:
    from primlafd_ros.learning.plots import plot_run
    paths = plot_run(args.run_dir, tasks_file=args.tasks_file)
    print(json.dumps({"plots": paths}) if args.json else "\n".join(paths))
    return 0


def cmd_sim_bench(args) -> int:
    from primlafd_ros.sim.bench import bare_physics_rate
    from primlafd_ros.core.pose_error import Perturbation
    from primlafd_ros.sim.simulator import Simulator
    lib = TaskLibrary.load(args.tasks_file)
    names = lib.names() if args.task == "all" else [args.task]
    for n in names:
        lib[n]  # unknown task: a clear error before any work
    from primlafd_ros.sim.scene import robot_description
    sim = Simulator(lib, perturbation=Perturbation(0.0, 0.0), description=robot_description(args.robot))
    for n in names:
        r = bare_physics_rate(n, seconds=args.seconds, repeats=args.repeats, sim=sim)
        print(json.dumps(r) if args.json else
              f"{n:14s} {r['pieces']:3d} plate pieces  {r['steps_per_s']:8d} steps/s  "
              f"({r['mean_contacts']} contacts/step, {r['steps_per_s'] / 1000:.1f}x real time)")
    return 0


def _training_arguments(s) -> None:
    """What ``train`` and ``graph`` share: the training's configuration."""
    s.add_argument("--task", default="round")
    s.add_argument("--objective", default="lfd", choices=["lfd", "time"])
    s.add_argument("--iterations", type=int, default=40)
    s.add_argument("--trials", type=int, default=2, help="trials per iteration, each on a fresh hole pose")
    s.add_argument("--seed", type=int, default=0, help="run seed (0-99): optimiser and hole poses")
    s.add_argument("--eval-trials", type=int, default=20, help="fresh trials to evaluate the learned skill")
    s.add_argument("--time-limit", type=float, default=20.0, help="episode time limit, s of sim time")
    s.add_argument("--space", default=None, help="search-space YAML (name: [low, high]); default Table 1")
    s.add_argument("--model", default=None, help="LfD objective model (JSON from 'demos fit')")
    s.add_argument("--demos", default=None, help="directory of demonstration bags (default: record 10 into OUT/demos)")
    s.add_argument("--preset", default="default", choices=["default", "paper"],
                   help="learning configuration: the product's (the guided search and aligning insertion, trust-region "
                        "BO started from parameters read off the demonstrations, feasible coordinates, progress-aware "
                        "LfD) or the paper's (eq. 4-7, global GP-EI, linear coordinates, eq. 8 as is)")
    s.add_argument("--primitives", default=None, choices=["guided", "paper"],
                   help="override the preset's primitives: guided (Table 1 + the guided search's extension) or the "
                        "paper's eq. 4-7 (Table 1 alone)")
    s.add_argument("--optimizer", default=None, choices=["trust_region", "gp"], help="override the preset's")
    s.add_argument("--parameterisation", default=None, choices=["feasible", "linear"],
                   help="override the preset's unit-cube coordinates")
    s.add_argument("--progress", default=None, action=argparse.BooleanOptionalAction,
                   help="override the preset's LfD progress terms")
    s.add_argument("--initial-design", dest="initial_design", default=None, choices=["demonstrations", "random"],
                   help="override the preset's initial design (parameters read off the demonstrations, or random)")
    s.add_argument("--retest-iterations", dest="retest_iterations", type=int, default=None, metavar="N",
                   help="override the preset's: the last N iterations re-run the incumbent (best GP mean) instead of "
                        "trying new parameters")


def _in_loop_argument(s) -> None:
    s.add_argument("--in-loop-controller", dest="in_loop_controller", action="store_true",
                   help="over the graph: the impedance controller runs in mujoco_bridge's process and loop "
                        "(ros2_control style: no DDS round trip per 1 ms step; topics at 100 Hz)")


def _run_arguments(s) -> None:
    """What ``train`` and ``adapt`` share: where and how the run goes."""
    s.add_argument("--out", required=True, help="run directory; an existing run there is resumed")
    s.add_argument("--ros", action="store_true", help="over the node graph (optimizer node and the rest)")
    s.add_argument("--cell", choices=("sim", "real"), default="sim",
                   help="real: train with only what a real cell has: no reset between trials, the pose error "
                        "on the policy's estimate, its own seated call, a retraction to the start after each "
                        "trial (with --ros; README 'A real cell')")
    _in_loop_argument(s)
    s.add_argument("--workers", type=int, default=0, help="in-process trial processes (default: one per core)")
    _engine_arguments(s)
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument("--json", action="store_true")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="primlafd", description=__doc__.strip() + " Prim-LAfD insertion skills.")
    p.add_argument("--tasks-file", default=None, help="task library YAML (default: config/tasks.yaml)")
    p.add_argument("--robot", default=None, metavar="FILE",
                   help="robot description: the project's DH YAML or a URDF (default: sim_assets/lrmate200id.yaml, "
                        "the FANUC LR Mate 200iD; sim_assets/ur5e.yaml and ur5e.urdf ship too)")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("tasks", help="list the task library")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_tasks)

    s = sub.add_parser("robot", help="the arm model of --robot at a task's start pose (check a new arm with it)")
    s.add_argument("--task", default="round")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_robot)

    s = sub.add_parser("episode", help="run one insertion episode in simulation")
    s.add_argument("--task", default="round")
    s.add_argument("--params", default="expert", help="expert | mid | a parameter YAML file")
    s.add_argument("--seed", type=int, default=0, help="hole-pose perturbation seed")
    s.add_argument("--ros", action="store_true", help="over the node graph (bridge, controller, policy processes)")
    _in_loop_argument(s)
    s.add_argument("--bag", default=None, metavar="OUT.mcap", help="record the episode's topics to an MCAP bag")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_episode)

    s = sub.add_parser("evaluate", help="success rate of a parameter set over seeds (in-process)")
    s.add_argument("--task", default="round", help="task, comma list, or 'all'")
    s.add_argument("--params", default="expert", help="expert | mid | a parameter YAML file")
    s.add_argument("--seeds", default="0-19")
    s.add_argument("--workers", type=int, default=0, help="processes (default: one per core)")
    _engine_arguments(s)
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_evaluate)

    s = sub.add_parser("demos", help="demonstrations: record them, fit the objective to them")
    dsub = s.add_subparsers(dest="demos_command", required=True)
    d = dsub.add_parser("record", help="a simulated person demonstrates over the node graph, one bag each")
    d.add_argument("--task", default="round")
    d.add_argument("-n", type=int, default=10)
    d.add_argument("--out", required=True, help="directory for the bags")
    d.add_argument("--first-seed", type=int, default=10_000, help="hole-pose seeds of the demonstrations")
    d.add_argument("--in-process", action="store_true",
                   help="drive the simulated person in-process (same person, controller and bag topics; ~10x faster)")
    d.add_argument("--hand", action="store_true",
                   help="kinesthetic teaching: the person's hand pulls the teaching handle with the controller in "
                        "teach mode; the bags hold only /joint_states, /ft_sensor/wrench, /clock (for 'demos capture')")
    d.add_argument("--direct-out", default=None, metavar="DIR",
                   help="with --hand over the graph: also record the same demonstrations the direct way into DIR")
    d.add_argument("--json", action="store_true")
    d.set_defaults(func=cmd_demos_record)
    d = dsub.add_parser("capture", help="demonstration bags from kinesthetic teaching recordings (joint states + wrench)")
    d.add_argument("--bag", nargs="+", required=True, metavar="RAW.mcap",
                   help="teaching recordings: /joint_states and /ft_sensor/wrench (one or more demonstrations each)")
    d.add_argument("--task", default="round", help="the task taught (its depth and nominal hole pose)")
    d.add_argument("--out", required=True, help="directory for the demonstration bags")
    d.add_argument("--hole", choices=("seated", "nominal", "tf"), default="seated",
                   help="the hole's pose: where the peg came to rest seated (default), the fixture's nominal pose, "
                        "or the frame --hole-frame in the bag's /tf or /tf_static")
    d.add_argument("--hole-frame", default="hole", help="with --hole tf: the fixture's hole frame (default hole)")
    d.add_argument("--base-frame", default="base_link",
                   help="with --hole tf: the robot's base frame, the arm model's (default base_link)")
    d.add_argument("--stiffness", default=None, metavar="KX,KY,KZ,KR,KP,KW",
                   help="the stiffness the hand is read as, for the equivalent targets (default 600,600,400,5,5,5)")
    d.add_argument("--config", default=None, help="ingestion config (default config/demonstrations.yaml)")
    d.add_argument("--json", action="store_true")
    d.set_defaults(func=cmd_demos_capture)
    d = dsub.add_parser("fit", help="fit the LfD objective's GMM to a directory of demonstration bags")
    d.add_argument("--demos", required=True)
    d.add_argument("--out", required=True, help="model file (JSON)")
    d.add_argument("--components", type=int, default=25)
    d.add_argument("--reg-covar", type=float, default=0.3)
    d.add_argument("--config", default=None, help="ingestion config (default config/demonstrations.yaml)")
    d.add_argument("--json", action="store_true")
    d.set_defaults(func=cmd_demos_fit)

    s = sub.add_parser("score", help="the LfD objective J of a trial bag")
    s.add_argument("--model", required=True)
    s.add_argument("--bag", required=True)
    s.add_argument("--task", default="round", help="for its success condition")
    s.add_argument("--config", default=None)
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_score)

    s = sub.add_parser("train", help="learn a task's primitive parameters by Bayesian optimisation")
    _training_arguments(s)
    _run_arguments(s)
    s.set_defaults(func=cmd_train)

    s = sub.add_parser("graph", help="start bridge, controller, policy, recorder and optimizer; Ctrl-C stops them")
    _training_arguments(s)
    s.add_argument("--out", default="primlafd_runs/latest", help="where the optimizer writes its runs")
    _in_loop_argument(s)
    s.set_defaults(func=cmd_graph)

    s = sub.add_parser("training", help="start, follow or cancel the training of a running optimizer node")
    s.add_argument("action", choices=["start", "follow", "cancel"])
    s.add_argument("--follow", action="store_true", help="with start: follow the progress until the end")
    s.add_argument("--timeout", type=float, default=30.0, help="s to wait for the optimizer node")
    s.add_argument("--json", action="store_true", help="progress events as JSON lines")
    s.set_defaults(func=cmd_training)

    s = sub.add_parser("adapt", help="learn a new task in the search space transferred from similar learned tasks")
    _training_arguments(s)
    s.add_argument("--library", required=True, help="skill library directory (skill.yaml files, e.g. training runs)")
    s.add_argument("--method", default="full", choices=["full", "nosim"],
                   help="full: box of the L most similar tasks; nosim: box of all other tasks (ablation)")
    s.add_argument("--L", type=int, default=3, help="how many similar tasks (full)")
    _run_arguments(s)
    s.set_defaults(func=cmd_adapt)

    s = sub.add_parser("library", help="list the skills of a skill library directory")
    s.add_argument("directory")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_library)

    s = sub.add_parser("similarity", help="turning-function distances between hole shapes (paper §3.4)")
    s.add_argument("--library", default=None, help="the tasks of this skill library (default: the task library)")
    s.add_argument("--tasks-file", default=argparse.SUPPRESS, help="task library YAML (as the global option)")
    s.add_argument("--plot", default=None, metavar="OUT.png", help="heat map and each shape's turning function")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_similarity)

    s = sub.add_parser("experiment", help="the paper's experiment: Time, LfD, NoSim, Full on every task, "
                                          "both presets; resumable")
    s.add_argument("--config", default=str(config_path("experiment.yaml")),
                   help="experiment YAML (default: config/experiment.yaml; config/experiment_quick.yaml is minutes)")
    s.add_argument("--out", required=True, help="output directory (rerun the same command to resume)")
    s.add_argument("--workers", type=int, default=None, help="parallel processes (default: the config's; 0 = one per core)")
    _engine_arguments(s, default=None)
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_experiment)

    s = sub.add_parser("plot", help="PNG plots of a training run directory")
    s.add_argument("run_dir")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_plot)

    s = sub.add_parser("sim-bench", help="steps/s of the bare physics with the peg sliding on the plate")
    s.add_argument("--task", default="round", help="task name, or 'all'")
    s.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per repeat")
    s.add_argument("--repeats", type=int, default=3)
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_sim_bench)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if getattr(args, "robot", None):          # a bad description: one line before any work
            from primlafd_ros.sim.scene import robot_description
            robot_description(args.robot)
        return args.func(args)
    except USER_ERRORS as exc:
        print(f"primlafd: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("primlafd: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
