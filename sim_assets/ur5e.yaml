# Universal Robots UR5e (5 kg payload, 850 mm reach) in the project's DH format
# (core/robot/description.py: T_i = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha), angles in deg).
# It carries the package's tool (tool.yaml: ATI Mini45, gripper, peg) like the FANUC.
#
# Sources (published parameters, not measured here):
# - DH parameters (a, d, alpha), link masses and centres of mass (com, in DH frame i): Universal
#   Robots, "DH Parameters for calculations of kinematics and dynamics", universal-robots.com,
#   article ur/application-installation/dh-parameters-for-calculations-of-kinematics-and-dynamics.
# - Inertia tensors about the centres of mass, in the DH frames' orientation ([ixx, iyy, izz, ixy,
#   ixz, iyz], kg m^2): Universal Robots' ROS 2 description, UniversalRobots/
#   Universal_Robots_ROS2_Description, config/ur5e/physical_parameters.yaml (inertia_parameters.tensor).
# - Torque limits: the UR5e's joint sizes (base, shoulder, elbow: size 3, 150 N m; wrists: size 1,
#   28 N m), UR5e technical specifications; joint ranges +-360 deg.
# Not published: reflected rotor inertia and joint friction; armature and damping are 0 here
# (as in the URDF, sim_assets/ur5e.urdf, so that both give the same arm model).
robot:
  name: ur5e
  joints:
    - {a: 0.0,     alpha: 90,  d: 0.1625, theta_offset: 0, mass: 3.761, radius: 0.060, armature: 0, damping: 0, torque_limit: 150.0, range: [-360, 360],
       com: [0.0, -0.02561, 0.00193],  inertia: [0.00700210, 0.00648091, 0.00657286, 0.00000073, -0.00001053, 0.00049994]}
    - {a: -0.425,  alpha: 0,   d: 0.0,    theta_offset: 0, mass: 8.058, radius: 0.054, armature: 0, damping: 0, torque_limit: 150.0, range: [-360, 360],
       com: [0.2125, 0.0, 0.11336],    inertia: [0.01505885, 0.33388086, 0.33247207, -0.00005400, 0.00000563, -0.00000181]}
    - {a: -0.3922, alpha: 0,   d: 0.0,    theta_offset: 0, mass: 2.846, radius: 0.040, armature: 0, damping: 0, torque_limit: 150.0, range: [-360, 360],
       com: [0.15, 0.0, 0.0265],       inertia: [0.00399632, 0.07879254, 0.07848510, -0.00001365, 0.00137272, -0.00000660]}
    - {a: 0.0,     alpha: 90,  d: 0.1333, theta_offset: 0, mass: 1.370, radius: 0.035, armature: 0, damping: 0, torque_limit: 28.0,  range: [-360, 360],
       com: [0.0, -0.0018, 0.01634],   inertia: [0.00165491, 0.00135962, 0.00126279, -0.00000282, -0.00000438, 0.00010157]}
    - {a: 0.0,     alpha: -90, d: 0.0997, theta_offset: 0, mass: 1.300, radius: 0.035, armature: 0, damping: 0, torque_limit: 28.0,  range: [-360, 360],
       com: [0.0, 0.0018, 0.01634],    inertia: [0.00135617, 0.00127827, 0.00096614, -0.00000274, 0.00000444, -0.00005048]}
    - {a: 0.0,     alpha: 0,   d: 0.0996, theta_offset: 0, mass: 0.365, radius: 0.032, armature: 0, damping: 0, torque_limit: 28.0,  range: [-360, 360],
       com: [0.0, 0.0, -0.001159],     inertia: [0.00018694, 0.00018908, 0.00025756, 0.00000006, -0.00000017, -0.00000092]}
  joint_names: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
  # no home_deg: the inverse kinematics starts from q = 0, as for the URDF (which has no place for
  # one), so both descriptions start every trial from the same joint angles
