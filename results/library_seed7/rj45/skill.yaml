task: rj45
hole:
- - -0.00597
  - -0.00343
- - 0.00597
  - -0.00343
- - 0.00597
  - 0.00343
- - 0.00313
  - 0.00343
- - 0.00313
  - 0.00503
- - -0.00313
  - 0.00503
- - -0.00313
  - 0.00343
- - -0.00597
  - 0.00343
params:
  contact_displacement: 0.05
  contact_force_threshold: 5.522332926495752
  search_amplitude_x: 0.006925956722243498
  search_amplitude_y: 0.004903064133512555
  search_frequency: 0.06211180124223603
  yaw_frequency: 0.6211180124223603
  search_depth: 0.013404969870977891
  search_exit_depth: 0.002387029679292171
  search_stiffness_x: 600.0
  search_stiffness_y: 600.0
  search_stiffness_z: 395.0957548561938
  search_stiffness_roll: 5.0
  search_stiffness_pitch: 5.0
  search_stiffness_yaw: 5.0
  insertion_depth: 0.0345169963018158
  insertion_stiffness_x: 600.0
  insertion_stiffness_y: 600.0
  insertion_stiffness_z: 396.52631792501154
  insertion_stiffness_roll: 0.27257100724431066
  insertion_stiffness_pitch: 0.27257100724431066
  insertion_stiffness_yaw: 5.0
objective: lfd
eval_success_rate: 0.5
provenance:
  run: /tmp/s13/runsFb/rj45/default_lfd_seed7
  selected_iteration: 26
  first_success_iteration: 1
  search_space: Table 1
  config:
    task: rj45
    objective: lfd
    iterations: 40
    trials_per_iteration: 2
    seed: 7
    evaluation_trials: 20
    initial_points: 10
    episode_time_limit: 20.0
    kernel: isotropic
    optimizer: trust_region
    parameterisation: feasible
    progress: true
    initial_design: demonstrations
    selection: model
    region: 0.4
    perturbed_dims: 5.0
    retest_iterations: 0
