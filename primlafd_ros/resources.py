"""Where the package's data files (config/, sim_assets/) live.

Looked up in this order: a source checkout (``config/`` beside the ``primlafd_ros`` package:
editable installs and running from the tree), the install prefix of this interpreter
(``<sys.prefix>/share/primlafd_ros``: ``pip install .`` into a venv), and the ament index
(``colcon build`` on a machine with ROS 2 installed, after sourcing the workspace).
"""
from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path

PACKAGE = "primlafd_ros"


@lru_cache(maxsize=None)
def share_dir() -> Path:
    here = Path(__file__).resolve().parent.parent
    candidates = [here, Path(sys.prefix) / "share" / PACKAGE]
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import get_package_share_directory
            candidates.append(Path(get_package_share_directory(PACKAGE)))
        except Exception:  # noqa: BLE001 - not in the index: fall through to the error below
            pass
    for c in candidates:
        if (c / "config" / "tasks.yaml").is_file():
            return c
    raise FileNotFoundError(f"cannot find the {PACKAGE} data files (config/tasks.yaml) in any of "
                            + ", ".join(map(str, candidates)))


def config_path(name: str) -> Path:
    return share_dir() / "config" / name


def asset_path(name: str) -> Path:
    return share_dir() / "sim_assets" / name
