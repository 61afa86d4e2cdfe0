"""Benchmark (issue 33): the demonstration start alone (no BO) before and after the primitives
that do not give up, on the same poses, with each failure classified (learning.failures).

``--learned RUNS`` instead takes finished trainings (every ``evaluation.json`` under RUNS, e.g.
benchmarks/learning.py's runs): the start each began from (its ``demo_params.yaml``) is run on
the same evaluation poses as its learned skill, and the table pairs them (exact sign test on the
poses where they differ, pooled over the runs whose start seats fewer than 97.5 %).

Per task the start is what ``primlafd train`` reads off the task's 10 demonstrations
(learning.training.demonstration_params, default preset; the bags recorded once into --demos).
Arms: ``before`` = that start with the recovery parameters at 0 (the primitives as they were
before issue 33, bit for bit), ``after`` = the start as the default preset reads it. Rows (one
per episode) go to --out as JSON lines; --table prints success, the failure classes and the
sim time to seat (median, p90) per task and arm.

    .venv/bin/python benchmarks/reliability.py --seeds 6000-6039 --out /tmp/rel_dev.jsonl      # development poses
    .venv/bin/python benchmarks/reliability.py --table results/bench_reliability.jsonl
    .venv/bin/python benchmarks/reliability.py --learned /tmp/runs33 --out results/bench_reliability_learned.jsonl
    .venv/bin/python benchmarks/reliability.py --pairing-report results/issue33_verified

``--pairing-report DIR`` reads the common-pairing trainings' histories under DIR (``history.json``
or ``*history.json.gz``) and prints, per run, how the candidates fared on the start's pool: of
their trials on the start's failure poses how many seated, of those on its seats how many failed,
and what the verification (core/learning/pairing.py) made of them.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))       # the checkout, not an installed copy
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from primlafd_ros.core import params as _params  # noqa: E402
from primlafd_ros.core.params import PrimitiveParams  # noqa: E402
from primlafd_ros.core.learning.seeds import parse_seeds  # noqa: E402
from primlafd_ros.core.learning.significance import sign_test  # noqa: E402
from primlafd_ros.core.tasks.library import TaskLibrary  # noqa: E402
from primlafd_ros.core.learning.training_config import TrainingConfig  # noqa: E402
from primlafd_ros.learning.evaluation import evaluate_jobs  # noqa: E402
from primlafd_ros.learning.failures import CLASSES, classify  # noqa: E402
from primlafd_ros.learning.training import demonstration_params  # noqa: E402
from primlafd_ros.recording.demonstrations import N_DEMONSTRATIONS, ensure_demonstrations  # noqa: E402

RECOVERY_NAMES = getattr(_params, "RECOVERY_NAMES", ())


def starts(tasks: list[str], demos: Path) -> dict:
    """Each task's demonstration start, as the default preset's training reads it."""
    out = {}
    for t in tasks:
        ensure_demonstrations(t, N_DEMONSTRATIONS, demos / t)
        with tempfile.TemporaryDirectory() as tmp:
            out[t] = demonstration_params(TrainingConfig.preset("default", task=t), demos / t, Path(tmp))
    return out


def arms(start, which: list[str]):
    for arm in which:
        if arm == "before":
            yield arm, start.replace(**{n: 0.0 for n in RECOVERY_NAMES})
        elif arm == "after":
            yield arm, start
        else:
            raise ValueError(f"unknown arm {arm!r}; use before, after")


def run(args) -> None:
    tasks = list(TaskLibrary.load().names()) if args.tasks == "all" else args.tasks.split(",")
    seeds = parse_seeds(args.seeds)
    plan = [(t, arm, p) for t, s in starts(tasks, Path(args.demos)).items() for arm, p in arms(s, args.arms.split(","))]
    rows = evaluate_jobs([(t, p, s) for t, _, p in plan for s in seeds], workers=args.workers)
    with open(args.out, "a") as f:
        for i, (t, arm, p) in enumerate(plan):
            for r in rows[i * len(seeds):(i + 1) * len(seeds)]:
                f.write(json.dumps({"task": t, "arm": arm, "seed": r["seed"], "success": r["success"],
                                    "class": classify(r), "termination": r["termination"],
                                    "duration_s": r["duration_s"], "primitives": r["primitives"],
                                    "hole_perturbation": r["hole_perturbation"],
                                    "final_tip_in_hole": r["final_tip_in_hole"], "params": p.as_dict()}) + "\n")
    table(args.out)


def learned(args) -> None:
    """The start against the learned skill on each run's own evaluation poses."""
    runs = sorted(p.parent for p in Path(args.learned).rglob("evaluation.json"))
    plan = []
    for run in runs:
        ev = json.loads((run / "evaluation.json").read_text())
        plan.append((run, ev, PrimitiveParams.load(run / "demo_params.yaml")))
    rows = evaluate_jobs([(ev["task"], start, s) for _, ev, start in plan for s in ev["seeds"]], workers=args.workers)
    k = 0
    with open(args.out, "a") as f:
        for run, ev, start in plan:
            h = json.loads((run / "history.json").read_text())
            for t in ev["trials"]:
                r = rows[k]
                k += 1
                assert r["seed"] == t["seed"]
                f.write(json.dumps({"task": ev["task"], "run_seed": h["config"]["seed"], "run": str(run),
                                    "seed": t["seed"],
                                    "selected_iteration": ev["selected_iteration"], "learned": t["success"],
                                    "learned_s": t["duration_s"], "start": r["success"], "start_s": r["duration_s"],
                                    "start_class": classify(r), "training_successes": sum(
                                        it["successes"] for it in h["iterations"])}) + "\n")
    learned_table(args.out)


