"""The ``primlafd`` command: :func:`main` parses the command line (:mod:`.parser`), resolves the
robot description once (``--robot``, default the FANUC) into the
:class:`~primlafd_ros.core.robot.description.RobotDescription` every command is handed as
``args.robot``, and runs the command's handler from its family module (:mod:`.run`,
:mod:`.tasks`, :mod:`.demos`, :mod:`.learn`, :mod:`.graph`). A user's mistake is one line on
stderr and exit status 2."""
from __future__ import annotations

import importlib
import sys

from primlafd_ros.cli.parser import build_parser
from primlafd_ros.core.tasks.geometry import GeometryError
from primlafd_ros.core.params import ParameterError
from primlafd_ros.core.robot.description import resolve_robot
from primlafd_ros.core.tasks.library import TaskError
from primlafd_ros.core.learning.training_config import TrainingError
from primlafd_ros.recording.bags import BagError

#: what a user can get wrong: printed as one line, exit status 2 (BagError, TaskError,
#: ParameterError, GeometryError and RobotDescriptionError are ValueErrors)
USER_ERRORS = (TrainingError, TaskError, GeometryError, ParameterError, BagError, ValueError, FileNotFoundError,
               PermissionError, RuntimeError, TimeoutError)


def handler(spec: str):
    """``module:function`` of this package -> the function."""
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.robot = resolve_robot(args.robot_file)        # a bad description: one line before any work
        return handler(args.handler)(args)
    except USER_ERRORS as exc:
        print(f"primlafd: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("primlafd: interrupted", file=sys.stderr)
        return 130
