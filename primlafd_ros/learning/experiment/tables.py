"""The experiment's table (``table.md``, ``table.csv``) and figures (``figure.png``,
``curves.png``, ``similarity.png``, the learned skills' search traces)."""
from __future__ import annotations

import csv
import statistics
from pathlib import Path

import numpy as np

from primlafd_ros.core.learning.significance import t_interval
from primlafd_ros.core.tasks.similarity import distance_matrix
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.learning.experiment.config import LABELS, TRANSFER, ExperimentConfig
from primlafd_ros.learning.experiment.plan import Job
from primlafd_ros.learning.experiment.results import Cell, RunRow, mean_std
from primlafd_ros.learning.plots import load_history, plot_search_trace, plot_similarity, pyplot


#: a method's colour in every figure; a preset's bars (hatch, alpha), the others solid
COLOURS = {"time": "tab:gray", "lfd": "tab:blue", "nosim": "tab:orange", "full": "tab:green"}
PRESET_STYLE = {"paper": ("//", 0.55), "learner": ("..", 0.75)}


def _fmt_first(c: Cell) -> str:
    if c.never == len(c.firsts):
        return "★"
    m, s = mean_std(c.firsts)
    txt = f"{m:.1f}" if len(c.firsts) > 1 else f"{m:.0f}"
    if len(c.firsts) > 1:
        txt += f" ± {s:.1f}"
    if c.never:
        txt += f" ({c.never}★)"
    return txt


def _fmt_rate(c: Cell) -> str:
    m, s = mean_std(c.rates)
    if m is None:
        return "-"
    return f"{100 * m:.0f} %" + (f" ± {100 * s:.0f}" if len(c.rates) > 1 else "")


def _r(x, nd):
    return "" if x is None else round(x, nd)


def _fmt_interval(c: Cell) -> str:
    flo, fhi = t_interval(c.counted_firsts)
    rlo, rhi = t_interval(c.rates)
    f = "-" if flo is None else f"{max(1.0, flo):.0f}-{min(c.limit + 1.0, fhi):.0f}"
    r = "-" if rlo is None else f"{100 * max(0.0, rlo):.0f}-{100 * min(1.0, rhi):.0f} %"
    return f"{f} / {r}"


def write_table(cfg: ExperimentConfig, cs: dict, out: Path) -> tuple[str, str]:
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["preset", "method", "task", "seeds", "first_success_per_seed", "first_success_mean",
                    "first_success_std", "runs_without_success", "success_rate_per_seed", "success_rate_mean",
                    "success_rate_std", "first_success_ci95_low", "first_success_ci95_high",
                    "success_rate_ci95_low", "success_rate_ci95_high"])
        for (p, m, t), c in cs.items():
            fm, fs = mean_std(c.firsts)
            rm, rsd = mean_std(c.rates)
            flo, fhi = t_interval(c.counted_firsts)
            rlo, rhi = t_interval(c.rates)
            w.writerow([p, LABELS[m], t, " ".join(map(str, cfg.seeds)),
                        " ".join("*" if x is None else str(x) for x in c.firsts),
                        _r(fm, 2), _r(fs, 2), c.never,
                        " ".join("" if x is None else f"{x:.2f}" for x in c.rates),
                        _r(rm, 4), _r(rsd, 4), _r(flo, 2), _r(fhi, 2),
                        _r(None if rlo is None else max(0.0, rlo), 4), _r(None if rhi is None else min(1.0, rhi), 4)])
    lines = [f"# Prim-LAfD experiment: {len(cfg.tasks)} tasks, {cfg.iterations} iterations x "
             f"{cfg.trials_per_iteration} trials, skill evaluated on {cfg.evaluation_trials} fresh poses, "
             f"run seed(s) {', '.join(map(str, cfg.seeds))}", "",
             "Each cell: iterations to the first success (★: none within "
             f"{cfg.iterations}) / success rate of the learned skill; mean ± sd over seeds where there are several.", ""]
    for p in cfg.presets:
        lines += [f"## preset `{p}`", "", "| task | " + " | ".join(LABELS[m] for m in cfg.methods) + " |",
                  "|---|" + "---:|" * len(cfg.methods)]
        for t in cfg.tasks:
            lines.append(f"| {t} | " + " | ".join(f"{_fmt_first(cs[(p, m, t)])} / {_fmt_rate(cs[(p, m, t)])}"
                                                   for m in cfg.methods) + " |")
        med = []
        for m in cfg.methods:
            cc = [cs[(p, m, t)] for t in cfg.tasks]
            firsts = [f for c in cc for f in c.counted_firsts]
            rates = [r for c in cc for r in c.rates if r is not None]
            med.append(f"{statistics.median(firsts):.0f} / {100 * statistics.median(rates):.0f} %" if rates else "-")
        lines += ["| **median** | " + " | ".join(med) + " |", ""]
        if len(cfg.seeds) > 1:
            lines += [f"95 % interval over the {len(cfg.seeds)} seeds (Student t, {len(cfg.seeds) - 1} degrees of "
                      "freedom; success clipped to 0-100 %): iterations to the first success (none counted as "
                      f"{cfg.iterations + 1}) / success rate", "",
                      "| task | " + " | ".join(LABELS[m] for m in cfg.methods) + " |", "|---|" + "---:|" * len(cfg.methods)]
            for t in cfg.tasks:
                lines.append(f"| {t} | " + " | ".join(_fmt_interval(cs[(p, m, t)]) for m in cfg.methods) + " |")
            lines.append("")
    lines.append(f"(median over tasks and seeds; a run with no success counts as {cfg.iterations + 1} iterations)")
    md = "\n".join(lines) + "\n"
    (out / "table.md").write_text(md)
    return str(out / "table.md"), str(out / "table.csv")


