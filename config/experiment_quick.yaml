# A few minutes on two cores: four shapes, fewer iterations, a shorter evaluation. Same code path
# as config/experiment.yaml. Run: primlafd experiment --config config/experiment_quick.yaml --out DIR
tasks: [triangle, rectangle, parallelogram, hexadecagon]
presets: [paper, default, learner]   # the arms of config/experiment.yaml
methods: [time, lfd, nosim, full]
seeds: [0]
iterations: 6
trials_per_iteration: 2
evaluation_trials: 10
demonstrations: 10
L: 2                  # Full: the 2 most similar of the 3 other tasks; NoSim: all 3
workers: 0
