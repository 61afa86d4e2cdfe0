"""How the commands print: the training's progress bar, what a guided primitive felt, times
rounded for a reader."""
from __future__ import annotations

import sys


class ProgressBar:
    """One line per training event on a pipe; one line rewritten in place on a terminal."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()

    def __call__(self, e: dict) -> None:
        n, total = e["iteration"], e["iterations"]
        width = 20
        filled = int(width * n / total) if total else width
        best = j_text(e["best_objective"])
        first = e["first_success_iteration"] or "-"
        eta = "" if e.get("eta_s") is None else f"  ETA {int(e['eta_s']) // 60}:{int(e['eta_s']) % 60:02d}"
        line = (f"{e['task']} [{'#' * filled}{'.' * (width - filled)}] {n}/{total}  best J {best}  "
                f"successes {e['successes']}/{e['trials']}  first success {first}{eta}  ({e['state']})")
        if e["state"] == "finished" and e.get("eval_success_rate") is not None:
            line += f"  evaluation {e['eval_success_rate']:.0%}"
        if self.tty:
            self.stream.write("\r" + line.ljust(110) + ("\n" if e["state"] in ("finished", "cancelled") else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def felt(record: dict) -> str:
    """What a guided primitive felt, for the episode's one-line-per-primitive summary."""
    d = record.get("detail") or {}
    if "engagements" in d:
        at = ", ".join(f"{e['t']:.1f} s ({e['depth'] * 1e3:.1f} mm)" for e in d["engagements"])
        return f"  [lead tilt {d['tilt_deg']:.1f} deg; engaged {len(d['engagements'])}x{': ' + at if at else ''}]"
    if "attempt" in d:
        r = (d.get("retries") or [{}])[-1]
        what = "gave up: the search goes on" if r.get("give_up") else "retry in place"
        return f"  [stall {d['attempt']} at depth {1e3 * (r.get('depth') or 0.0):.1f} mm: {what}]"
    if "yaw_alignment_deg" in d:
        return f"  [yaw turned {d['yaw_alignment_deg']:+.1f} deg by the torque]"
    return ""



def interrupted(*_):
    """A signal handler: SIGTERM (a scheduler, ``kill``) and a SIGINT that arrives ignored (a
    script's background job) stop a long command as Ctrl-C does."""
    raise KeyboardInterrupt


def loop_line(loop: dict, scheduling: dict | None) -> str:
    """A real-time episode's 1 kHz loop as its driver saw it (``realtime.LoopTiming.trial``)."""
    steps, stale = max(1, loop.get("steps", 0)), loop.get("stale", 0)
    text = f"real-time loop: {stale} of {steps} steps stale ({100 * stale / steps:.2f} %), {loop.get('overruns', 0)} overruns"
    if "command_period_ms_p50" in loop:
        text += (f"; torque period p50 {loop['command_period_ms_p50']:.2f} / p99 {loop['command_period_ms_p99']:.2f} / "
                 f"max {loop['command_period_ms_max']:.1f} ms, {loop['gaps_over_2ms']} gaps > 2 ms, "
                 f"{loop['gaps_over_5ms']} > 5 ms")
    if scheduling:
        text += f" (bridge: {scheduling['policy']} {scheduling['priority']})"
    return text


#: keys of a command's JSON output that are times in seconds (to the millisecond: the cell's 1 kHz),
#: besides every ``..._s`` key that names a time or a duration (``duration_s``, ``seat_time_p90_s``)
TIME_KEYS = {"t", "t_enter", "t_exit", "sim_s"}


def rounded_times(value, digits: int = 3):
    """``value`` (a command's JSON output) with every time in seconds (:data:`TIME_KEYS`, or a key
    ending ``_s`` that names a time, e.g. ``seat_time_p90_s``) rounded to ``digits`` decimals: 8.6,
    not 8.599999999999998. The run's files (history.json, evaluation.json, bags) keep the values as
    computed."""
    if isinstance(value, dict):
        return {k: (round(v, digits) if isinstance(v, float) and _is_time(k) else rounded_times(v, digits))
                for k, v in value.items()}
    if isinstance(value, list):
        return [rounded_times(v, digits) for v in value]
    return value


def _is_time(key: str) -> bool:
    return key in TIME_KEYS or (key.endswith("_s") and ("time" in key or "duration" in key))


def j_text(value) -> str:
    """An objective value as the commands print it: one decimal, "-" for none yet."""
    return "-" if value is None else f"{value:.1f}"


def objective_scale(objective: str, progress: bool, bonus: float = 100.0) -> str:
    """What a J printed by ``train`` or ``score`` is made of (eq. 8-9; docs/learning.md)."""
    if objective == "time":
        return "J = -(time to seat, s); a failure -(time limit + 10 s)"
    if progress:
        return (f"J = mean log p per state + the closest state's log p under the demonstrations' final states "
                f"+ {bonus:g} if seated (the default preset's scale)")
    return f"J = eq. 8's log p summed over the trial's 10 Hz states + {bonus:g} if seated (the paper's scale)"