def write_figure(cfg: ExperimentConfig, cs: dict, out: Path) -> str:
    """The paper's results figure: learning (Time, LfD) and generalisation (LfD, NoSim, Full),
    iterations to the first success above, success rate below; presets side by side (hatched:
    paper, dotted: learner, solid: the others)."""
    plt = pyplot()
    panels = [("learning", [m for m in ("time", "lfd") if m in cfg.methods]),
              ("generalisation", [m for m in ("lfd", "nosim", "full") if m in cfg.methods])]
    panels = [p for p in panels if p[1] and (p[0] == "learning" or set(p[1]) & set(TRANSFER))]
    fig, axes = plt.subplots(2, len(panels), figsize=(8 * len(panels), 8), squeeze=False)
    x = np.arange(len(cfg.tasks))
    for col, (title, methods) in enumerate(panels):
        bars = [(p, m) for m in methods for p in cfg.presets]
        width = 0.8 / len(bars)
        for b, (p, m) in enumerate(bars):
            off = (b - (len(bars) - 1) / 2) * width
            cc = [cs[(p, m, t)] for t in cfg.tasks]
            hatch, alpha = PRESET_STYLE.get(p, (None, 0.95))
            label = f"{LABELS[m]} ({p})"
            firsts = [c.first_for_ranking for c in cc]
            fsd = [(mean_std(c.firsts)[1] or 0.0) for c in cc]
            ax = axes[0, col]
            ax.bar(x + off, firsts, width, yerr=fsd if len(cfg.seeds) > 1 else None, color=COLOURS[m],
                   alpha=alpha, hatch=hatch, edgecolor="k", lw=0.4, label=label)
            for xi, c in zip(x, cc):
                if c.never == len(c.firsts):
                    ax.text(xi + off, cfg.iterations + 1.5, "★", ha="center", fontsize=9)
            ax = axes[1, col]
            rates = [100 * (c.rate_mean or 0.0) for c in cc]
            rsd = [100 * (mean_std(c.rates)[1] or 0.0) for c in cc]
            ax.bar(x + off, rates, width, yerr=rsd if len(cfg.seeds) > 1 else None, color=COLOURS[m],
                   alpha=alpha, hatch=hatch, edgecolor="k", lw=0.4, label=label)
        axes[0, col].set(title=f"{title}: iterations to the first success (★: none)",
                         ylim=(0, 1.45 * (cfg.iterations + 2)),    # room for the legend above the bars
                         ylabel="iterations")
        axes[1, col].set(title=f"{title}: success rate of the learned skill ({cfg.evaluation_trials} trials)",
                         ylim=(0, 105), ylabel="success, %")
        for r in (0, 1):
            axes[r, col].set_xticks(x, cfg.tasks, rotation=30, ha="right")
            axes[r, col].grid(axis="y", alpha=0.3)
        axes[0, col].legend(fontsize=7, ncol=len(methods), loc="upper center")
    fig.suptitle(f"Prim-LAfD experiment — run seed(s) {', '.join(map(str, cfg.seeds))}; hatched: preset paper, dotted: learner")
    fig.tight_layout()
    path = out / "figure.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def write_curves(cfg: ExperimentConfig, rows: list[RunRow], out: Path) -> str:
    """Learning curves: training successes so far against iteration, mean over tasks and seeds."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(cfg.presets), figsize=(6.5 * len(cfg.presets), 4.5), squeeze=False)
    for ax, p in zip(axes[0], cfg.presets):
        for m in cfg.methods:
            curves = [r.cumulative_successes for r in rows if (r.preset, r.method) == (p, m)]
            if not curves:
                continue
            n = max(len(c) for c in curves)
            arr = np.array([c + [c[-1]] * (n - len(c)) for c in curves], dtype=float)
            it = np.arange(1, n + 1)
            style = {"time": "--", "lfd": "-", "nosim": ":", "full": "-."}[m]     # tells overlapping curves apart
            ax.plot(it, arr.mean(axis=0), style, color=COLOURS[m], lw=1.8, label=LABELS[m])
            ax.fill_between(it, arr.min(axis=0), arr.max(axis=0), color=COLOURS[m], alpha=0.12)
        ax.set(title=f"preset {p}: mean over tasks and seeds (band: min-max)",
               xlabel="iteration", ylabel=f"training successes so far ({cfg.trials_per_iteration} trials per iteration)")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    path = out / "curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def write_similarity(cfg: ExperimentConfig, out: Path) -> str:
    lib = TaskLibrary.load(cfg.tasks_file)
    holes = [lib[t].hole for t in cfg.tasks]
    return plot_similarity(list(cfg.tasks), holes, distance_matrix(holes), out / "similarity.png")


def write_traces(cfg: ExperimentConfig, out: Path) -> list[str]:
    """The search trace (Lissajous, eq. 6) of each learned LfD skill, first run seed, each preset."""
    paths = []
    tdir = out / "traces"
    tdir.mkdir(exist_ok=True)
    for p in cfg.presets:
        for t in cfg.tasks:
            run = out / Job("learn", t, p, "lfd", cfg.seeds[0]).key
            tmp = tdir / f"_{p}_{t}"
            tmp.mkdir(exist_ok=True)
            got = plot_search_trace(load_history(run), run, tmp, cfg.tasks_file)
            if got:
                dest = tdir / f"{p}_{t}.png"
                Path(got).replace(dest)
                paths.append(str(dest))
            tmp.rmdir()
    return paths