def learned_table(path) -> None:
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    keys = list(dict.fromkeys((r["task"], r["run_seed"]) for r in rows))
    print("| task | run seed | selected iteration | learned | start, same poses | better / worse | "
          "seated s learned (median, p90) | start (median, p90) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    pooled = []
    for task, seed in keys:
        rr = [r for r in rows if (r["task"], r["run_seed"]) == (task, seed)]
        n, a, b = len(rr), sum(r["learned"] for r in rr), sum(r["start"] for r in rr)
        diffs = [int(r["learned"]) - int(r["start"]) for r in rr]
        if b < 0.975 * n:
            pooled += diffs
        ls = [r["learned_s"] for r in rr if r["learned"]]
        ss = [r["start_s"] for r in rr if r["start"]]
        fmt = lambda v: f"{statistics.median(v):.1f}, {_q(v, 0.9):.1f}" if v else "-"  # noqa: E731
        print(f"| {task} | {seed} | {rr[0]['selected_iteration']} | {a}/{n} | {b}/{n} | "
              f"{sum(d > 0 for d in diffs)} / {sum(d < 0 for d in diffs)} | {fmt(ls)} | {fmt(ss)} |")
    print(f"\npooled over the runs whose start seats < 97.5 %: {sign_test(pooled).describe()}")


def _q(values, q):
    v = sorted(values)
    return v[int(q * (len(v) - 1))] if v else float("nan")


def table(path) -> None:
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    arm_names = list(dict.fromkeys(r["arm"] for r in rows))
    print("| task | arm | seated | " + " | ".join(c for c in CLASSES[1:]) + " | seated s (median, p90) |")
    print("|---|---|---:|" + "---:|" * (len(CLASSES) - 1) + "---:|")
    totals = {a: [0, 0] for a in arm_names}
    for t in tasks:
        for a in arm_names:
            rr = [r for r in rows if r["task"] == t and r["arm"] == a]
            if not rr:
                continue
            n_ok = sum(r["success"] for r in rr)
            totals[a][0] += n_ok
            totals[a][1] += len(rr)
            seated = [r["duration_s"] for r in rr if r["success"]]
            counts = [sum(r["class"] == c for r in rr) for c in CLASSES[1:]]
            times = f"{statistics.median(seated):.1f}, {_q(seated, 0.9):.1f}" if seated else "-"
            print(f"| {t} | {a} | {n_ok}/{len(rr)} | " + " | ".join(map(str, counts)) + f" | {times} |")
    for a, (ok, n) in totals.items():
        print(f"| **all** | {a} | {ok}/{n} ({100 * ok / max(1, n):.1f} %) |")


def pairing_report(directory) -> None:
    """Per run: the pool, the candidates' outcomes on the start's failures and seats, the verification."""
    import gzip

    from primlafd_ros.core.learning.pairing import Pool, records
    files = sorted(Path(directory).rglob("history.json")) + sorted(Path(directory).rglob("*history.json.gz"))
    print("| task | run seed | pool (start's failures) | candidates' trials on those failures: seated | "
          "on the start's seats: failed | candidates that won a failure, lost no seat | verified | selected |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    total = [0, 0, 0, 0]
    for f in files:
        h = json.loads(gzip.open(f, "rt").read() if f.suffix == ".gz" else f.read_text())
        n = h["start_iterations"]
        pool = Pool.from_history(h)
        won = lost = on_fail = on_seat = 0
        for it in h["iterations"][n:]:
            for t in it["trials"]:
                if int(t["seed"]) not in pool.success:
                    continue
                if pool.success[int(t["seed"])]:
                    on_seat, lost = on_seat + 1, lost + (not t["success"])
                else:
                    on_fail, won = on_fail + 1, won + bool(t["success"])
        for k, v in enumerate((won, on_fail, lost, on_seat)):
            total[k] += v
        recs = records(h["iterations"], n, pool).values()
        clean = sum(1 for r in recs if r.won(pool) and not r.lost(pool))
        print(f"| {h['config']['task']} | {h['config']['seed']} | {len(pool.seeds)} ({len(pool.failures)}) | "
              f"{won}/{on_fail} | {lost}/{on_seat} | {clean} of {len(recs)} | "
              f"{sum(r.verified(pool) for r in recs)} | {h['selected_iteration']} |")
    w, nf, lo, ns = total
    print(f"| **all** | | | **{w}/{nf} ({100 * w / max(1, nf):.0f} %)** | "
          f"**{lo}/{ns} ({100 * lo / max(1, ns):.0f} %)** | | | |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", default="all")
    ap.add_argument("--seeds", default="6000-6039")
    ap.add_argument("--arms", default="before,after")
    ap.add_argument("--demos", default="/tmp/primlafd_reliability_demos", help="where each task's 10 bags are kept")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/bench_reliability.jsonl")
    ap.add_argument("--table", metavar="ROWS", help="print the table of a rows file and exit")
    ap.add_argument("--learned", metavar="RUNS", help="the start against the learned skills of the runs under RUNS")
    ap.add_argument("--learned-table", metavar="ROWS", help="print the table of a --learned rows file and exit")
    ap.add_argument("--pairing-report", metavar="DIR", help="how the candidates of common-pairing runs fared, and exit")
    args = ap.parse_args()
    if args.pairing_report:
        pairing_report(args.pairing_report)
    elif args.learned_table:
        learned_table(args.learned_table)
    elif args.learned:
        learned(args)
    elif args.table:
        table(args.table)
    else:
        run(args)


if __name__ == "__main__":
    main()
