"""Benchmark (issue 21): real-cell training over the graph against simulation-mode training of the
same run seed, and the policy's own seated call against the simulation's ground truth.

Per task: ``primlafd train --ros --cell real --in-loop-controller`` (one bridge reset, the error on
the policy's estimate, the policy's call as success, a retraction after each trial) and
``primlafd train`` in-process (simulation mode: a reset per trial, the ground truth as success;
the in-process runner and the graph give the same outcome for the same parameters and pose, a
test shows it), both 40 x 2 with the default preset at the same run seed. One JSON row per task
to --out: each run's learned skill (its evaluation on 20 fresh poses: by the policy's call and by
the ground truth for the real cell), and over all of the real run's trials the agreement of the
policy's call with the ground truth (false seated, missed seats), the retractions and the
distance of each trial's first pose from the start pose.

    ROS_DOMAIN_ID=77 .venv/bin/python benchmarks/real_cell.py --tasks round,rj45 --seed 22 \\
        --runs /tmp/real_cell --out results/bench_real_cell.jsonl        # ~40 min, 2 cores
    .venv/bin/python benchmarks/real_cell.py --table results/bench_real_cell.jsonl
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def _train(task: str, seed: int, out: Path, real: bool, iterations: int) -> dict:
    cmd = [sys.executable, "-m", "primlafd_ros.cli", "train", "--task", task, "--seed", str(seed),
           "--iterations", str(iterations), "--out", str(out), "--quiet", "--json"]
    cmd += ["--ros", "--cell", "real", "--in-loop-controller"] if real else ["--workers", "2"]
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}")
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    summary["bench_wall_s"] = round(time.perf_counter() - t, 1)
    return summary


def _trials(run: Path) -> tuple[list, list]:
    h = json.loads((run / "history.json").read_text())
    ev = json.loads((run / "evaluation.json").read_text())
    return [t for it in h["iterations"] for t in it["trials"]], ev


def _agreement(trials: list) -> dict:
    a = [t["audit"] for t in trials]
    return {"trials": len(a), "agree": sum(x["policy_success"] == x["truth_success"] for x in a),
            "false_seated": sum(x["policy_success"] and not x["truth_success"] for x in a),
            "missed_seats": sum(x["truth_success"] and not x["policy_success"] for x in a),
            "resets_max": max(x["resets"] for x in a),
            "start_error_mm_max": max(x["start_error_mm"] for x in a),
            "start_error_deg_max": max(x["start_error_deg"] for x in a),
            "retraction_s_median": statistics.median(x["retraction"]["duration_s"] for x in a),
            "wrench_limit_trials": sum(t["termination"] == "fault: wrench_limit" for t in trials)}


def bench(tasks: list[str], seed: int, runs: Path, out: Path, iterations: int) -> None:
    for task in tasks:
        real_dir, sim_dir = runs / f"real_{task}_{seed}", runs / f"sim_{task}_{seed}"
        real = _train(task, seed, real_dir, True, iterations)
        sim = _train(task, seed, sim_dir, False, iterations)
        trials, ev = _trials(real_dir)
        _, sim_ev = _trials(sim_dir)
        ev_trials = ev["trials"]
        row = {"task": task, "seed": seed, "iterations": iterations,
               "real": {"selected_iteration": real.get("selected_iteration"), "eval_policy_call": ev["successes"],
                        "eval_truth": sum(t["audit"]["truth_success"] for t in ev_trials), "eval_trials": len(ev_trials),
                        "training_successes": real["successes"], "wall_s": real["bench_wall_s"]},
               "sim": {"selected_iteration": sim.get("selected_iteration"), "eval_truth": sim_ev["successes"],
                       "eval_trials": len(sim_ev["trials"]), "training_successes": sim["successes"],
                       "wall_s": sim["bench_wall_s"]},
               "agreement": _agreement(trials + ev_trials), "date": time.strftime("%Y-%m-%d")}
        with out.open("a") as f:
            f.write(json.dumps(row) + "\n")
        print(json.dumps(row))


def table(path: Path) -> None:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    print("| task | seed | real cell: learned skill (policy's call / truth, of 20) | sim mode: learned skill | "
          "selected iteration real / sim | training successes real / sim | policy vs truth: agree / false seated / "
          "missed, of trials | resets | first pose from start, max | retraction median | wall real / sim |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        a, re, si = r["agreement"], r["real"], r["sim"]
        print(f"| {r['task']} | {r['seed']} | {re['eval_policy_call']} / {re['eval_truth']} | {si['eval_truth']} | "
              f"{re['selected_iteration']} / {si['selected_iteration']} | {re['training_successes']} / "
              f"{si['training_successes']} | {a['agree']} / {a['false_seated']} / {a['missed_seats']} of {a['trials']} | "
              f"{a['resets_max']} | {a['start_error_mm_max']:.2f} mm, {a['start_error_deg_max']:.2f} deg | "
              f"{a['retraction_s_median']:.1f} s | {re['wall_s'] / 60:.0f} / {si['wall_s'] / 60:.0f} min |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", default="round,rj45")
    ap.add_argument("--seed", type=int, default=22)
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--runs", type=Path, default=Path("/tmp/real_cell"))
    ap.add_argument("--out", type=Path, default=Path("results/bench_real_cell.jsonl"))
    ap.add_argument("--table", type=Path)
    a = ap.parse_args()
    if a.table:
        table(a.table)
        return
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
    bench(a.tasks.split(","), a.seed, a.runs, a.out, a.iterations)


if __name__ == "__main__":
    main()
