# The insertion task library (paper §4: 6 printed peg-hole pairs + 2 industrial connectors).
#
# Units: metres and degrees. Outlines are in the hole frame (z up, origin on the plate's top face
# at the hole centre), counter-clockwise or clockwise (normalised on load).
# A task gives its peg outline either as `vertices: [[x, y], ...]` or as a named generator
# (`generator: circle|regular_polygon|rectangle|parallelogram|ellipse|keyed_round|rj45_plug`
# with that generator's keyword arguments). Its hole is the peg outline offset outward by half the
# `clearance` (mitred corners), unless the task gives `hole:` explicitly (same two forms).
# Add a task by adding an entry here (or in your own file passed as --tasks-file): no code.
defaults:
  clearance: 0.001              # diametral clearance, m (1 mm for the printed pairs)
  depth: 0.020                  # insertion depth from the plate's top face to the seat, m
  success_tolerance: 0.002      # peg tip within this distance of the seated pose, m
  peg_length: 0.045             # peg length below the gripper fingers, m
  curve_tolerance: 4.9e-5       # max deviation of a tessellated curve from the true one, m
  nominal_hole_pose:            # where the robot believes the hole is (robot base frame)
    xyz: [0.45, 0.0, 0.10]
    rpy_deg: [0.0, 0.0, 0.0]

tasks:
  round:
    description: 3D-printed round peg, 30 mm diameter
    peg: {generator: circle, diameter: 0.030}
  triangle:
    description: 3D-printed equilateral triangle, 30 mm sides
    peg: {generator: regular_polygon, sides: 3, side: 0.030}
  parallelogram:
    description: 3D-printed parallelogram, 30 x 20 mm sides at 60 degrees
    peg: {generator: parallelogram, base: 0.030, side: 0.020, angle_deg: 60}
  rectangle:
    description: 3D-printed rectangle, 30 x 20 mm
    peg: {generator: rectangle, width: 0.030, height: 0.020}
  hexadecagon:
    description: 3D-printed regular 16-gon, 30 mm across corners
    peg: {generator: regular_polygon, sides: 16, circumradius: 0.015}
  ellipse:
    description: 3D-printed ellipse, 34 x 24 mm axes
    peg: {generator: ellipse, width: 0.034, height: 0.024}
  rj45:
    description: >-
      RJ45 (8P8C) plug into its jack. Plug body 11.68 x 6.6 mm with a 6.0 x 1.6 mm latch tab
      (modelled rigid); jack opening 11.94 mm wide (0.26 mm clearance); 14 mm to the seat.
    peg: {generator: rj45_plug, body_width: 0.01168, body_height: 0.0066, latch_width: 0.0060, latch_height: 0.0016}
    clearance: 0.00026
    depth: 0.014
    success_tolerance: 0.0015
  waterproof:
    description: >-
      Keyed round waterproof connector (M12-style): 16 mm plug body with a 3 x 1.5 mm coding key,
      0.3 mm clearance in its socket, 12 mm to the seat.
    peg: {generator: keyed_round, diameter: 0.016, key_width: 0.003, key_depth: 0.0015}
    clearance: 0.0003
    depth: 0.012
    success_tolerance: 0.0015
