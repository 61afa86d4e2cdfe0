task: rectangle
hole:
- - -0.0155
  - -0.0105
- - 0.0155
  - -0.0105
- - 0.0155
  - 0.0105
- - -0.0155
  - 0.0105
params:
  contact_displacement: 0.05552404973483225
  contact_force_threshold: 4.025211203914255
  search_amplitude_x: 0.010631314665177305
  search_amplitude_y: 0.0061668267963980615
  search_frequency: 0.04361052094710594
  yaw_frequency: 0.7697810476562
  search_depth: 0.010220750024255747
  search_exit_depth: 0.002994449048703129
  search_stiffness_x: 371.26497274832815
  search_stiffness_y: 535.5006796194739
  search_stiffness_z: 426.068774958542
  search_stiffness_roll: 5.769302788333999
  search_stiffness_pitch: 17.523170877092355
  search_stiffness_yaw: 4.382274582128247
  insertion_depth: 0.04921454243317014
  insertion_stiffness_x: 559.118783783382
  insertion_stiffness_y: 435.3914223608767
  insertion_stiffness_z: 298.4466323401208
  insertion_stiffness_roll: 0.00022921391510256938
  insertion_stiffness_pitch: 0.20268663670541331
  insertion_stiffness_yaw: 5.8845103229315
objective: lfd
eval_success_rate: 0.8
provenance:
  run: /tmp/s13/runsFa/rectangle/default_lfd_seed7
  selected_iteration: 36
  first_success_iteration: 1
  search_space: Table 1
  config:
    task: rectangle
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
