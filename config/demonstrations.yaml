# How demonstration and trial bags become trajectories for the learned objective (paper §3.3).
# Any rosbag2 MCAP with these topics works: a kinesthetic-teaching recording on a real robot
# needs its TCP pose topic and the fixture's (hole's) pose, in one base frame.
pose_topic: /ee_pose                        # geometry_msgs/PoseStamped, the TCP (peg tip)
hole_pose_topic: /mujoco_bridge/hole_pose   # geometry_msgs/PoseStamped, the hole frame (z up)
# the trajectory spans the messages of the first of these topics present in the bag
phase_topics: [/demonstrator/state, /primitive_policy/state]
rate_hz: 10                                 # the policy's rate
# the state vector x_i, in the hole frame: any of x y z (mm), roll pitch yaw (deg)
state: [x, y, z, yaw]
