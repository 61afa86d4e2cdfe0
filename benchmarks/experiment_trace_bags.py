"""Re-record the evaluation bag that the experiment's search-trace figures read (issue 35).

A run carried across sittings of the runner by ``experiment_checkpoint.sh`` keeps no trial bags; the trace of
each first-run-seed LfD skill (``traces/<preset>_<task>.png``) reads its first evaluation episode,
``bags/eval_01.mcap``. This re-runs that episode — the run's skill, its policy (time limit and
exits), the evaluation's first pose seed — into the bag, and checks that it reproduces the
evaluation's own record (success, termination, 10 Hz steps); a run that does not is reported and
its bag not written. Then rerun the same ``primlafd experiment`` command to redraw the outputs.

    .venv/bin/python benchmarks/experiment_trace_bags.py --out DIR [--config FILE (default DIR/experiment.json)]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))       # the checkout, not an installed copy

from primlafd_ros.core.learning.skill_file import read_skill  # noqa: E402
from primlafd_ros.learning.experiment import ExperimentConfig  # noqa: E402
from primlafd_ros.learning.experiment.plan import Job  # noqa: E402
from primlafd_ros.core.learning.training_loop import TrialJob  # noqa: E402
from primlafd_ros.learning.training import InProcessTrials  # noqa: E402


def rerecord(run: Path, tasks_file=None) -> dict:
    """Re-run ``run``'s first evaluation episode into its bag; whether it reproduced."""
    ev = json.loads((run / "evaluation.json").read_text())
    first = ev["trials"][0]
    bag = run / first["bag"]
    skill = read_skill(run / "skill.yaml", ev["task"])
    tmp = bag.with_suffix(".tmp.mcap")        # the training loop's own trial runner, into a bag beside it
    o = InProcessTrials(ev["task"], run, skill.policy, tasks_file)([TrialJob(skill.params, first["seed"],
                                                                             str(tmp.relative_to(run)))])[0]
    same = (o.success == first["success"] and o.termination == first["termination"]
            and len(o.states) == first["steps"])
    if same:
        tmp.replace(bag)
    else:
        tmp.unlink(missing_ok=True)
    return {"run": str(run), "reproduced": same, "success": o.success, "termination": o.termination,
            "steps": len(o.states), "recorded": {k: first[k] for k in ("success", "termination", "steps")}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="the experiment's --out")
    ap.add_argument("--config", default=None, help="the experiment's configuration (default: OUT/experiment.json)")
    args = ap.parse_args()
    cfg = ExperimentConfig.load(args.config or Path(args.out) / "experiment.json")
    bad = 0
    for p in cfg.presets:
        for t in cfg.tasks:
            run = Path(args.out) / Job("learn", t, p, "lfd", cfg.seeds[0]).key
            if not (run / "result.json").is_file():
                print(f"{run}: not finished, skipped")
                continue
            if list((run / "bags").glob("eval_*.mcap")):
                continue
            r = rerecord(run, cfg.tasks_file)
            bad += not r["reproduced"]
            print(json.dumps(r), flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
