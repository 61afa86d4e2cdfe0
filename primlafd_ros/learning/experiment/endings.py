"""How an experiment's learned skills end, and where each objective sends the search (issue 35).

A finished run's skill is re-run on its own evaluation poses with the time limit and exits it was
learned under (the same poses and physics: the successes must equal ``evaluation.json``'s, said per
run as ``reproduced``), and every episode classed by :func:`~primlafd_ros.learning.failures.classify`
(seated, never touched, never engaged, jammed, ...). With ``training=True`` the run's *training*
trials instead (each iteration's parameters on its trials' seeds), each with the J the optimiser
was told: which kinds of trial the objective ranks high.

Rows go to ``OUT/endings.jsonl`` (:data:`ENDINGS_FILE`, one per run; runs already there are not
re-run); ``REPORT.md`` prints their tables per preset when the file is there
(:func:`endings_sections`). Terminations alone do not show this under the paper's exits: a trial
that never touched and one that searched the whole time both end ``time_limit``.
"""
from __future__ import annotations

import json
import statistics
from collections import Counter
from pathlib import Path

from primlafd_ros.core.learning.demo_prior import RATE_HZ
from primlafd_ros.core.learning.objectives import LfdObjective
from primlafd_ros.core.learning.training_config import PRESETS
from primlafd_ros.learning.failures import CLASSES, classify

ENDINGS_FILE = "endings.jsonl"


def finished_runs(out: Path, preset: str, methods: list[str], seeds: list[int] | None = None) -> list[Path]:
    """The finished runs (``result.json``) of ``preset`` and ``methods``, seed by seed."""
    found = []
    for seed_dir in sorted((Path(out) / "runs" / preset).glob("seed*")):
        if seeds is not None and int(seed_dir.name[4:]) not in seeds:
            continue
        for m in methods:
            found += sorted(p.parent for p in (seed_dir / m).glob("*/result.json"))
    return found


def _name(run: Path) -> dict:
    return {"run": str(run.relative_to(run.parents[4])), "method": run.parent.name,
            "seed": int(run.parents[1].name[4:])}


def _evaluation_and_skill(run: Path):
    """A finished run's ``evaluation.json`` and its skill file, read for the run's task."""
    from primlafd_ros.core.learning.skill_file import read_skill
    ev = json.loads((run / "evaluation.json").read_text())
    return ev, read_skill(run / "skill.yaml", ev["task"])


def skill_endings(run: Path, workers: int = 1) -> dict:
    """One run's skill on its evaluation poses: per-episode classes, and whether the successes
    equal the run's own evaluation."""
    from primlafd_ros.learning.evaluation import evaluate_jobs
    ev, skill = _evaluation_and_skill(run)
    rows = evaluate_jobs([(ev["task"], skill.params, s) for s in ev["seeds"]], workers, policy=skill.policy)
    return {**_name(run), "task": ev["task"], "trials": "skill",
            "exits": "paper" if skill.policy and skill.policy.paper_exits else "default",
            "contact_displacement_mm": round(1e3 * skill.params["contact_displacement"], 2),
            "classes": dict(Counter(classify(r) for r in rows)), "successes": sum(r["success"] for r in rows),
            "evaluation_successes": ev["successes"], "reproduced": sum(r["success"] for r in rows) == ev["successes"],
            "terminations": dict(Counter(r["termination"] for r in rows))}


def training_endings(run: Path, workers: int = 1) -> dict:
    """One run's training trials re-run: per trial its class and the J the optimiser was told."""
    from primlafd_ros.core.params import PrimitiveParams
    from primlafd_ros.learning.evaluation import evaluate_jobs
    h = json.loads((run / "history.json").read_text())
    ev, skill = _evaluation_and_skill(run)
    task = ev["task"]
    trials = [(PrimitiveParams(it["params"]), t) for it in h["iterations"] for t in it["trials"]]
    rows = evaluate_jobs([(task, p, t["seed"]) for p, t in trials], workers, policy=skill.policy)
    per = [{"class": classify(r), "objective": t["objective"], "success": t["success"],
            "duration_s": t["duration_s"]} for r, (_, t) in zip(rows, trials)]
    return {**_name(run), "task": task, "trials": "training", "per_trial": per,
            "reproduced": all(r["success"] == t["success"] for r, (_, t) in zip(rows, trials))}


