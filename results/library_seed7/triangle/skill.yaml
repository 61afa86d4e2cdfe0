task: triangle
hole:
- - 0.01586602540378444
  - -0.009160254037844387
- - 3.522965342513827e-18
  - 0.018320508075688777
- - -0.015866025403784446
  - -0.009160254037844377
params:
  contact_displacement: 0.060050518354976816
  contact_force_threshold: 3.8757016220630476
  search_amplitude_x: 0.005406475972560039
  search_amplitude_y: 0.007901752959268666
  search_frequency: 0.07389453242893683
  yaw_frequency: 1.0393318492700998
  search_depth: 0.009397134610137447
  search_exit_depth: 0.0021844970118635215
  search_stiffness_x: 599.0891713482233
  search_stiffness_y: 527.6693896631385
  search_stiffness_z: 453.1952838286561
  search_stiffness_roll: 7.2786233400558595
  search_stiffness_pitch: 4.2121076088624525
  search_stiffness_yaw: 13.256398299453787
  insertion_depth: 0.04773199821379775
  insertion_stiffness_x: 439.72521035731745
  insertion_stiffness_y: 339.3898545480907
  insertion_stiffness_z: 470.5950025416773
  insertion_stiffness_roll: 0.1283717754864395
  insertion_stiffness_pitch: 0.5665526072037266
  insertion_stiffness_yaw: 5.754177129169045
objective: lfd
eval_success_rate: 0.85
provenance:
  run: /tmp/s13/runsFa/triangle/default_lfd_seed7
  selected_iteration: 38
  first_success_iteration: 1
  search_space: Table 1
  config:
    task: triangle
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
