"""``primlafd experiment`` end to end on a tiny configuration: the jobs, the resume, the outputs,
and that every number in the table is the run's own history."""
from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest
import yaml

from primlafd_ros.cli import main
from primlafd_ros.learning.experiment import ExperimentConfig, ExperimentError, plan, run_experiment
from primlafd_ros.core.resources import config_path

REPO = Path(__file__).resolve().parent.parent

#: config/experiment_quick.yaml (all four methods), with fewer iterations and evaluation trials,
#: three of its four tasks (L = 1: Full one source, NoSim two) and two of its three arms (learner
#: is default's code path from another initial design) so that the suite stays fast
QUICK_OVERRIDES = {"iterations": 2, "evaluation_trials": 1, "seeds": [1], "workers": 2,
                   "presets": ["paper", "default"], "tasks": ["triangle", "rectangle", "parallelogram"], "L": 1}
#: a smaller one for the tests that need their own experiment
TINY = {"tasks": ["triangle", "rectangle"], "presets": ["default", "paper"], "methods": ["time", "lfd", "nosim", "full"],
        "seeds": [1], "iterations": 2, "trials_per_iteration": 2, "evaluation_trials": 2, "demonstrations": 10,
        "L": 1, "workers": 2}


def _write(tmp: Path, d: dict) -> Path:
    p = tmp / "exp.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("experiment")
    cfg = ExperimentConfig.load(config_path("experiment_quick.yaml"), **QUICK_OVERRIDES)
    assert len(cfg.tasks) == 3 and cfg.L == 1 and set(cfg.presets) == {"paper", "default"}
    out = tmp / "out"
    log = []
    summary = run_experiment(cfg, out, log=log.append)
    return cfg, out, summary, log


def test_every_job_ran_and_every_output_is_written(experiment):
    cfg, out, summary, log = experiment
    assert summary["failed"] == {}
    n = len(cfg.tasks)
    assert summary["jobs"] == n + 2 * 2 * n + 2 * 2 * n == len(plan(cfg))
    for name in ("table.md", "table.csv", "figure.png", "curves.png", "similarity.png", "REPORT.md"):
        assert (out / name).stat().st_size > 0, name
    assert sorted(p.name for p in (out / "traces").glob("*.png")) == sorted(
        f"{p}_{t}.png" for p in cfg.presets for t in cfg.tasks)
    for preset in cfg.presets:
        for method in cfg.methods:
            for task in cfg.tasks:
                run = out / "runs" / preset / "seed1" / method / task
                bags = list((run / "bags").glob("*.mcap"))
                assert len(bags) == 2 * 2 + cfg.evaluation_trials, f"{run}: a bag per training and evaluation trial"
    report = (out / "REPORT.md").read_text()
    for claim in ("LfD beats Time", "Time finds no success", "LfD reaches a successful trial on all tasks",
                  "Full needs fewer iterations", "Full beats NoSim"):
        assert report.count(claim) == 2, claim             # judged once per preset
    # both presets' 2 iterations are chosen before the objective has a say (the paper's 10 random
    # points, the default's demonstration start), the same for every task under the paper's
    assert report.count("LfD and Time ran the same parameters for their first 2-2 iterations") == 2
    assert report.count("the 3 pairs hold 1 independent initial designs") == 1
    assert report.count("First points across tasks") == 2 and "LfD 0.000" in report   # the paper's shared design


def test_first_point_spread_is_zero_for_one_shared_first_point_and_grows_with_their_distance():
    from primlafd_ros.core.params import SPECS
    from primlafd_ros.learning.experiment.results import RunRow, first_point_spread
    lo, hi = SPECS["search_amplitude_x"].low, SPECS["search_amplitude_x"].high

    def row(task, seed, x):
        return RunRow("learner", "nosim", task, seed, None, 0.0, [], {}, {}, [{"search_amplitude_x": x}])
    same = [row(t, 0, 0.5 * (lo + hi)) for t in ("round", "triangle", "rj45")]
    assert first_point_spread(same, "learner", "nosim") == 0.0
    apart = [row("round", 0, lo), row("triangle", 0, hi), row("round", 1, lo), row("triangle", 1, lo)]
    assert first_point_spread(apart, "learner", "nosim") == pytest.approx(0.5)     # median of 1.0 and 0.0
    assert first_point_spread(apart, "learner", "full") is None


