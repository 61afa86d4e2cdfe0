"""How the experiment's learned skills end (issue 35): each finished run's skill re-run on its own
evaluation poses with the time limit and exits it was learned under, every episode classified
(:mod:`primlafd_ros.learning.failures`: seated, never touched, never engaged, jammed, ...).

    .venv/bin/python benchmarks/experiment_endings.py --out /work/exp/experiment --preset paper \\
        --methods lfd,time --jsonl results/experiment_endings.jsonl

The re-run is the run's own evaluation (same poses, same physics): the number seated must equal
``evaluation.json``'s, and the benchmark says so per run (``reproduced``). Prints a markdown table
per method: the classes' shares, and the learned contact displacement delta (eq. 5) of the skills.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from primlafd_ros.core.skill_file import read_skill  # noqa: E402
from primlafd_ros.learning.evaluation import evaluate_jobs  # noqa: E402
from primlafd_ros.learning.failures import CLASSES, classify  # noqa: E402


def runs(out: Path, preset: str, methods: list[str], seeds: list[int] | None) -> list[Path]:
    """The finished runs (``result.json``) of ``preset`` and ``methods``, seed by seed."""
    found = []
    for seed_dir in sorted((out / "runs" / preset).glob("seed*")):
        if seeds is not None and int(seed_dir.name[4:]) not in seeds:
            continue
        for m in methods:
            found += sorted(p.parent for p in (seed_dir / m).glob("*/result.json"))
    return found


def endings(run: Path, workers: int) -> dict:
    """One run's skill on its evaluation poses: per-episode classes, and whether the successes
    equal the run's own evaluation."""
    ev = json.loads((run / "evaluation.json").read_text())
    skill = read_skill(run / "skill.yaml", ev["task"])
    rows = evaluate_jobs([(ev["task"], skill.params, s) for s in ev["seeds"]], workers, policy=skill.policy)
    classes = [classify(r) for r in rows]
    return {"run": str(run.relative_to(run.parents[4])), "task": ev["task"], "method": run.parent.name,
            "seed": int(run.parents[1].name[4:]), "exits": "paper" if skill.policy and skill.policy.paper_exits
            else "default", "contact_displacement_mm": round(1e3 * skill.params["contact_displacement"], 2),
            "classes": dict(Counter(classes)), "successes": sum(r["success"] for r in rows),
            "evaluation_successes": ev["successes"], "reproduced": sum(r["success"] for r in rows) == ev["successes"],
            "terminations": dict(Counter(r["termination"] for r in rows))}


def table(rows: list[dict]) -> str:
    lines = ["| method | runs | episodes | " + " | ".join(CLASSES) + " | delta, mm (median of the skills) "
             "| reproduced |",
             "|---|---:|---:|" + "---:|" * len(CLASSES) + "---:|---:|"]
    for m in dict.fromkeys(r["method"] for r in rows):
        rs = [r for r in rows if r["method"] == m]
        c = sum((Counter(r["classes"]) for r in rs), Counter())
        n = sum(c.values())
        lines.append(f"| {m} | {len(rs)} | {n} | " + " | ".join(f"{100 * c.get(k, 0) / n:.0f} %" for k in CLASSES)
                     + f" | {statistics.median(r['contact_displacement_mm'] for r in rs):.1f} | "
                     f"{sum(r['reproduced'] for r in rs)}/{len(rs)} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="the experiment's --out directory")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--methods", default="lfd,time")
    ap.add_argument("--seeds", default=None, help="run seeds, comma list (default: all there)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--jsonl", default=None, help="append one line per run here")
    args = ap.parse_args()
    out = Path(args.out)
    seeds = None if args.seeds is None else [int(s) for s in args.seeds.split(",")]
    todo = runs(out, args.preset, args.methods.split(","), seeds)
    if not todo:
        print(f"experiment_endings: no finished {args.preset} runs of {args.methods} in {out}", file=sys.stderr)
        return 2
    rows = []
    for run in todo:
        rows.append(endings(run, args.workers))
        print(json.dumps(rows[-1]), file=sys.stderr)
        if args.jsonl:
            with open(args.jsonl, "a") as f:
                f.write(json.dumps({"preset": args.preset, **rows[-1]}) + "\n")
    print(f"## preset `{args.preset}`: how the learned skills' evaluation episodes end\n")
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
