# FANUC LR Mate 200iD (7 kg payload, 717 mm reach), the package's default arm. The tool it carries
# (ATI Mini45 wrist F/T sensor, a small parallel gripper, the task's peg) and the control rate are
# in tool.yaml. Read by primlafd_ros.core.robot.description; sim/scene.py writes the MJCF.
#
# Kinematics: standard DH (T_i = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha)), FANUC's published
# link lengths. Masses are plausible splits of the arm's 25 kg; inertias follow from the capsule
# geoms. Armature stands in for reflected rotor inertia; torque limits are of the class of the
# LR Mate's motors behind their reducers (J4-J6 allowable wrist moments 16.6 / 16.6 / 9.4 Nm).
robot:
  name: lrmate200id
  joints:
    #        a (m)   alpha (deg)  d (m)  theta_offset (deg)  mass  radius  armature  damping  torque_limit  range_deg
    - {a: 0.050, alpha: -90, d: 0.330, theta_offset: 0,   mass: 4.0, radius: 0.060, armature: 0.50, damping: 1.0, torque_limit: 120.0, range: [-170, 170]}
    - {a: 0.330, alpha: 0,   d: 0.000, theta_offset: -90, mass: 5.5, radius: 0.050, armature: 0.50, damping: 1.0, torque_limit: 120.0, range: [-100, 145]}
    - {a: 0.035, alpha: -90, d: 0.000, theta_offset: 0,   mass: 3.5, radius: 0.045, armature: 0.30, damping: 0.8, torque_limit: 60.0,  range: [-70, 205]}
    - {a: 0.000, alpha: 90,  d: 0.335, theta_offset: 0,   mass: 2.5, radius: 0.035, armature: 0.05, damping: 0.2, torque_limit: 16.6,  range: [-190, 190]}
    - {a: 0.000, alpha: -90, d: 0.000, theta_offset: 0,   mass: 1.0, radius: 0.030, armature: 0.05, damping: 0.2, torque_limit: 16.6,  range: [-125, 125]}
    - {a: 0.000, alpha: 0,   d: 0.080, theta_offset: 0,   mass: 0.3, radius: 0.025, armature: 0.02, damping: 0.1, torque_limit: 9.4,   range: [-360, 360]}
  joint_names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6]
  home_deg: [0, 20, 20, 0, 60, 0]   # where the inverse kinematics starts (the start pose above the hole)
  base_height: 0.0           # robot base frame = world frame
