# The tool every arm carries unless its robot description says otherwise (core/robot/description.py):
# an ATI Mini45 F/T sensor on the flange, a compact parallel gripper holding the task's peg, and the
# control rate. A robot YAML may give its own ft_sensor / gripper / control sections.
ft_sensor:                   # ATI Mini45: 45 mm diameter, 15.7 mm tall, 92 g
  frame_id: ft_sensor
  radius: 0.0225
  height: 0.0157
  mass: 0.092
  cutoff_hz: 50.0            # 2nd-order Butterworth low-pass on the 1 kHz signal

gripper:                     # a compact electric parallel gripper holding the peg
  size: [0.060, 0.040, 0.070]   # x, y, z (m), along the flange axis
  mass: 0.60
  finger_length: 0.020       # the peg's top this far up into the fingers
  peg_density: 1250          # PLA, kg/m^3

control:
  timestep: 0.001            # 1 kHz, as the paper's torque stream
