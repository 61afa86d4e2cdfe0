task: parallelogram
hole:
- - -0.020866025403784443
  - -0.009160254037844387
- - 0.010288675134594808
  - -0.009160254037844387
- - 0.020866025403784436
  - 0.009160254037844387
- - -0.010288675134594815
  - 0.009160254037844387
params:
  contact_displacement: 0.0501589996275837
  contact_force_threshold: 4.988647245736643
  search_amplitude_x: 0.010254085163554711
  search_amplitude_y: 0.006985711615726968
  search_frequency: 0.040916064492153376
  yaw_frequency: 0.3368440502957748
  search_depth: 0.012523813046674118
  search_exit_depth: 0.007316475558828855
  search_stiffness_x: 361.06863780052146
  search_stiffness_y: 567.865049999519
  search_stiffness_z: 284.48220247624755
  search_stiffness_roll: 4.118773274725253
  search_stiffness_pitch: 12.960049057475182
  search_stiffness_yaw: 2.9883866600155233
  insertion_depth: 0.049455325646836766
  insertion_stiffness_x: 518.0191452017744
  insertion_stiffness_y: 489.3049784995665
  insertion_stiffness_z: 315.4824588701893
  insertion_stiffness_roll: 0.005117976725344426
  insertion_stiffness_pitch: 0.28677782337596225
  insertion_stiffness_yaw: 10.656385583693131
objective: lfd
eval_success_rate: 0.8
provenance:
  run: /tmp/s13/runsFa/parallelogram/default_lfd_seed7
  selected_iteration: 38
  first_success_iteration: 1
  search_space: Table 1
  config:
    task: parallelogram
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
