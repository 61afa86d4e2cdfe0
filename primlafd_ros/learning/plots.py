"""``primlafd plot RUN_DIR``: PNGs of a training run (matplotlib, no screen needed).

* ``objective.png`` — each trial's J and the iteration mean per iteration, and the best so far;
* ``success.png`` — successful trials per iteration and the cumulative count, first success marked;
* ``time_to_seat.png`` — each seated trial's time to seat per iteration (a re-run of the start or
  of a candidate marked), the start's median on its pool, and the evaluation's medians of the
  start and the learned skill (what the default's second term learns, issue 45);
* ``search_trace.png`` — the learned skill's peg-tip path in the true hole frame (x, y in mm),
  coloured by primitive, over the hole's outline: from the first evaluation bag (else the best
  iteration's first trial).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from primlafd_ros.core.tasks.similarity import turning_function
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.recording.ingestion import load_trajectory

PHASE_COLOURS = {"alignment": "tab:gray", "contact": "tab:blue", "search": "tab:orange",
                 "engaged": "tab:red", "insertion": "tab:green",     # engaged: the guided search felt the opening
                 "recovery": "tab:purple"}                           # a stalled insertion backing off (core.recovery)


def pyplot():
    """matplotlib's pyplot on the Agg backend (no screen needed). Imported here, not at module
    level: the backend must be chosen before pyplot is first imported, and the import costs
    0.85 s that listing tasks or reading a run need not pay."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(plt, fig, path: Path) -> str:
    """Lay out, write at 110 dpi and close a figure; its path."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def load_history(run_dir: str | Path) -> dict:
    path = Path(run_dir) / "history.json"
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{run_dir} is not a training run: cannot read {path}: {exc}") from None


def plot_objective(history: dict, out: Path) -> str:
    plt = pyplot()
    its = history["iterations"]
    fig, ax = plt.subplots(figsize=(7, 4))
    for it in its:
        js = [t["objective"] for t in it["trials"]]
        colours = ["tab:green" if t["success"] else "tab:red" for t in it["trials"]]
        ax.scatter([it["iteration"]] * len(js), js, c=colours, s=14, alpha=0.7, zorder=2)
    x = [it["iteration"] for it in its]
    ax.plot(x, [it["objective"] for it in its], "-", color="tab:blue", lw=1, label="iteration mean J")
    ax.plot(x, [it["best_objective"] for it in its], "-", color="black", lw=2, label="best so far")
    cfg = history["config"]
    ax.set(xlabel="iteration", ylabel="J", title=f"{cfg['task']}: objective ({cfg['objective']}); "
           f"trials green = success, red = failure")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    return _save(plt, fig, out / "objective.png")


def plot_success(history: dict, out: Path) -> str:
    plt = pyplot()
    its = history["iterations"]
    x = np.array([it["iteration"] for it in its])
    s = np.array([it["successes"] for it in its])
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.bar(x, s, color="tab:green", label="successful trials")
    ax2 = ax.twinx()
    ax2.step(x, np.cumsum(s), where="mid", color="black", label="cumulative")
    first = history.get("first_success_iteration")
    if first:
        ax.axvline(first, color="tab:red", ls="--", lw=1, label=f"first success ({first})")
    ev = history.get("evaluation") or {}
    cfg = history["config"]
    title = f"{cfg['task']} ({cfg['objective']}): successes per iteration"
    if ev.get("success_rate") is not None:
        title += f"; learned skill {ev['successes']}/{ev['trials']} on fresh poses"
    ax.set(xlabel="iteration", ylabel=f"successes of {cfg['trials_per_iteration']}", title=title,
           ylim=(0, cfg["trials_per_iteration"] + 0.2))
    ax2.set_ylabel("cumulative")
    ax.legend(loc="upper left")
    return _save(plt, fig, out / "success.png")


def plot_time_to_seat(history: dict, out: Path) -> str:
    plt = pyplot()
    its = history["iterations"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    pool = history.get("start_iterations") or 0
    for it in its:
        t = [tr["duration_s"] for tr in it["trials"] if tr["success"]]
        colour = "tab:gray" if it["iteration"] <= pool else ("tab:purple" if it.get("retest_of") else "tab:blue")
        ax.scatter([it["iteration"]] * len(t), t, s=14, color=colour, alpha=0.8, zorder=2)
    start = [tr["duration_s"] for it in its[:pool] for tr in it["trials"] if tr["success"]]
    if start:
        ax.axhline(float(np.median(start)), color="tab:gray", ls="--", lw=1,
                   label=f"start on its pool, median {np.median(start):.1f} s")
    ev = history.get("evaluation") or {}
    for key, colour, name in ((ev.get("start"), "black", "start"), (ev, "tab:green", "learned skill")):
        if key and key.get("seated_time_s_median") is not None:
            ax.axhline(key["seated_time_s_median"], color=colour, lw=1.5,
                       label=f"{name} on fresh poses, median {key['seated_time_s_median']:.1f} s")
    ax.scatter([], [], s=14, color="tab:blue", label="candidates (purple: re-run to verify)")
    cfg = history["config"]
    ax.set(xlabel="iteration", ylabel="time to seat, s", ylim=(0, cfg.get("episode_time_limit", 20.0) + 0.5),
           title=f"{cfg['task']}: time to seat of each seated trial (grey: the start's pool)")
    ax.legend(loc="upper right", fontsize=7)
    ax.grid(alpha=0.3)
    return _save(plt, fig, out / "time_to_seat.png")


def plot_search_trace(history: dict, run_dir: Path, out: Path, tasks_file=None) -> str | None:
    plt = pyplot()
    bags = sorted((run_dir / "bags").glob("eval_[0-9]*.mcap"))        # the skill's, not eval_start_*
    if not bags and history.get("best_iteration"):
        bags = sorted((run_dir / "bags").glob(f"iter_{history['best_iteration']:03d}_trial_*.mcap"))
    if not bags:
        return None
    traj = load_trajectory(bags[0])
    task = TaskLibrary.load(tasks_file)[history["config"]["task"]]
    xy = traj.position[:, :2] * 1e3
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    hole = np.vstack([task.hole, task.hole[:1]]) * 1e3
    ax.fill(hole[:, 0], hole[:, 1], color="0.9", zorder=0)
    ax.plot(hole[:, 0], hole[:, 1], "k-", lw=1.5, label="hole outline")
    phases = traj.phase or ["?"] * len(xy)
    for name, colour in PHASE_COLOURS.items():
        idx = [i for i, p in enumerate(phases) if p == name]
        if idx:
            ax.plot(xy[idx, 0], xy[idx, 1], ".", ms=3, color=colour, label=name)
    ax.plot(xy[:, 0], xy[:, 1], "-", lw=0.4, color="0.4", zorder=1)
    ax.plot(*xy[-1], "x", color="tab:red", ms=8, label="end")
    span = max(np.abs(hole).max(), 1.0) * 1.6
    near = np.all(np.abs(xy) < 3 * span, axis=1)
    lim = max(span, float(np.abs(xy[near]).max()) * 1.1 if near.any() else span)
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), aspect="equal", xlabel="x in the true hole frame, mm",
           ylabel="y, mm", title=f"{task.name}: learned skill, {bags[0].name}")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return _save(plt, fig, out / "search_trace.png")


def plot_run(run_dir: str | Path, tasks_file=None) -> list[str]:
    run = Path(run_dir)
    history = load_history(run)
    if not history.get("iterations"):
        raise ValueError(f"{run} has no finished iteration to plot yet")
    out = run / "plots"
    out.mkdir(exist_ok=True)
    paths = [plot_objective(history, out), plot_success(history, out), plot_time_to_seat(history, out)]
    trace = plot_search_trace(history, run, out, tasks_file)
    return paths + ([trace] if trace else [])


def plot_similarity(names, holes, distances, out_png) -> str:
    """``primlafd similarity --plot``: the distance matrix as a heat map, and each shape's outline
    and turning function (Theta(s) - Theta(0) over the perimeter-normalised arc length)."""
    plt = pyplot()
    n = len(names)
    fig = plt.figure(figsize=(13, 6))
    ax = fig.add_axes([0.09, 0.16, 0.38, 0.76])
    im = ax.imshow(distances, cmap="viridis_r")
    ax.set_xticks(range(n), names, rotation=45, ha="right")
    ax.set_yticks(range(n), names)
    for i in range(n):
        for j in range(n):
            ax.text(j, i, f"{distances[i][j]:.2f}", ha="center", va="center", fontsize=8,
                    color="white" if distances[i][j] > 0.6 * np.max(distances) else "black")
    fig.colorbar(im, ax=ax, fraction=0.046, label="turning-function L1 distance")
    ax.set_title("hole-shape distance (Arkin et al. 1991)")
    tf_ax = fig.add_axes([0.57, 0.12, 0.41, 0.8])
    cmap = plt.get_cmap("tab10")
    for k, (name, hole) in enumerate(zip(names, holes)):
        tf = turning_function(hole, name)
        s = np.append(tf.breaks, 1.0)
        theta = np.append(tf.angles, tf.angles[-1]) - tf.angles[0]
        tf_ax.step(s, np.degrees(theta), where="post", color=cmap(k % 10), label=name)
        inset = fig.add_axes([0.575 + 0.05 * (k % 8), 0.80 - 0.07 * (k // 8), 0.045, 0.09])
        h = np.vstack([hole, hole[:1]])
        inset.plot(h[:, 0], h[:, 1], color=cmap(k % 10))
        inset.set_aspect("equal")
        inset.axis("off")
    tf_ax.set_xlabel("arc length / perimeter")
    tf_ax.set_ylabel("tangent angle - initial, deg")
    tf_ax.set_ylim(-60, 470)
    tf_ax.legend(loc="lower right", fontsize=8)
    tf_ax.set_title("turning functions")
    Path(out_png).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return str(out_png)
