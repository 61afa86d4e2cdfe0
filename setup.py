"""primlafd_ros: an ament_python package (colcon build) that also installs with pip into a venv.

Nodes are started the way ``ros2 run primlafd_ros <node>`` starts them: an executable in
``<prefix>/lib/primlafd_ros/``. They are installed as small launchers (data files), so that the
same layout appears with ``colcon build`` and with ``pip install`` (which ignores setup.cfg's
script directories); the ``primlafd`` CLI is an ordinary console script.
"""
import os
from glob import glob

from setuptools import Extension, find_packages, setup

PACKAGE = "primlafd_ros"
NODES = ["mujoco_bridge", "impedance_controller", "primitive_policy", "bag_recorder", "bag_player", "demonstrator",
         "optimizer"]

LAUNCHER = """#!/bin/sh
# ros2 run entry point: <prefix>/lib/{pkg}/{node}. Runs with the interpreter of the prefix it
# was installed into (a venv), else python3 on PATH (a colcon install with ROS sourced).
here=$(cd "$(dirname "$0")" && pwd)
py="$here/../../bin/python3"
[ -x "$py" ] || py=python3
exec "$py" -m {pkg}.ros.{node} "$@"
"""


def launchers():
    out = os.path.join("build", "ament_launchers")
    os.makedirs(out, exist_ok=True)
    paths = []
    for node in NODES:
        path = os.path.join(out, node)
        with open(path, "w") as f:
            f.write(LAUNCHER.format(pkg=PACKAGE, node=node))
        os.chmod(path, 0o755)
        paths.append(path)
    return paths


setup(
    name=PACKAGE,
    version="0.1.0",
    description="Prim-LAfD: learning and adapting primitive-based insertion skills from demonstrations (ROS 2 Jazzy)",
    license="Apache-2.0",
    python_requires=">=3.10",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        (f"share/{PACKAGE}/sim_assets", sorted(glob("sim_assets/*"))),
        (f"lib/{PACKAGE}", launchers()),
    ],
    install_requires=[
        "numpy>=1.26,<3",
        "scikit-learn>=1.4",
        "scikit-optimize>=0.10.2",
        "shapely>=2.1",
        "mcap>=1.6",
        # a bag's types that are not installed (tf2_msgs/TFMessage) decode from its own schema
        "mcap-ros2-support>=0.5",
        "PyYAML>=6",
        "mujoco>=4.0,<4.1",
        "matplotlib>=3.8",
    ],
    extras_require={
        # ROS 2 Jazzy from PyPI; on a machine with ROS 2 installed from its own packages these
        # come from there instead (colcon build, see README)
        "ros": ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces", "ros-jazzy-std-srvs"],
        "test": ["pytest>=8", "pytest-timeout>=2.3", "rosbags>=0.10", "hypothesis>=6.100"],
        # --engine ray: the experiment's jobs and the in-process trials as Ray tasks on a cluster
        "ray": ["ray==2.60.0"],
    },
    # the impedance law's 1 kHz arithmetic (primlafd_ros.control.compiled_law) and the simulated cell's
    # 1 kHz MuJoCo calls (primlafd_ros.sim.compiled_cycle) in C; optional: without a C compiler
    # the install goes on and the Python paths serve
    ext_modules=[Extension(f"{PACKAGE}.control._impedance", [f"{PACKAGE}/control/_impedance.c"], optional=True,
                           extra_compile_args=["-O2"]),
                 Extension(f"{PACKAGE}.sim._cycle", [f"{PACKAGE}/sim/_cycle.c"], optional=True,
                           extra_compile_args=["-O2"])],
    entry_points={"console_scripts": ["primlafd = primlafd_ros.cli:main"]},
    zip_safe=False,
)
