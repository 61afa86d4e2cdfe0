"""Benchmark (issue 24): training from kinesthetic demonstrations captured from stock recordings
vs from the same people's demonstrations recorded the direct way. In-process, as a user runs it:

1. ``demos record --in-process`` (the simulated person drives the controller's targets; the bag
   holds TCP pose, true hole pose, targets, phase) and ``demos record --in-process --hand`` (the
   same people, seeds 10000+, guiding the teaching handle in teach mode; the bag holds only
   /joint_states, /ft_sensor/wrench, /clock), then ``demos capture`` of the latter;
2. ``train --task round --iterations 40 --trials 2 --seed S --demos DIR`` from each, for each
   preset (default: the demonstration start + LfD objective; paper: LfD objective from a random
   start), one JSON row per training to --out; --table prints them side by side.

    .venv/bin/python benchmarks/kinesthetic.py --seed 24 --out results/bench_kinesthetic.jsonl   # ~15 min, 2 cores
    .venv/bin/python benchmarks/kinesthetic.py --table results/bench_kinesthetic.jsonl
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def cli(*args) -> str:
    env = {**os.environ, "PYTHONPATH": str(REPO)}        # the checkout, not an installed copy
    r = subprocess.run([sys.executable, "-m", "primlafd_ros.cli", *map(str, args)], capture_output=True, text=True,
                       env=env, cwd=REPO)
    if r.returncode != 0:
        raise SystemExit(f"primlafd {' '.join(map(str, args))} failed: {r.stderr.strip()}")
    return r.stdout


def run(seed: int, n: int, workdir: Path, workers: int) -> list[dict]:
    direct, raw, captured = workdir / "direct", workdir / "raw", workdir / "captured"
    cli("demos", "record", "--in-process", "-n", n, "--out", direct, "--json")
    cli("demos", "record", "--in-process", "--hand", "-n", n, "--out", raw, "--json")
    cap = json.loads(cli("demos", "capture", "--bag", *sorted(raw.glob("*.mcap")), "--out", captured, "--json"))
    rows = []
    for preset in ("default", "paper"):
        for source, demos in (("direct", direct), ("captured", captured)):
            out = workdir / f"{preset}_{source}"
            r = json.loads(cli("train", "--task", "round", "--preset", preset, "--iterations", 40, "--trials", 2,
                               "--seed", seed, "--demos", demos, "--out", out, "--workers", workers, "--quiet", "--json"))
            rows.append({"preset": preset, "demonstrations": source, "n": n, "seed": seed,
                         "first_success_iteration": r["first_success_iteration"], "successes": r["successes"],
                         "trials": r["trials"], "eval_success_rate": r["eval_success_rate"],
                         "wall_s": round(r["wall_s"], 1), "capture_s": cap["wall_s"]})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| preset | demonstrations | first success (iteration) | training successes | learned skill, 20 fresh poses |",
             "|---|---|---:|---:|---:|"]
    for r in rows:
        ev = "-" if r["eval_success_rate"] is None else f"{r['eval_success_rate']:.0%}"
        lines.append(f"| {r['preset']} | {r['demonstrations']} ({r['n']}) | {r['first_success_iteration'] or 'none'} "
                     f"| {r['successes']}/{r['trials']} | {ev} |")
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=24, help="run seed of every training (the same for both sources)")
    p.add_argument("-n", type=int, default=10, help="demonstrations of each kind")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--workdir", default=None, help="where the bags and runs go (default: a temporary directory)")
    p.add_argument("--out", default=None, help="append one JSON row per training")
    p.add_argument("--table", default=None, help="print the table of a JSONL file and exit")
    a = p.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if a.table:
        print(table([json.loads(line) for line in Path(a.table).read_text().splitlines() if line.strip()]))
        return 0
    work = Path(a.workdir or tempfile.mkdtemp(prefix="kinesthetic_"))
    rows = run(a.seed, a.n, work, a.workers)
    if a.out:
        with open(a.out, "a") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
