"""Skill library and search-space transfer (paper §3.4 eq. 10-11, issue 7)."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from primlafd_ros.core.params import GUIDED_ONLY_LEN, HIGH, LOW, NAMES, PrimitiveParams
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.learning.transfer import (LibraryError, Skill, load_library, search_space, similar_tasks,
                                        transferred_space)


def _library(tmp_path, tasks=("round", "hexadecagon", "ellipse", "rectangle", "parallelogram", "triangle")):
    lib = TaskLibrary.load()
    rng, rest = np.random.default_rng(0), np.random.default_rng(1)
    for k, name in enumerate(tasks):
        # the draws as before the recovery parameters existed; theirs from a stream of their own
        u = np.concatenate([rng.uniform(0.2, 0.8, GUIDED_ONLY_LEN), rest.uniform(0.2, 0.8, len(NAMES) - GUIDED_ONLY_LEN)])
        v = LOW + (HIGH - LOW) * u
        d = tmp_path / "lib" / name
        d.mkdir(parents=True)
        Skill(name, lib[name].hole, PrimitiveParams.from_vector(v), eval_success_rate=0.5 + 0.05 * k).save(d / "skill.yaml")
    return tmp_path / "lib"


def test_similar_tasks_are_the_nearest_shapes_excluding_the_task_itself(tmp_path):
    skills = load_library(_library(tmp_path))
    lib = TaskLibrary.load()
    near = similar_tasks(lib["waterproof"].hole, skills, L=3)
    assert [s.task for s, _ in near] == ["round", "hexadecagon", "ellipse"]
    assert [d for _, d in near] == sorted(d for _, d in near)
    loo = similar_tasks(lib["round"].hole, skills, L=2, exclude="round")
    assert "round" not in [s.task for s, _ in loo] and loo[0][0].task == "hexadecagon"


def test_transferred_space_is_the_bounding_box_of_the_chosen_skills(tmp_path):
    skills = load_library(_library(tmp_path))
    lib = TaskLibrary.load()
    space, chosen = transferred_space("full", lib["waterproof"].hole, skills, L=3)
    v = np.array([s.params.vector() for s, _ in chosen])
    np.testing.assert_allclose(space.low, v.min(axis=0))
    np.testing.assert_allclose(space.high, v.max(axis=0))
    nosim, every = transferred_space("nosim", lib["waterproof"].hole, skills)
    assert len(every) == 6 and np.all(np.array(nosim.low) <= np.array(space.low) + 1e-15)
    assert np.all(np.array(nosim.high) >= np.array(space.high) - 1e-15)


def test_agreeing_skills_give_a_widened_dimension_inside_table_1():
    lib = TaskLibrary.load()
    p = PrimitiveParams.mid_range().as_dict()
    same = [Skill(t, lib[t].hole, PrimitiveParams({**p, "search_amplitude_x": 0.0})) for t in ("round", "ellipse")]
    space = search_space(same)
    i = NAMES.index("search_amplitude_x")
    assert space.low[i] == 0.0 and space.high[i] == pytest.approx(0.01 * 0.02)   # 1 % of Table 1, inside it


def test_too_few_skills_and_bad_libraries_are_refused_clearly(tmp_path):
    skills = load_library(_library(tmp_path, ("round", "ellipse")))
    lib = TaskLibrary.load()
    with pytest.raises(LibraryError, match="L = 3 needs at least 3"):
        similar_tasks(lib["triangle"].hole, skills, L=3)
    with pytest.raises(LibraryError, match="is not a directory"):
        load_library(tmp_path / "lib" / "round" / "nothing_here")
    (tmp_path / "empty").mkdir()
    with pytest.raises(LibraryError, match="holds no skill.yaml"):
        load_library(tmp_path / "empty")
    (tmp_path / "lib" / "round" / "skill.yaml").write_text("task: round\nhole: [[0, 0]]\n")
    with pytest.raises(LibraryError, match="skill .*round/skill.yaml"):
        load_library(tmp_path / "lib")


@pytest.mark.slow
def test_cli_similarity_library_and_adapt(tmp_path):
    lib_dir = _library(tmp_path)
    cli = [sys.executable, "-m", "primlafd_ros.cli"]
    r = subprocess.run(cli + ["similarity", "--library", str(lib_dir), "--json", "--plot", str(tmp_path / "s.png")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    d = np.array(doc["distance"])
    assert d.shape == (6, 6) and np.allclose(d, d.T) and (tmp_path / "s.png").stat().st_size > 10_000
    r = subprocess.run(cli + ["library", str(lib_dir), "--json"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and {row["task"] for row in json.loads(r.stdout)} == {
        "round", "hexadecagon", "ellipse", "rectangle", "parallelogram", "triangle"}
    # a shape outside the library, from a tasks file: no code change
    tasks = tmp_path / "tasks.yaml"
    import yaml
    from primlafd_ros.core.resources import config_path
    defaults = yaml.safe_load(config_path("tasks.yaml").read_text())["defaults"]
    tasks.write_text(yaml.safe_dump({"defaults": defaults, "tasks": {"pentagon": {
        "peg": {"generator": "regular_polygon", "sides": 5, "circumradius": 0.016}}}}))
    r = subprocess.run(cli + ["--tasks-file", str(tasks), "adapt", "--task", "pentagon", "--library", str(lib_dir),
                              "--method", "full", "--L", "3", "--iterations", "1", "--trials", "1",
                              "--eval-trials", "0", "--workers", "1", "--out", str(tmp_path / "run"), "--json",
                              "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["method"] == "full" and len(out["source_tasks"]) == 3
    h = json.loads((tmp_path / "run" / "history.json").read_text())
    box = h["search_space"]
    params = h["iterations"][0]["params"]
    assert all(box[n][0] - 1e-12 <= params[n] <= box[n][1] + 1e-12 for n in NAMES)   # searched inside the box
    # the ablation: the box of every other task in the library, so at least as wide as the 3 nearest's
    r = subprocess.run(cli + ["--tasks-file", str(tasks), "adapt", "--task", "pentagon", "--library", str(lib_dir),
                              "--method", "nosim", "--iterations", "1", "--trials", "1", "--eval-trials", "0",
                              "--workers", "1", "--out", str(tmp_path / "nosim"), "--json", "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["method"] == "nosim" and len(out["source_tasks"]) == 6, out
    wide = json.loads((tmp_path / "nosim" / "history.json").read_text())["search_space"]
    assert all(wide[n][0] <= box[n][0] + 1e-12 and box[n][1] <= wide[n][1] + 1e-12 for n in NAMES)
    assert any(wide[n] != box[n] for n in NAMES), "6 tasks' box is wider than 3 tasks' somewhere"
    r = subprocess.run(cli + ["adapt", "--task", "round", "--library", str(tmp_path / "nowhere"), "--out",
                              str(tmp_path / "x")], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "not a directory" in r.stderr
