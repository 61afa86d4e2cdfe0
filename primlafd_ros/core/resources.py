"""Where the package's data files (config/, sim_assets/) live, and reading a YAML file with one
clear error for an unreadable or malformed one.

Looked up in this order: a source checkout (``config/`` beside the ``primlafd_ros`` package:
editable installs, ``colcon build --symlink-install`` and running from the tree), the install
prefix the package itself lies in (``<prefix>/lib/pythonX.Y/site-packages/primlafd_ros`` ->
``<prefix>/share/primlafd_ros``: a ``colcon build`` install, whose share directory is where the
ament index points), and the prefix of this interpreter (``<sys.prefix>/share/primlafd_ros``:
``pip install .`` into a venv). Plain file lookups: no ament_index, nothing of ROS.
"""
from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

import yaml

PACKAGE = "primlafd_ros"


@lru_cache(maxsize=None)
def share_dir() -> Path:
    package = Path(__file__).resolve().parent.parent          # .../primlafd_ros
    candidates = [package.parent]                               # a checkout
    if len(package.parents) > 3:                                # <prefix>/lib/pythonX.Y/site-packages/
        candidates.append(package.parents[3] / "share" / PACKAGE)
    candidates.append(Path(sys.prefix) / "share" / PACKAGE)
    for c in candidates:
        if (c / "config" / "tasks.yaml").is_file():
            return c
    raise FileNotFoundError(f"cannot find the {PACKAGE} data files (config/tasks.yaml) in any of "
                            + ", ".join(map(str, candidates)))


def config_path(name: str) -> Path:
    return share_dir() / "config" / name


def asset_path(name: str) -> Path:
    return share_dir() / "sim_assets" / name


def read_yaml(path: str | Path, what: str, error: type[Exception] = ValueError):
    """The parsed document; ``error(...)`` naming the file and ``what`` it should have been."""
    try:
        return yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise error(f"{what} {path} is not valid YAML: {exc}") from None
