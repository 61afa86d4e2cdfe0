"""The layer rules of ARCHITECTURE.md, checked over every import in the package (module level and
inside functions): core is pure; sim knows no ROS; only ros/ and the bag layer touch ROS; nothing
imports the command line; each room imports only the rooms below it; inside core/ the paper's parts
(tasks, robot, control, skills, learning) keep the same rule over core/'s few shared modules."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "primlafd_ros"

#: each room and the rooms it may import (itself included); the order is the layer picture
ROOMS = {
    "core": {"core"},
    "control": {"core", "control"},
    "sim": {"core", "control", "sim"},
    "recording": {"core", "sim", "recording"},
    "learning": {"core", "control", "sim", "recording", "learning"},
    "ros": {"core", "control", "sim", "recording", "learning", "ros"},
    "cli": {"core", "control", "sim", "recording", "learning", "ros", "cli"},
}
#: core/'s parts and the parts each may import (itself included): "root" is core/'s own shared
#: modules (params, resources, transforms); the skills know nothing of learning
CORE_ROOMS = {
    "root": {"root"},
    "tasks": {"root", "tasks"},
    "robot": {"root", "tasks", "robot"},
    "control": {"root", "control"},
    "skills": {"root", "tasks", "robot", "control", "skills"},
    "learning": {"root", "tasks", "robot", "control", "skills", "learning"},
}
#: at most this many modules at core/'s root (its __init__ aside)
CORE_ROOT_MODULES = 4
#: ROS 2 client library and interface packages (what a machine without ROS lacks)
ROS_PACKAGES = {"rclpy", "std_msgs", "sensor_msgs", "geometry_msgs", "builtin_interfaces", "rosgraph_msgs",
                "diagnostic_msgs", "std_srvs", "rcl_interfaces", "tf2_msgs", "visualization_msgs", "ament_index_python",
                "rosidl_runtime_py", "rclpy_message_converter"}
#: core's third-party imports: numerics and geometry, nothing of a simulator, a robot or a plot
CORE_THIRD_PARTY = {"numpy", "scipy", "sklearn", "skopt", "shapely", "yaml"}
#: the bag layer: where ROS message types (and rclpy's serialization) are used below ros/
BAG_LAYER = "recording"


def imports_of(source: str, module: str) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``, the module ``module``
    (dotted, e.g. ``primlafd_ros.core.params``), relative imports resolved."""
    out = []
    package = module.split(".")[:-1] if not module.endswith("__init__") else module.split(".")[:-1]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((node.lineno, name))
            # `from primlafd_ros.x import y` may import the module primlafd_ros.x.y
            out += [(node.lineno, f"{name}.{a.name}") for a in node.names if name.startswith("primlafd_ros")]
    return out


def room_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "primlafd_ros" and parts[1] in ROOMS else None


def core_room_of(module: str) -> str | None:
    """The part of core/ that ``module`` (or a name imported from it) lies in; "root" for core/'s
    own modules; None outside core/."""
    parts = module.split(".")
    if parts[:2] != ["primlafd_ros", "core"] or len(parts) < 3:
        return None
    return parts[2] if parts[2] in CORE_ROOMS and (PACKAGE / "core" / parts[2]).is_dir() else "root"


def violations(module: str, source: str) -> list[str]:
    """What ``source`` (the module ``module``) imports that its room may not."""
    room = room_of(module)
    out = []
    for line, name in imports_of(source, module):
        top = name.split(".")[0]
        where = f"{module}:{line} imports {name}"
        target = room_of(name)
        if name.startswith("primlafd_ros.") and target is None and name.count(".") == 1 and \
                not (PACKAGE / f"{name.split('.')[1]}").is_dir():
            out.append(f"{where}: a module outside the rooms")
        if target and room and target not in ROOMS[room]:
            out.append(f"{where}: {room}/ may not import {target}/")
        part, target_part = core_room_of(module), core_room_of(name)
        if part and target_part and target_part not in CORE_ROOMS[part]:
            out.append(f"{where}: core/{part}/ may not import core/{target_part}/".replace("core/root/", "core/"))
        if top in ROS_PACKAGES and room not in ("ros", BAG_LAYER):
            out.append(f"{where}: only ros/ and the bag layer ({BAG_LAYER}/) use ROS")
        if top == "rclpy" and room == BAG_LAYER and module != "primlafd_ros.recording.bags":
            out.append(f"{where}: below ros/ only recording/bags.py uses rclpy (its serialization)")
        if top == "mujoco" and room != "sim":
            out.append(f"{where}: only sim/ uses MuJoCo")
        if room == "core" and not name.startswith("primlafd_ros") and top not in CORE_THIRD_PARTY and \
                top not in _STDLIB:
            out.append(f"{where}: core/ is pure (numpy, scipy, scikit-learn, scikit-optimize, shapely, yaml)")
    return out


_STDLIB = {"__future__", "abc", "ast", "bisect", "collections", "csv", "ctypes", "dataclasses", "functools", "glob",
           "hashlib", "importlib", "inspect", "json", "math", "os", "pathlib", "random", "re", "statistics", "sys",
           "time", "typing", "warnings", "xml", "itertools", "copy", "enum", "numbers", "string", "textwrap"}


def package_modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        yield ".".join(rel.parts), path


