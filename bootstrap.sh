#!/usr/bin/env bash
# Set everything up on a fresh machine and run the main job on the built-in simulated default.
#   ./bootstrap.sh            create .venv/, install (pinned), build, run the main job
#   ./bootstrap.sh --no-run   the same without the main job (CI)
# Needs python3 >= 3.10 with venv and pip. Nothing to source afterwards: .venv/bin/primlafd works.
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}
"$PY" -c 'import sys; sys.exit(sys.version_info < (3, 10))' || { echo "bootstrap: need Python >= 3.10 ($PY)"; exit 1; }
[ -x .venv/bin/python ] || "$PY" -m venv .venv
# pinned versions that work together (constraints.txt); ROS 2 Jazzy rclpy + Fast DDS from PyPI
.venv/bin/python -m pip install --quiet --disable-pip-version-check -c constraints.txt ".[ros,test,ray]"
# a symlink install, as `colcon build --symlink-install` makes one: the venv keeps the installed
# ament layout (node launchers in .venv/lib/primlafd_ros/, data files in .venv/share/) but imports
# the package from this checkout (a .pth puts .venv/checkout/, a link to primlafd_ros/ alone, first
# on sys.path), so an edit of the code or of config/ takes effect without reinstalling
SITE=$(.venv/bin/python -I -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
mkdir -p .venv/checkout && ln -sfn "$PWD/primlafd_ros" .venv/checkout/primlafd_ros
echo "import sys; sys.path.insert(0, '$PWD/.venv/checkout')" > "$SITE/primlafd_ros_checkout.pth"
# the compiled impedance law also next to the sources, for what runs from the checkout (the tests,
# the nodes they start); optional like in the install: without a C compiler the numpy law serves
.venv/bin/python setup.py --quiet build_ext --inplace >/dev/null 2>&1 \
  || echo "bootstrap: no C compiler? the impedance law runs in numpy (slower; see BENCHMARKS.md)"
# DDS stays on this machine, in its own domain, unless the caller says otherwise
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}
if [ "${1:-}" != "--no-run" ]; then
  # the main job on the built-in simulated default: 10 demonstrations of the round peg, then 40
  # BO iterations x 2 trials of the LfD objective, the learned skill evaluated on 20 fresh poses
  .venv/bin/primlafd train --task round --objective lfd --iterations 40 --seed 0 --out runs/round
fi
