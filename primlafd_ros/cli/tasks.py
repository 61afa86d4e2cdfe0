"""Commands that list what there is: ``tasks`` (the task library), ``library`` (a skill library),
``similarity`` (turning-function distances between hole shapes, paper §3.4)."""
from __future__ import annotations

import json

from primlafd_ros.core.tasks.similarity import distance_matrix
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.learning.transfer import best_per_task, load_library
from primlafd_ros.learning.plots import plot_similarity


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


def cmd_library(args) -> int:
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
    if args.library:
        shapes = {t: s.hole for t, s in sorted(best_per_task(load_library(args.library)).items())}
    else:
        lib = TaskLibrary.load(args.tasks_file)
        shapes = {n: lib[n].hole for n in lib.names()}
    names = list(shapes)
    d = distance_matrix([shapes[n] for n in names])
    plot = None
    if args.plot:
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