def test_every_module_lives_in_a_room():
    loose = [m for m, _ in package_modules() if room_of(m) is None and m != "primlafd_ros.__init__"]
    assert loose == [], f"modules outside core/ control/ sim/ recording/ learning/ ros/ cli/: {loose}"


def test_core_is_in_the_papers_parts():
    root = sorted(p.name for p in (PACKAGE / "core").glob("*.py") if p.name != "__init__.py")
    assert len(root) <= CORE_ROOT_MODULES, f"core/'s root holds {len(root)} modules: {root}"
    parts = sorted(p.name for p in (PACKAGE / "core").iterdir() if p.is_dir() and p.name != "__pycache__")
    assert parts == sorted(set(CORE_ROOMS) - {"root"}), parts


def test_the_package_keeps_its_layer_rules():
    found = [v for module, path in package_modules() for v in violations(module, path.read_text())]
    assert found == [], "\n".join(found)


@pytest.mark.parametrize("module, source, needle", [
    ("primlafd_ros.core.params", "import rclpy", "only ros/ and the bag layer"),
    ("primlafd_ros.core.params", "def f():\n    from std_msgs.msg import String", "only ros/ and the bag layer"),
    ("primlafd_ros.core.params", "import mujoco", "only sim/ uses MuJoCo"),
    ("primlafd_ros.core.params", "from primlafd_ros.sim.scene import build_scene", "core/ may not import sim/"),
    ("primlafd_ros.core.params", "from ..sim import scene", "core/ may not import sim/"),
    ("primlafd_ros.core.params", "import matplotlib", "core/ is pure"),
    ("primlafd_ros.sim.scene", "from rclpy.node import Node", "only ros/ and the bag layer"),
    ("primlafd_ros.sim.scene", "from primlafd_ros.recording.bags import BagWriter", "sim/ may not import recording/"),
    ("primlafd_ros.learning.training", "from primlafd_ros.cli import main", "learning/ may not import cli/"),
    ("primlafd_ros.ros.optimizer", "from primlafd_ros.cli.common import load_params", "ros/ may not import cli/"),
    ("primlafd_ros.recording.capture", "import rclpy", "only recording/bags.py uses rclpy"),
    ("primlafd_ros.learning.training", "from primlafd_ros import episode", "a module outside the rooms"),
    ("primlafd_ros.core.skills.policy", "from primlafd_ros.core.learning.objectives import LfdObjective",
     "core/skills/ may not import core/learning/"),
    ("primlafd_ros.core.tasks.library", "from primlafd_ros.core.robot import description",
     "core/tasks/ may not import core/robot/"),
    ("primlafd_ros.core.params", "from primlafd_ros.core.control.safety import SafetyLimits",
     "core/ may not import core/control/"),
])
def test_a_violation_is_named(module, source, needle):
    found = violations(module, source)
    assert any(needle in v for v in found), found


@pytest.mark.parametrize("module, source", [
    ("primlafd_ros.recording.bags", "def f():\n    from rclpy.serialization import serialize_message"),
    ("primlafd_ros.recording.episode_bag", "from std_msgs.msg import String"),
    ("primlafd_ros.ros.optimizer", "import rclpy\nfrom primlafd_ros.learning.training import make_objective"),
    ("primlafd_ros.cli.run", "from primlafd_ros.ros.episode_client import run_episode_ros"),
    ("primlafd_ros.core.params", "import numpy as np\nfrom primlafd_ros.core.resources import read_yaml"),
    ("primlafd_ros.core.learning.training_loop", "from primlafd_ros.core.skills.primitives import PolicyConfig"),
    ("primlafd_ros.core.skills.policy", "from primlafd_ros.core.robot import sensor_mounting"),
])
def test_what_the_rules_allow_passes(module, source):
    assert violations(module, source) == []


def test_no_module_of_the_package_is_over_450_lines():
    long = {m: n for m, p in package_modules() if (n := len(p.read_text().splitlines())) > 450}
    assert long == {}, long


#: what only a simulation knows (``sim.simulator.Simulator``'s ground truth, the drawn error)
GROUND_TRUTH_NAMES = {"true_hole", "true_hole_pose", "tip_in_true_hole", "ground_truth", "hole_perturbation",
                      "Simulator", "Perturbation"}


def ground_truth_names(source: str) -> list[str]:
    """The names only a simulation knows that ``source`` uses, imports included."""
    tree = ast.parse(source)
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} | \
        {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)} | \
        {a.name.split(".")[-1] for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)) for a in n.names}
    return sorted(names & GROUND_TRUTH_NAMES)


def test_the_policy_sees_only_what_a_real_cell_has():
    """The primitives and their state machine (core/skills/, the simulated person aside: it is the
    demonstrator, who sees the hole) name nothing only a simulation knows: they get the TCP pose,
    the wrench, the nominal (or estimated) pose, the task's outline and specification, and the
    pose-error *bound* (``ErrorBound``), never the error drawn nor its sampler."""
    seen = {m: ground_truth_names(p.read_text()) for m, p in package_modules()
            if m.startswith("primlafd_ros.core.skills.") and not m.endswith(".demonstrator")}
    assert {m: n for m, n in seen.items() if n} == {}
    assert len(seen) >= 8
    assert ground_truth_names("from x import Perturbation\ny = sim.true_hole_pose()") == ["Perturbation", "true_hole_pose"]