def read_endings(path: Path) -> list[dict]:
    """The rows of an endings file (none when it is not there)."""
    path = Path(path)
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def add_endings(out: Path, preset: str, methods: list[str], seeds=None, training: bool = False,
                workers: int = 1, path: Path | None = None, log=None) -> list[dict]:
    """Class the finished runs of ``preset`` not yet in the endings file; append them; return the
    preset's rows of that kind (old and new), run by run."""
    path = Path(path) if path else Path(out) / ENDINGS_FILE
    kind = "training" if training else "skill"
    done = {r["run"]: r for r in read_endings(path) if r.get("preset") == preset and r.get("trials", "skill") == kind}
    rows = []
    for run in finished_runs(out, preset, methods, seeds):
        name = _name(run)["run"]
        if name not in done:
            done[name] = {"preset": preset, **(training_endings if training else skill_endings)(run, workers)}
            with open(path, "a") as f:
                f.write(json.dumps(done[name]) + "\n")
            if log:
                log(done[name])
        rows.append(done[name])
    return rows


def skills_table(rows: list[dict]) -> str:
    """Per method: the classes' shares of the skills' evaluation episodes, and delta (eq. 5)."""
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


def log_p_per_state(trial: dict, bonus: float = LfdObjective().success_bonus) -> float:
    """An LfD trial's eq. 8 sum per state: (J - B * success) / its 10 Hz states. Under the summed
    objective a full 20 s failure collects ~200 terms and a success ends early: the per-state
    value says how demonstration-like the states were, whatever the trial's length."""
    states = max(1, round(RATE_HZ * trial["duration_s"]))
    return (trial["objective"] - (bonus if trial["success"] else 0.0)) / states


def training_table(rows: list[dict], summed_lfd: bool = False) -> str:
    """Per method and class: the share of training trials, their duration and the J they were
    told; with ``summed_lfd`` (eq. 8 summed, the paper's J) LfD's log p per state too."""
    lines = ["| method | class | training trials | share | duration, s (median) | J, median | "
             "J, 10th-90th percentile | log p per 10 Hz state (median; LfD, eq. 8 summed) |",
             "|---|---|---:|---:|---:|---:|---|---:|"]
    for m in dict.fromkeys(r["method"] for r in rows):
        per = [t for r in rows if r["method"] == m for t in r["per_trial"]]
        for c in CLASSES:
            ts = [t for t in per if t["class"] == c]
            if not ts:
                continue
            js = sorted(t["objective"] for t in ts)
            q = statistics.quantiles(js, n=10) if len(js) > 1 else [js[0]] * 9
            lines.append(f"| {m} | {c} | {len(ts)} | {100 * len(ts) / len(per):.0f} % | "
                         f"{statistics.median(t['duration_s'] for t in ts):.1f} | {statistics.median(js):.0f} | "
                         f"{q[0]:.0f} .. {q[-1]:.0f} | "
                         + (f"{statistics.median(log_p_per_state(t) for t in ts):.2f} |"
                            if summed_lfd and m == "lfd" else "– |"))
        rs = [r for r in rows if r["method"] == m]
        lines.append(f"| {m} | (reproduced) | {sum(r['reproduced'] for r in rs)}/{len(rs)} runs | | | | | |")
    return "\n".join(lines)


def endings_sections(out: Path, preset: str) -> list[str]:
    """REPORT lines for ``preset`` from ``OUT/endings.jsonl``, where there is one."""
    rows = [r for r in read_endings(Path(out) / ENDINGS_FILE) if r.get("preset") == preset]
    skills = [r for r in rows if r.get("trials", "skill") == "skill"]
    training = [r for r in rows if r.get("trials") == "training"]
    lines = []
    if skills:
        lines += ["How the learned skills' evaluation episodes end (each skill re-run on its evaluation poses and "
                  "classed: learning/failures.py; `reproduced`: the re-run seats what the evaluation did):", "",
                  skills_table(skills), ""]
    if training:
        lines += ["Where the objective sends the search: the training trials re-run and classed, with the J the "
                  "optimiser was told for each:", "",
                  training_table(training, summed_lfd=not PRESETS.get(preset, {}).get("progress", True)), ""]
    return lines
