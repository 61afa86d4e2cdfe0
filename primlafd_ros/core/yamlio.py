"""Reading a YAML file with one clear error for an unreadable or malformed file."""
from __future__ import annotations

from pathlib import Path

import yaml


def read_yaml(path: str | Path, what: str, error: type[Exception] = ValueError):
    """The parsed document; ``error(...)`` naming the file and ``what`` it should have been."""
    try:
        return yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise error(f"{what} {path} is not valid YAML: {exc}") from None
