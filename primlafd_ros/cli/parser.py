"""The ``primlafd`` command line: every command's arguments. Each command names its handler as
``module:function`` of this package (:func:`primlafd_ros.cli.main` imports it when the command
runs), so that ``primlafd tasks`` does not pay for what ``primlafd train`` imports (measured:
scikit-learn 1.8 s, scikit-optimize 1.7 s, matplotlib 0.85 s, mujoco 0.33 s, rclpy 0.14 s)."""
from __future__ import annotations

import argparse

from primlafd_ros.core.resources import config_path


def _engine_arguments(s, default="local") -> None:
    """Where the in-process work runs (primlafd_ros.learning.engine)."""
    s.add_argument("--engine", choices=("local", "ray"), default=default,
                   help="local: processes on this machine; ray: Ray tasks (a Ray of its own on 127.0.0.1, "
                        "or the cluster at --address)" + ("" if default else " (default: the config's engine)"))
    s.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="with --engine ray: the head node of a running Ray cluster")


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
    _pose_error_argument(s, "default 5,6")
    s.add_argument("--preset", default="default", choices=["default", "paper", "learner"],
                   help="learning configuration: the product's (the guided search and aligning insertion, trust-region "
                        "BO started from parameters read off the demonstrations, feasible coordinates, progress-aware "
                        "LfD), the paper's (eq. 4-7 ending only by their exits, global GP-EI, linear coordinates, eq. 8 "
                        "as is) or learner (the product's from a random initial design, no demonstration start)")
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
    s.add_argument("--pairing", default=None, choices=["fresh", "common"],
                   help="override the preset's: every trial on a fresh pose (the paper's), or candidates on the "
                        "poses the start met, told as paired differences (the default's)")
    s.add_argument("--paired-objective", dest="paired_objective", default=None, choices=["seats_then_time", "seats"],
                   help="override the preset's: with common poses, judge a candidate on its seats, then its time "
                        "to seat, then its time above 20 N (the default's), or on its seats alone")
    s.add_argument("--retest-iterations", dest="retest_iterations", type=int, default=None, metavar="N",
                   help="override the preset's: the last N iterations re-run the incumbent (best GP mean) instead of "
                        "trying new parameters")


