"""``python -m primlafd_ros.cli``: the ``primlafd`` command."""
import sys

from primlafd_ros.cli import main

if __name__ == "__main__":
    sys.exit(main())
