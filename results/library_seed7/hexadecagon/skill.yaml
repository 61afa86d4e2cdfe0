task: hexadecagon
hole:
- - 0.00302581101393175
  - -0.015211779206048458
- - 0.008616780743969299
  - -0.012895923717049463
- - 0.012895923717049465
  - -0.008616780743969293
- - 0.015211779206048456
  - -0.0030258110139317535
- - 0.015211779206048456
  - 0.0030258110139317535
- - 0.012895923717049465
  - 0.00861678074396929
- - 0.008616780743969293
  - 0.012895923717049465
- - 0.003025811013931754
  - 0.015211779206048456
- - -0.003025811013931752
  - 0.015211779206048456
- - -0.008616780743969285
  - 0.01289592371704947
- - -0.012895923717049467
  - 0.00861678074396929
- - -0.015211779206048456
  - 0.003025811013931758
- - -0.015211779206048456
  - -0.003025811013931755
- - -0.012895923717049458
  - -0.008616780743969307
- - -0.008616780743969293
  - -0.012895923717049467
- - -0.0030258110139317613
  - -0.015211779206048454
params:
  contact_displacement: 0.060050518354976816
  contact_force_threshold: 2.9028294155808227
  search_amplitude_x: 0.003305094487071629
  search_amplitude_y: 0.007219935341375006
  search_frequency: 0.0742876141899431
  yaw_frequency: 0.8650637355753273
  search_depth: 0.009811529864476148
  search_exit_depth: 0.0022177582148737566
  search_stiffness_x: 599.0891713482233
  search_stiffness_y: 527.6693896631385
  search_stiffness_z: 553.6750129361918
  search_stiffness_roll: 2.901017473923551
  search_stiffness_pitch: 8.887961022131256
  search_stiffness_yaw: 12.26920531133902
  insertion_depth: 0.042658702646773586
  insertion_stiffness_x: 487.478728049248
  insertion_stiffness_y: 288.92469089487594
  insertion_stiffness_z: 549.6339601676015
  insertion_stiffness_roll: 0.031424092827228994
  insertion_stiffness_pitch: 0.5792315030073402
  insertion_stiffness_yaw: 4.533690956518943
objective: lfd
eval_success_rate: 0.75
provenance:
  run: /tmp/s13/runsFb/hexadecagon/default_lfd_seed7
  selected_iteration: 39
  first_success_iteration: 1
  search_space: Table 1
  config:
    task: hexadecagon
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
