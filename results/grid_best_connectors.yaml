# The best sets of the connectors' grid search (benchmarks/ceiling.py, 2026-12-15; BENCHMARKS.md 'The guided search'): the
# expert with A = B = 8 mm and n2/T = 1.0 (rj45, 28/40 on 5200-5239), A = B = 8 mm (waterproof, 32/40)
rj45:
  contact_displacement: 0.03
  contact_force_threshold: 3.0
  search_amplitude_x: 0.008
  search_amplitude_y: 0.008
  search_frequency: 0.06
  yaw_frequency: 1.0
  search_depth: 0.016
  search_exit_depth: 0.002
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
  insertion_stiffness_roll: 0.5
  insertion_stiffness_pitch: 0.5
  insertion_stiffness_yaw: 0.5
waterproof:
  contact_displacement: 0.03
  contact_force_threshold: 3.0
  search_amplitude_x: 0.008
  search_amplitude_y: 0.008
  search_frequency: 0.06
  yaw_frequency: 0.6
  search_depth: 0.016
  search_exit_depth: 0.002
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
  insertion_stiffness_roll: 0.5
  insertion_stiffness_pitch: 0.5
  insertion_stiffness_yaw: 0.5
