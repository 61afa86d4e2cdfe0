# Hand-found primitive parameters per task: what a practitioner tunes by hand (paper §1), found
# here by a person running `primlafd episode` on a few seeds and adjusting one thing at a time.
# They show each task is solvable inside Table 1; learning starts from the Table-1 box, not here.
# Success over seeds 0-19 (±5 mm / ±6° hole-pose error): see BENCHMARKS.md.
round: &printed
  contact_displacement: 0.03      # alignment ends 10 mm above the nominal plate; +-5 mm error
  contact_force_threshold: 3.0
  search_amplitude_x: 0.007       # pose error + friction lag; larger sweeps pass the hole too fast
  search_amplitude_y: 0.007
  search_frequency: 0.06          # one Lissajous figure in ~17 s
  yaw_frequency: 0.6
  search_depth: 0.016             # ~6 N pressing at k_z = 400: the peg drops as soon as it can
  search_exit_depth: 0.005
  search_stiffness_x: 600.0
  search_stiffness_y: 600.0
  search_stiffness_z: 400.0
  search_stiffness_roll: 10.0
  search_stiffness_pitch: 10.0
  search_stiffness_yaw: 3.0
  insertion_depth: 0.04
  insertion_stiffness_x: 600.0
  insertion_stiffness_y: 600.0
  insertion_stiffness_z: 600.0
  insertion_stiffness_roll: 0.5   # ~1 N m/rad or less, or a 6 deg tilt jams
  insertion_stiffness_pitch: 0.5
  insertion_stiffness_yaw: 0.5
triangle: *printed
parallelogram: *printed
rectangle: *printed
hexadecagon: *printed
ellipse: *printed
rj45: &connector
  <<: *printed
  search_exit_depth: 0.002        # tight connectors jam a few mm in while still searching
waterproof:
  <<: *connector
  search_amplitude_x: 0.006
  search_amplitude_y: 0.006
