"""The README cannot drift from the command line: its first hour runs as written, in order, in a
scratch directory (a fresh "repository root" holding only a link to the venv), each command's
output checked for what the README says it shows; its other examples name options that exist."""
from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from primlafd_ros.cli.parser import build_parser

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
DOCS = sorted((REPO / "docs").glob("*.md"))


def code_blocks(text: str, after: str = "", until: str = "\n## ") -> list[str]:
    """The ```bash blocks of ``text`` between the heading ``after`` and the next ``until``."""
    if after:
        text = text[text.index(after):]
        end = text.find(until, len(after))
        text = text if end < 0 else text[:end]
    return re.findall(r"```bash\n(.*?)```", text, flags=re.S)


def first_hour() -> str:
    blocks = code_blocks(README.read_text(), "## A first hour")
    assert blocks, "README has no '## A first hour' with a bash block"
    return blocks[0]


def primlafd_lines(block: str) -> list[list[str]]:
    """Each ``primlafd`` command line of a block, as its argument list (after ``primlafd``)."""
    out = []
    for line in block.splitlines():
        line = line.split(" #")[0].strip().rstrip("&").strip()
        if ".venv/bin/primlafd" in line:
            words = shlex.split(line.split(">")[0])
            out.append(words[words.index(".venv/bin/primlafd") + 1:])
    return out


def test_readme_is_short_and_starts_with_the_two_commands():
    lines = README.read_text().splitlines()
    assert len(lines) <= 300, f"README is {len(lines)} lines"
    head = "\n".join(lines[:40])
    assert "./bootstrap.sh" in head and "python -m pytest -q" in head


def anchors(page: Path) -> set[str]:
    """The heading anchors a Markdown renderer (GitHub's rule) gives ``page``."""
    out, code = set(), False
    for line in page.read_text().splitlines():
        code = code != line.startswith("```")
        if not code and line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            out.add(re.sub(r"\s", "-", re.sub(r"[^\w\s-]", "", title)))
    return out


def test_docs_are_pages_by_topic_and_every_link_resolves():
    assert len(DOCS) >= 5, [p.name for p in DOCS]
    for page in [README, *DOCS, REPO / "BENCHMARKS.md", REPO / "ARCHITECTURE.md"]:
        for target, anchor in re.findall(r"\]\(([^)#\s]*)(?:#([^)]*))?\)", page.read_text()):
            if "://" in target:
                continue
            path = page.parent / target if target else page
            assert path.exists(), f"{page.name} links to {target}, which does not exist"
            if anchor and path.suffix == ".md":
                assert anchor in anchors(path), f"{page.name} links to {target}#{anchor}: no such heading"


def test_every_example_command_parses_with_the_options_it_names():
    """Every ``primlafd`` line of the README and docs/ is a command the parser takes (a renamed
    option or command fails here); ``--help`` is not run, ``parse_args`` is."""
    parser = build_parser()
    checked = 0
    for page in [README, *DOCS]:
        for block in code_blocks(page.read_text()):
            for argv in primlafd_lines(block):
                argv = [a for a in argv if not a.startswith("[")]
                try:
                    parser.parse_args(argv)
                except SystemExit:
                    pytest.fail(f"{page.name}: `primlafd {' '.join(argv)}` does not parse")
                checked += 1
    assert checked >= 30, checked


def test_every_file_the_examples_name_is_shipped_or_made_before():
    """A path under config/ or sim_assets/ that an example names exists in the repository."""
    for page in [README, *DOCS]:
        for block in code_blocks(page.read_text()):
            for path in re.findall(r"(?<![\w/.])((?:config|sim_assets)/[\w./-]+\.(?:yaml|urdf))", block):
                assert (REPO / path).is_file(), f"{page.name} names {path}, which is not shipped"


def test_the_venv_runs_this_checkout_so_an_edit_of_config_takes_effect(tmp_path):
    """README: "the venv runs this checkout, so an edit of the code or of config/ takes effect at
    once" (bootstrap's symlink install): the venv's interpreter, started anywhere, imports this
    checkout's package and reads this checkout's config/, not the installed copy's."""
    probe = ("import primlafd_ros, pathlib; from primlafd_ros.core.resources import config_path; "
             "print(pathlib.Path(primlafd_ros.__file__).resolve().parent); print(config_path('tasks.yaml'))")
    out = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    package, tasks = out.stdout.split()
    assert Path(package) == REPO / "primlafd_ros", out.stdout + out.stderr
    assert Path(tasks).resolve() == REPO / "config" / "tasks.yaml"


def test_times_print_rounded():
    from primlafd_ros.cli.output import rounded_times
    out = rounded_times({"duration_s": 8.599999999999998, "primitives": [{"t_enter": 1.4999999999999456,
                         "t_exit": None, "reason": "aligned"}], "rtf": 17.83333, "seated_time_s": 2.00049,
                         "seat_time_p90_s": 14.199999999999998, "wrench_faults": 0})
    assert out == {"duration_s": 8.6, "primitives": [{"t_enter": 1.5, "t_exit": None, "reason": "aligned"}],
                   "rtf": 17.83333, "seated_time_s": 2.0,
                   "seat_time_p90_s": 14.2, "wrench_faults": 0}


@pytest.mark.slow
def test_the_first_hour_runs_as_written_in_order(tmp_path):
    """README "A first hour", as a user's shell runs it: one bash script, in a directory that has
    only ``.venv`` (a link), so every file it reads is shipped or made by an earlier line, and
    everything it writes lands under ``runs/``. What each step prints is checked against what the
    README says it shows."""
    (tmp_path / ".venv").symlink_to(Path(sys.prefix))
    script = first_hour()
    assert script.count(".venv/bin/primlafd") >= 8
    # the one change: the README's random domain becomes this test's own (concurrent runs apart);
    # whatever a failing line leaves in the background is stopped when the script exits
    script = script.replace("$(( RANDOM % 100 + 1 ))", os.environ["ROS_DOMAIN_ID"])
    script = "trap 'kill $(jobs -p) 2>/dev/null; wait' EXIT\n" + script
    proc = subprocess.Popen(["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=900)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    assert proc.returncode == 0, out[-6000:]
    assert "rj45" in out and "waterproof" in out                                   # tasks
    assert re.search(r"triangle seed 3 \(in-process.*SUCCESS", out), out[-6000:]   # the episode
    assert re.search(r"triangle seed 3 \(ros.*SUCCESS", out), out[-6000:]          # over the graph
    assert re.search(r"triangle \(lfd\): learned skill = iteration \d+, success on 5 fresh poses", out)
    assert "best J" in out and "scale" in out
    # what learning gained: the start and the learned skill on the same fresh poses (issue 45)
    assert re.search(r"start: \d/5 seated, median time to seat (-|[\d.]+ s); learned", out), out[-6000:]
    assert re.search(r"triangle\s+\d+/10", out)                                      # evaluate
    assert len(re.findall(r"insertion \d+: \w+ after [\d.]+ s \(ground truth", out)) == 3, out[-6000:]
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == [".venv", "runs"], written
    run = tmp_path / "runs" / "triangle"
    assert (run / "skill.yaml").is_file() and len(list((run / "demos").glob("*.mcap"))) == 10
    assert {p.name for p in (run / "plots").iterdir()} >= {"objective.png", "success.png", "search_trace.png"}
    assert "graph for task triangle" in (tmp_path / "runs" / "cell.log").read_text()