def test_table_numbers_are_the_runs_own_history(experiment):
    cfg, out, _, _ = experiment
    rows = list(csv.DictReader((out / "table.csv").open()))
    assert len(rows) == len(cfg.presets) * len(cfg.methods) * len(cfg.tasks)
    labels = {"Time": "time", "LfD": "lfd", "NoSim": "nosim", "Full": "full"}
    for r in rows:
        h = json.loads((out / "runs" / r["preset"] / "seed1" / labels[r["method"]] / r["task"] / "history.json").read_text())
        first = next((it["iteration"] for it in h["iterations"] if it["successes"] > 0), None)
        assert r["first_success_per_seed"] == ("*" if first is None else str(first))
        ev = h["evaluation"]
        assert ev["trials"] == cfg.evaluation_trials
        assert float(r["success_rate_mean"]) == pytest.approx(ev["successes"] / ev["trials"])
        assert h["config"]["seed"] == 1 and h["config"]["iterations"] == cfg.iterations
    md = (out / "table.md").read_text()
    assert "## preset `default`" in md and "## preset `paper`" in md


def test_transfer_uses_the_other_tasks_skills_of_the_same_preset(experiment):
    cfg, out, _, _ = experiment
    for preset in cfg.presets:
        for method in ("nosim", "full"):
            for task in cfg.tasks:
                run = out / "runs" / preset / "seed1" / method / task
                result = json.loads((run / "result.json").read_text())
                other = [t for t in cfg.tasks if t != task]
                src = result["source_tasks"]
                assert set(src) <= set(other) and len(src) == (cfg.L if method == "full" else len(other))
                h = json.loads((run / "history.json").read_text())
                assert h["search_space_source"] == f"{method} from {', '.join(src)}"
                for t in src:                        # the box holds every source skill
                    skill = yaml.safe_load((out / "runs" / preset / "seed1" / "lfd" / t / "skill.yaml").read_text())
                    for name, (lo, hi) in h["search_space"].items():
                        value = skill["params"].get(name, 0.0)      # absent: the extension off (paper)
                        assert lo - 1e-9 <= value <= hi + 1e-9, (t, name)


def test_rerun_redoes_nothing_and_a_lost_result_reruns_only_its_job(experiment, tmp_path):
    cfg, original, _, _ = experiment
    out = tmp_path / "out"                  # a copy: the module's experiment stays as it ran, for the others
    shutil.copytree(original, out)
    hist = out / "runs/default/seed1/lfd/triangle/history.json"
    before = hist.read_text()
    again = run_experiment(cfg, out, log=lambda *_: None)
    assert again["ran"] == 0 and again["failed"] == {}
    (out / "runs/paper/seed1/time/rectangle/result.json").unlink()
    third = run_experiment(cfg, out, log=lambda *_: None)
    assert third["ran"] == 1
    assert (out / "runs/paper/seed1/time/rectangle/result.json").exists()
    assert hist.read_text() == before
    timing = json.loads((out / "timing.json").read_text())
    # the rerun with nothing left rewrote the outputs and is not a sitting
    assert [s["jobs_run"] for s in timing["sittings"]] == [len(plan(cfg)), 1]
    arms = timing["arms"]                                  # per arm: its jobs and their own wall times
    assert set(arms) == {*cfg.presets, "demonstrations"} and sum(a["jobs"] for a in arms.values()) == len(plan(cfg))
    walls = [json.loads(r.read_text())["wall_s"] for r in (out / "runs" / "paper").rglob("result.json")]
    assert arms["paper"]["job_wall_s"] == pytest.approx(sum(walls), abs=0.1 * len(walls))
    assert "Per arm" in (out / "REPORT.md").read_text()


