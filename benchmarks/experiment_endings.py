"""How the experiment's learned skills end (issue 35): each finished run's skill re-run on its own
evaluation poses with the time limit and exits it was learned under, every episode classified
(:mod:`primlafd_ros.learning.experiment.endings`, :mod:`primlafd_ros.learning.failures`).

    .venv/bin/python benchmarks/experiment_endings.py --out /work/exp/experiment --preset paper --methods lfd,time
    .venv/bin/python benchmarks/experiment_endings.py --out /work/exp/experiment --preset paper --methods lfd --training

Rows go to OUT/endings.jsonl (or --jsonl); runs already there are not re-run, so it can be run
while the experiment goes on. The experiment's REPORT.md prints the tables when its outputs are
written next (``primlafd experiment`` with the same --config and --out: nothing left to run, it
writes the outputs). Prints the markdown table: per method the classes' shares and the skills'
contact displacement delta (eq. 5); with ``--training`` the training trials' classes, durations
and the J the optimiser was told per class.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from primlafd_ros.learning.experiment.endings import (  # noqa: E402
    ENDINGS_FILE,
    add_endings,
    skills_table,
    training_table,
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="the experiment's --out directory")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--methods", default="lfd,time")
    ap.add_argument("--seeds", default=None, help="run seeds, comma list (default: all there)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--training", action="store_true", help="the training trials and their J, not the skills")
    ap.add_argument("--jsonl", default=None, help=f"the endings file (default OUT/{ENDINGS_FILE})")
    args = ap.parse_args()
    seeds = None if args.seeds is None else [int(s) for s in args.seeds.split(",")]
    rows = add_endings(Path(args.out), args.preset, args.methods.split(","), seeds, args.training, args.workers,
                       args.jsonl, log=lambda row: print(json.dumps(row)[:300], file=sys.stderr))
    if not rows:
        print(f"experiment_endings: no finished {args.preset} runs of {args.methods} in {args.out}", file=sys.stderr)
        return 2
    if args.training:
        print(f"## preset `{args.preset}`: the training trials, by how they ended, and their J\n")
        print(training_table(rows))
    else:
        print(f"## preset `{args.preset}`: how the learned skills' evaluation episodes end\n")
        print(skills_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
