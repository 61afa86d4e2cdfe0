"""The ``primlafd`` command."""
from __future__ import annotations

import argparse
import json
import sys

from .core.geometry import GeometryError
from .core.tasks import TaskError, TaskLibrary

USER_ERRORS = (TaskError, GeometryError, ValueError, FileNotFoundError, PermissionError)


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


def cmd_sim_bench(args) -> int:
    from .sim.bench import bare_physics_rate
    from .sim.perturbation import Perturbation
    from .sim.simulator import Simulator
    lib = TaskLibrary.load(args.tasks_file)
    names = lib.names() if args.task == "all" else [args.task]
    for n in names:
        lib[n]  # unknown task: a clear error before any work
    sim = Simulator(lib, perturbation=Perturbation(0.0, 0.0))
    for n in names:
        r = bare_physics_rate(n, seconds=args.seconds, repeats=args.repeats, sim=sim)
        print(json.dumps(r) if args.json else
              f"{n:14s} {r['pieces']:3d} plate pieces  {r['steps_per_s']:8d} steps/s  "
              f"({r['mean_contacts']} contacts/step, {r['steps_per_s'] / 1000:.1f}x real time)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="primlafd", description=__doc__.strip() + " Prim-LAfD insertion skills.")
    p.add_argument("--tasks-file", default=None, help="task library YAML (default: config/tasks.yaml)")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("tasks", help="list the task library")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_tasks)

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
        return args.func(args)
    except USER_ERRORS as exc:
        print(f"primlafd: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("primlafd: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