def test_the_endings_of_skills_and_training_trials_are_classed_reproduced_and_reported(experiment, tmp_path):
    """benchmarks/experiment_endings.py's work: each paper LfD skill re-run on its evaluation poses
    seats what the evaluation did; a run's training trials re-run seat what the history says, each
    classed with its J; a second call re-runs nothing; REPORT prints both tables for the preset."""
    from primlafd_ros.learning.experiment.endings import ENDINGS_FILE, add_endings
    from primlafd_ros.learning.experiment.report import write_report
    from primlafd_ros.learning.experiment.results import cells, read_rows
    from primlafd_ros.learning.failures import CLASSES
    cfg, original, _, _ = experiment
    out = tmp_path / "out"                  # a copy: the module's experiment stays as it ran, for the others
    shutil.copytree(original, out)
    path = out / ENDINGS_FILE
    skills = add_endings(out, "paper", ["lfd"])
    assert len(skills) == len(cfg.tasks) and all(r["reproduced"] and r["exits"] == "paper" for r in skills)
    assert all(sum(r["classes"].values()) == cfg.evaluation_trials and set(r["classes"]) <= set(CLASSES)
               for r in skills)
    lines = path.read_text().splitlines()
    assert add_endings(out, "paper", ["lfd"]) == skills and path.read_text().splitlines() == lines
    trained = add_endings(out, "paper", ["time"], training=True)
    assert len(trained) == len(cfg.tasks)
    for row in trained:
        h = json.loads((out / row["run"] / "history.json").read_text())
        told = [t["objective"] for it in h["iterations"] for t in it["trials"]]
        assert row["reproduced"] and [t["objective"] for t in row["per_trial"]] == told
    rows = read_rows(cfg, out)
    report = Path(write_report(cfg, cells(cfg, rows), rows, out)).read_text()
    paper = report[report.index("## preset `paper`"):report.index("## preset `default`")]
    assert "How the learned skills' evaluation episodes end" in paper and f"| lfd | {len(cfg.tasks)} |" in paper
    assert "Where the objective sends the search" in paper and f"| time | (reproduced) | {len(cfg.tasks)}/{len(cfg.tasks)} runs" in paper
    assert "evaluation episodes end" not in report[report.index("## preset `default`"):]