def _pose_error(text: str):
    from primlafd_ros.core.skills.error_bound import ErrorBound
    try:
        return ErrorBound.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _pose_error_argument(s, default: str) -> None:
    """``--pose-error MM,DEG``: the bound on the hole-pose error (docs/skills.md)."""
    s.add_argument("--pose-error", dest="pose_error", type=_pose_error, default=None, metavar="MM,DEG",
                   help=f"the hole pose is off by up to +-MM mm on x, y, z and +-DEG deg on roll, pitch, yaw, "
                        f"uniform (the paper's 5,6); the default preset's primitives are told it ({default})")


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
                        "trial (with --ros; docs/real-cell.md)")
    _in_loop_argument(s)
    s.add_argument("--workers", type=int, default=0, help="in-process trial processes (default: one per core)")
    _engine_arguments(s)
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument("--json", action="store_true")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="primlafd", description="The ``primlafd`` command. Prim-LAfD insertion skills.")
    p.add_argument("--tasks-file", default=None, help="task library YAML (default: config/tasks.yaml)")
    p.add_argument("--robot", dest="robot_file", default=None, metavar="FILE",
                   help="robot description: the project's DH YAML or a URDF, or a shipped one by name (default: lrmate200id, "
                        "the FANUC LR Mate 200iD; ur5e and ur5e.urdf ship too, from sim_assets/)")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("tasks", help="list the task library")
    s.add_argument("--json", action="store_true")
    s.set_defaults(handler="tasks:cmd_tasks")

    s = sub.add_parser("robot", help="the arm model of --robot at a task's start pose (check a new arm with it)")
    s.add_argument("--task", default="round")
    s.add_argument("--json", action="store_true")
    s.set_defaults(handler="run:cmd_robot")

    s = sub.add_parser("episode", help="run one insertion episode in simulation")
    s.add_argument("--task", default="round")
    s.add_argument("--params", default="expert", help="expert | mid | a parameter YAML file")
    s.add_argument("--seed", type=int, default=0, help="hole-pose perturbation seed")
    s.add_argument("--ros", action="store_true", help="over the node graph (bridge, controller, policy processes)")
    _in_loop_argument(s)
    s.add_argument("--real-time", dest="real_time", action="store_true",
                   help="with --ros: the bridge paces the wall clock (a real arm does not wait) instead of lock-step; "
                        "prints the controller's timing as the driver saw it")
    s.add_argument("--rate", type=float, default=1.0, help="with --real-time: sim s per wall s (default 1)")
    s.add_argument("--realtime-priority", dest="realtime_priority", type=int, default=50,
                   help="with --real-time: SCHED_FIFO priority of the bridge and the controller where the OS allows "
                        "(default 50, ros2_control's; 0: normal scheduling)")
    s.add_argument("--exits", choices=("skill", "paper", "default"), default="skill",
                   help="what ends a primitive: as the --params skill file was learned (default; the default preset's "
                        "where the file does not say), the paper's (eq. 4-7 only) or the default preset's")
    _pose_error_argument(s, "default: the skill file's, else 5,6")
    s.add_argument("--bag", default=None, metavar="OUT.mcap", help="record the episode's topics to an MCAP bag")
    s.add_argument("--json", action="store_true")
    s.set_defaults(handler="run:cmd_episode")

    s = sub.add_parser("evaluate", help="success rate of a parameter set over seeds (in-process)")
    s.add_argument("--task", default="round", help="task, comma list, or 'all'")
    s.add_argument("--params", default="expert", help="expert | mid | a parameter YAML file")
    s.add_argument("--seeds", default="0-19")
    s.add_argument("--workers", type=int, default=0, help="processes (default: one per core)")
    s.add_argument("--exits", choices=("skill", "paper", "default"), default="skill",
                   help="what ends a primitive: as the --params skill file was learned (default; the default preset's "
                        "where the file does not say), the paper's (eq. 4-7 only) or the default preset's")
    _pose_error_argument(s, "default: the skill file's, else 5,6")
    s.add_argument("--trials-out", dest="trials_out", default=None, metavar="FILE",
                   help="one JSON line per trial (task, seed, success, termination, duration, failure class)")
    _engine_arguments(s)
    s.add_argument("--json", action="store_true")
    s.set_defaults(handler="run:cmd_evaluate")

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
    _in_loop_argument(d)
    d.add_argument("--json", action="store_true")
    d.set_defaults(handler="demos:cmd_demos_record")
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
    d.set_defaults(handler="demos:cmd_demos_capture")
    d = dsub.add_parser("fit", help="fit the LfD objective's GMM to a directory of demonstration bags")
    d.add_argument("--demos", required=True)
    d.add_argument("--out", required=True, help="model file (JSON)")
    d.add_argument("--components", type=int, default=25)
    d.add_argument("--reg-covar", type=float, default=0.3)
    d.add_argument("--config", default=None, help="ingestion config (default config/demonstrations.yaml)")
    d.add_argument("--json", action="store_true")
    d.set_defaults(handler="demos:cmd_demos_fit")

    s = sub.add_parser("score", help="the LfD objective J of a trial bag")
    s.add_argument("--model", required=True)
    s.add_argument("--bag", required=True)
    s.add_argument("--task", default="round", help="for its success condition")
    s.add_argument("--config", default=None)
    s.add_argument("--progress", default=None, action=argparse.BooleanOptionalAction,
                   help="score per state with the progress terms, as train's default preset does (default: the "
                        "model's own setting; demos fit writes eq. 8 summed, the paper's)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(handler="demos:cmd_score")

    s = sub.add_parser("train", help="learn a task's primitive parameters by Bayesian optimisation")
    _training_arguments(s)
    _run_arguments(s)
    s.set_defaults(handler="learn:cmd_train")

    s = sub.add_parser("graph", help="start bridge, controller, policy, recorder and optimizer; Ctrl-C stops them")
    _training_arguments(s)
    s.add_argument("--out", default="primlafd_runs/latest", help="where the optimizer writes its runs")
    _in_loop_argument(s)
    s.set_defaults(handler="graph:cmd_graph")

    s = sub.add_parser("insert", help="insert again and again with a learned skill on the running cell "
                                      "(primitive_policy up: a graph, the launch file, a real cell)")
    s.add_argument("--skill", required=True, help="skill.yaml, best_params.yaml or skill_params.yaml of a training")
    s.add_argument("--n", type=int, default=10, help="insertions")
    s.add_argument("--first-seed", dest="first_seed", type=int, default=20_000,
                   help="seeded hole errors from this seed on (--hole seeded)")
    s.add_argument("--hole", default="seeded", choices=["seeded", "nominal", "topic"],
                   help="the hole pose per insertion: the nominal pose off by a seeded error, the nominal pose, "
                        "or what the cell's perception publishes on hole_pose_estimate")
    _pose_error_argument(s, "default: the skill file's, else 5,6; with --hole seeded also the seeded error's")
    s.add_argument("--no-retract", dest="retract", action="store_false", help="no retraction between insertions")
    s.add_argument("--task", default=None, help="the task (default: primitive_policy's)")
    s.add_argument("--tasks-file", dest="tasks_file", default=None)
    s.add_argument("--json", action="store_true", help="one JSON line per insertion and the statistics")
    s.set_defaults(handler="graph:cmd_insert")

    s = sub.add_parser("training", help="start, follow or cancel the training of a running optimizer node")
    s.add_argument("action", choices=["start", "follow", "cancel"])
    s.add_argument("--follow", action="store_true", help="with start: follow the progress until the end")
    s.add_argument("--timeout", type=float, default=30.0, help="s to wait for the optimizer node")
    s.add_argument("--json", action="store_true", help="progress events as JSON lines")
    s.set_defaults(handler="graph:cmd_training")

    s = sub.add_parser("adapt", help="learn a new task in the search space transferred from similar learned tasks")
    _training_arguments(s)
    s.add_argument("--library", required=True, help="skill library directory (skill.yaml files, e.g. training runs)")
    s.add_argument("--method", default="full", choices=["full", "nosim"],
                   help="full: box of the L most similar tasks; nosim: box of all other tasks (ablation)")
    s.add_argument("--L", type=int, default=3, help="how many similar tasks (full)")
    _run_arguments(s)
    s.set_defaults(handler="learn:cmd_adapt")

    s = sub.add_parser("library", help="list the skills of a skill library directory")
    s.add_argument("directory")
    s.add_argument("--json", action="store_true")
    s.set_defaults(handler="tasks:cmd_library")

    s = sub.add_parser("similarity", help="turning-function distances between hole shapes (paper §3.4)")
    s.add_argument("--library", default=None, help="the tasks of this skill library (default: the task library)")
    s.add_argument("--tasks-file", default=argparse.SUPPRESS, help="task library YAML (as the global option)")
    s.add_argument("--plot", default=None, metavar="OUT.png", help="heat map and each shape's turning function")
    s.add_argument("--json", action="store_true")
    s.set_defaults(handler="tasks:cmd_similarity")

    s = sub.add_parser("experiment", help="the paper's experiment: Time, LfD, NoSim, Full on every task, "
                                          "with each preset of its config (paper, default, learner); resumable")
    s.add_argument("--config", default=str(config_path("experiment.yaml")),
                   help="experiment YAML (default: config/experiment.yaml; config/experiment_quick.yaml is minutes)")
    s.add_argument("--out", required=True, help="output directory (rerun the same command to resume)")
    s.add_argument("--workers", type=int, default=None, help="parallel processes (default: the config's; 0 = one per core)")
    _engine_arguments(s, default=None)
    s.add_argument("--json", action="store_true")
    s.set_defaults(handler="learn:cmd_experiment")

    s = sub.add_parser("plot", help="PNG plots of a training run directory")
    s.add_argument("run_dir")
    s.add_argument("--json", action="store_true")
    s.set_defaults(handler="learn:cmd_plot")

    s = sub.add_parser("sim-bench", help="steps/s of the bare physics with the peg sliding on the plate")
    s.add_argument("--task", default="round", help="task name, or 'all'")
    s.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per repeat")
    s.add_argument("--repeats", type=int, default=3)
    s.add_argument("--json", action="store_true")
    s.set_defaults(handler="run:cmd_sim_bench")
    return p

