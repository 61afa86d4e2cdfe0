"""The training graph with ROS 2 launch (machines with ROS 2 Jazzy installed; ``primlafd graph``
starts the same five processes where ``ros2 launch`` is not available):

    ros2 launch primlafd_ros primlafd.launch.py task:=round objective:=lfd out:=$HOME/primlafd_runs/round
    ros2 service call /optimizer/start_training std_srvs/srv/Trigger
    ros2 topic echo /optimizer/progress

Keep DDS local as the package does: export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a
ROS_DOMAIN_ID of your own before launching.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import UnlessCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = {
    "task": ("round", "task of config/tasks.yaml (or of tasks_file)"),
    "tasks_file": ("", "task library YAML; '' = the package's"),
    "robot": ("", "robot description file (DH YAML or URDF); '' = the FANUC LR Mate 200iD"),
    "objective": ("lfd", "lfd | time"),
    "iterations": ("40", "BO iterations"),
    "trials_per_iteration": ("2", "trials per iteration, each on a fresh hole pose"),
    "seed": ("0", "run seed (0-99)"),
    "evaluation_trials": ("20", "fresh trials for the learned skill"),
    "time_limit": ("20.0", "episode time limit, s of sim time"),
    "search_space": ("", "search-space YAML; '' = Table 1"),
    "objective_model": ("", "LfD model JSON (primlafd demos fit)"),
    "demos_dir": ("", "demonstration bags; '' = <out>/demos"),
    "out": ("primlafd_runs/latest", "run directory (history.json, bags/, ...)"),
    "in_loop_controller": ("false", "true: the impedance controller in mujoco_bridge's process and 1 kHz loop "
                                    "(ros2_control style; topics at 100 Hz)"),
}


def generate_launch_description():
    arg = {name: LaunchConfiguration(name) for name in ARGUMENTS}
    common = {"task": arg["task"], "tasks_file": arg["tasks_file"]}
    arm = {**common, "robot": arg["robot"]}
    nodes = [
        Node(package="primlafd_ros", executable="mujoco_bridge",
             parameters=[{**arm, "in_loop_controller": arg["in_loop_controller"]}]),
        Node(package="primlafd_ros", executable="impedance_controller", parameters=[arm],
             condition=UnlessCondition(arg["in_loop_controller"])),
        Node(package="primlafd_ros", executable="primitive_policy",
             parameters=[{**arm, "use_sim_time": True, "lockstep": True, "time_limit": arg["time_limit"]}]),
        Node(package="primlafd_ros", executable="bag_recorder",
             parameters=[{"output_dir": arg["out"], "use_sim_time": True}]),
        Node(package="primlafd_ros", executable="optimizer",
             parameters=[{**common, "output_dir": arg["out"],
                          **{k: arg[k] for k in ("objective", "iterations", "trials_per_iteration", "seed",
                                                 "evaluation_trials", "search_space", "objective_model",
                                                 "demos_dir")}}]),
    ]
    return LaunchDescription([DeclareLaunchArgument(n, default_value=d, description=h)
                              for n, (d, h) in ARGUMENTS.items()] + nodes)