def test_a_checkpoint_keeps_the_trace_bags_and_a_lost_one_is_re_recorded_as_the_evaluation_ran(experiment, tmp_path):
    """benchmarks/experiment_checkpoint.sh packs every run's files but its trial bags, except the
    first run seed's LfD evaluation bag that the trace figures read (eval_01.mcap: a checkpoint
    that looked for eval_00 kept none); benchmarks/experiment_trace_bags.py re-records a lost one
    from the skill and its evaluation's first pose, and says it reproduced the evaluation."""
    import subprocess
    import sys
    import tarfile
    cfg, out, _, _ = experiment
    repo = Path(__file__).resolve().parents[1]
    subprocess.run(["bash", str(repo / "benchmarks" / "experiment_checkpoint.sh"), "pack", str(out), str(tmp_path / "ck")],
                   check=True, capture_output=True)
    with tarfile.open(tmp_path / "ck" / "runs.tar.gz") as tar:
        bags = sorted(n for n in tar.getnames() if n.endswith(".mcap"))
    first = cfg.seeds[0]
    assert bags == sorted(f"runs/{p}/seed{first}/lfd/{t}/bags/eval_01.mcap" for p in cfg.presets for t in cfg.tasks)
    unpacked = tmp_path / "unpacked"
    subprocess.run(["bash", str(repo / "benchmarks" / "experiment_checkpoint.sh"), "unpack", str(tmp_path / "ck"),
                    str(unpacked)], check=True, capture_output=True)
    lost = unpacked / "runs" / cfg.presets[0] / f"seed{first}" / "lfd" / cfg.tasks[0] / "bags" / "eval_01.mcap"
    kept = tmp_path / "kept.mcap"
    lost.replace(kept)
    run = subprocess.run([sys.executable, str(repo / "benchmarks" / "experiment_trace_bags.py"), "--out", str(unpacked)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    rows = [json.loads(line) for line in run.stdout.splitlines() if line.startswith("{")]
    assert len(rows) == 1 and rows[0]["reproduced"] and rows[0]["run"].endswith(f"lfd/{cfg.tasks[0]}"), run.stdout
    from primlafd_ros.recording.ingestion import load_trajectory
    import numpy as np
    assert np.array_equal(load_trajectory(lost).states(), load_trajectory(kept).states())   # the same episode
    again = subprocess.run([sys.executable, str(repo / "benchmarks" / "experiment_trace_bags.py"), "--out", str(unpacked)],
                           capture_output=True, text=True, check=True)
    assert not [line for line in again.stdout.splitlines() if line.startswith("{")]   # nothing lost: nothing re-run


def test_another_configuration_in_the_same_directory_is_refused(experiment, tmp_path):
    cfg, out, _, _ = experiment
    other = ExperimentConfig.load(config_path("experiment_quick.yaml"), **{**QUICK_OVERRIDES, "iterations": 3})
    with pytest.raises(ExperimentError, match="another configuration"):
        run_experiment(other, out, log=lambda *_: None)


@pytest.mark.parametrize("change,message", [
    ({"taks": ["round"]}, "unknown key"),
    ({"tasks": ["round", "hexagonal"]}, "hexagonal"),
    ({"presets": ["fast"]}, "unknown preset 'fast'"),
    ({"methods": ["time", "full"]}, "need 'lfd'"),
    ({"L": 2}, "L = 2"),
    ({"iterations": 0}, "iterations"),
    ({"seeds": [100]}, "run seed"),
    ({"engine": "spark"}, "unknown engine 'spark'"),
    ({"address": "127.0.0.1:6379"}, "is for engine: ray"),
])
def test_bad_configuration_is_a_clear_error(tmp_path, change, message, capsys):
    p = _write(tmp_path, {**TINY, **change})
    assert main(["experiment", "--config", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_shipped_configurations_load():
    full = ExperimentConfig.load(config_path("experiment.yaml"))
    assert len(full.tasks) == 8 and full.iterations == 40 and full.evaluation_trials == 20 and full.L == 3
    assert set(full.presets) == {"paper", "default", "learner"} and full.methods == ("time", "lfd", "nosim", "full")
    quick = ExperimentConfig.load(config_path("experiment_quick.yaml"))
    assert quick.presets == full.presets                       # the quick check runs the same arms
    assert len(quick.tasks) < 8 and quick.iterations < 40


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
def test_an_interrupted_experiment_stops_its_workers_and_resumes(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    small = {**TINY, "presets": ["default"], "methods": ["lfd", "full"]}
    cfg_file = _write(tmp_path, small)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "primlafd_ros.cli", "experiment", "--config", str(cfg_file),
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=Path(__file__).resolve().parent.parent)
    workers, text = [], ""
    try:
        deadline = time.monotonic() + 240
        first = out / "runs/default/seed1/lfd/triangle/result.json"
        while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
            workers = sorted(set(workers) | set(_children(proc.pid)))
            time.sleep(0.2)
        assert first.exists(), proc.stdout.read() if proc.poll() is not None else "no job finished in 240 s"
        workers = sorted(set(workers) | set(_children(proc.pid)))
        proc.send_signal(signal.SIGINT)
        text = proc.communicate(timeout=60)[0]
    finally:
        if proc.poll() is None:          # it did not stop: its workers go with it, by PID
            for pid in set(workers) | set(_children(proc.pid)):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, text
    assert "rerun the same command to resume" in text
    deadline = time.monotonic() + 10.0           # waited on, not slept
    while [p for p in workers if _alive(p)] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert workers and not [p for p in workers if _alive(p)], f"workers left running: {workers}"
    kept = first.stat().st_mtime_ns
    summary = run_experiment(ExperimentConfig.load(cfg_file), out, log=lambda *_: None)
    assert summary["failed"] == {} and summary["ran"] < summary["jobs"]
    assert first.stat().st_mtime_ns == kept                      # a finished job is not redone
    assert (out / "REPORT.md").exists()


# ---------------------------------------------------------------------------------------------- Ray
def _preset_part(text: str, preset: str) -> list[str]:
    """A table's lines for one preset: table.csv's rows naming it, table.md's section under its heading."""
    lines = text.splitlines()
    if any(line.startswith("## preset") for line in lines):
        part, inside = [], False
        for line in lines:
            if line.startswith("## "):
                inside = line.startswith(f"## preset `{preset}`")
            if inside:
                part.append(line)
        assert part, f"no section for preset {preset}"
        return part
    head = lines[0].split(",")
    i = head.index("preset")
    return [line for line in lines[1:] if line.split(",")[i] == preset]


def test_the_quick_experiment_on_a_ray_cluster_gives_the_pool_s_table(experiment, ray_cluster, tmp_path):
    """The same jobs as Ray tasks on a head and a second node process: the same table, every job
    in a process other than the driver's, on both nodes' workers. (The default preset's half of
    the quick experiment — its learning and transfer jobs, from the pool's demonstrations —, to keep
    the suite short; the engine does not know presets.)"""
    import dataclasses
    import os
    import shutil
    cfg, out, _, _ = experiment
    on_ray = dataclasses.replace(cfg, engine="ray", address=ray_cluster.address, workers=0, presets=("default",))
    shutil.copytree(out / "demos", tmp_path / "ray" / "demos")       # finished: not redone
    summary = run_experiment(on_ray, tmp_path / "ray", log=lambda *_: None)
    learning = [j for j in plan(on_ray) if j.kind != "demos"]
    assert summary["failed"] == {} and summary["ran"] == len(learning) == len(plan(cfg)) - 2 * 2 * len(cfg.tasks) \
        - len(cfg.tasks)
    for name in ("table.csv", "table.md"):      # the default preset's rows and section, as in process
        assert _preset_part((tmp_path / "ray" / name).read_text(), "default") == \
            _preset_part((out / name).read_text(), "default"), name
    pids = {json.loads((tmp_path / "ray" / j.key / "result.json").read_text())["pid"] for j in learning}
    assert os.getpid() not in pids and len(pids) >= 2, pids          # two nodes: at least two workers
    timing = json.loads((tmp_path / "ray" / "timing.json").read_text())
    assert timing["sittings"][-1]["engine"] == "ray" and timing["sittings"][-1]["workers"] == 2


def test_a_ray_worker_killed_mid_job_is_retried_and_resumes_with_each_trial_once(ray_cluster, tmp_path):
    import dataclasses
    import os
    import signal
    import threading
    import time
    from primlafd_ros.core.learning.seeds import evaluation_seeds, training_seed
    from primlafd_ros.learning.engine import open_engine
    small = {**TINY, "tasks": ["triangle"], "presets": ["default"], "methods": ["lfd"], "iterations": 4}
    cfg = dataclasses.replace(ExperimentConfig.load(_write(tmp_path, small)), engine="ray",
                              address=ray_cluster.address)
    out = tmp_path / "out"
    job = out / "runs/default/seed1/lfd/triangle"
    result = {}
    engine = open_engine("ray", ray_cluster.address)
    runner = threading.Thread(target=lambda: result.update(run_experiment(cfg, out, log=lambda *_: None,
                                                                          engine=engine)))
    runner.start()
    killed = None
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and runner.is_alive():
            try:
                h = json.loads((job / "history.json").read_text())
                worker = json.loads((job / "worker.json").read_text())
            except (OSError, ValueError):
                time.sleep(0.05)
                continue
            if 1 <= len(h["iterations"]) < cfg.iterations:     # mid-job: some iterations recorded
                os.kill(worker["pid"], signal.SIGKILL)
                killed = (worker["pid"], len(h["iterations"]))
                break
            time.sleep(0.05)
    finally:
        runner.join(timeout=300)
        engine.close(cancel=runner.is_alive())
    assert killed, "the job was never caught mid-run"
    assert not runner.is_alive() and result["failed"] == {}, result
    worker = json.loads((job / "worker.json").read_text())
    assert worker["attempt"] == 2 and worker["pid"] != killed[0]      # retried in a new worker
    h = json.loads((job / "history.json").read_text())
    assert [it["iteration"] for it in h["iterations"]] == [1, 2, 3, 4]
    seeds = [t["seed"] for it in h["iterations"] for t in it["trials"]]
    # the start's pool, each pose once; then candidates on pool poses (common pairing, core.pairing)
    n = h.get("start_iterations", 4)
    assert seeds[:2 * n] == [training_seed(1, i, t, 2) for i in range(1, n + 1) for t in range(2)]
    assert set(seeds[2 * n:]) <= set(seeds[:2 * n])
    assert h["status"] == "finished" and h["evaluation"]["trials"] == 2
    assert json.loads((job / "evaluation.json").read_text())["seeds"] == evaluation_seeds(1, 2)
    # each trial's bag once; the start evaluated on the same poses where the skill is another iteration
    start_bags = ["eval_start_01.mcap", "eval_start_02.mcap"] if h["selected_iteration"] != 1 else []
    assert sorted(p.name for p in (job / "bags").glob("*.mcap")) == sorted(
        [f"iter_{i:03d}_trial_{t}.mcap" for i in range(1, 5) for t in (1, 2)] + ["eval_01.mcap", "eval_02.mcap"]
        + start_bags)
    assert (job / "result.json").exists()


def test_ray_not_reachable_is_one_clear_line_and_nothing_starts(tmp_path, capsys):
    from primlafd_ros.learning.engine import free_port
    address = f"127.0.0.1:{free_port()}"
    p = _write(tmp_path, {**TINY, "engine": "ray", "address": address})
    assert main(["experiment", "--config", str(p), "--out", str(tmp_path / "o")]) == 2
    for command in (["train", "--task", "round", "--out", str(tmp_path / "t")],
                    ["evaluate", "--task", "round", "--seeds", "0-1"]):
        assert main(command + ["--engine", "ray", "--address", address]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(f"no Ray cluster answers at {address}" in line for line in err), err
    assert not (tmp_path / "o").exists() and not (tmp_path / "t").exists()


def test_train_and_evaluate_run_their_trials_as_ray_tasks_with_the_same_results(experiment, ray_cluster, tmp_path,
                                                                                 capsys):
    """``train --engine ray`` and ``evaluate --engine ray``: each trial a Ray task on the cluster,
    the same history and the same episodes as in this process."""
    _, out, _, _ = experiment
    demos = str(out / "demos" / "triangle")                  # the experiment's, recorded once
    common = ["train", "--task", "triangle", "--objective", "time", "--iterations", "2", "--trials", "2",
              "--eval-trials", "2", "--seed", "1", "--demos", demos, "--quiet", "--json"]
    assert main(common + ["--workers", "1", "--out", str(tmp_path / "here")]) == 0
    assert main(common + ["--engine", "ray", "--address", ray_cluster.address, "--out", str(tmp_path / "ray")]) == 0
    here, there = (json.loads((tmp_path / d / "history.json").read_text()) for d in ("here", "ray"))
    strip = lambda h: [[(t["seed"], t["success"], t["duration_s"], t["objective"]) for t in it["trials"]]  # noqa: E731
                       for it in h["iterations"]]
    assert strip(here) == strip(there) and here["evaluation"] == there["evaluation"]
    capsys.readouterr()
    for extra in ([], ["--engine", "ray", "--address", ray_cluster.address]):
        assert main(["evaluate", "--task", "triangle", "--seeds", "3-4", "--json"] + extra) == 0
    a, b = (json.loads(line) for line in capsys.readouterr().out.strip().splitlines())
    assert {k: a[k] for k in ("successes", "mean_duration_s", "failures")} == \
           {k: b[k] for k in ("successes", "mean_duration_s", "failures")}


def test_timing_written_before_sittings_were_named_so_reads_as_sittings(tmp_path):
    """``timing.json`` names the runner's sittings; a file from before, which called them
    ``sessions`` (the committed experiment's), reads the same and is written back renamed."""
    from primlafd_ros.learning.experiment.results import load_timing
    old = [{"jobs_run": 8, "wall_s": 191.0, "workers": 2}, {"jobs_run": 12, "wall_s": 1375.0, "workers": 2}]
    (tmp_path / "timing.json").write_text(json.dumps({"sessions": old, "arms": {}}))
    timing = load_timing(tmp_path)
    assert timing["sittings"] == old and "sessions" not in timing
    assert load_timing(tmp_path / "nowhere") == {"sittings": []}
    committed = load_timing(REPO / "results" / "experiment")
    assert sum(s["jobs_run"] for s in committed["sittings"]) == 261 and len(committed["sittings"]) == 6
