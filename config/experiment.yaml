# The paper's experiment (§4): Time and LfD on every task, then leave-one-out NoSim and Full,
# with the paper-faithful preset, the package's default one, and the default's learner from random
# points. 40 iterations x 2 trials, the learned skill on 20 fresh poses. Run: primlafd experiment --config config/experiment.yaml --out DIR
tasks: all            # or a list of task names (config/tasks.yaml)
presets: [paper, default, learner]   # learner: the default without the demonstration start (issue 35)
methods: [time, lfd, nosim, full]
seeds: [0, 1, 2]      # run seeds (0-99); several give a mean, a spread and an interval per cell
iterations: 40
trials_per_iteration: 2
evaluation_trials: 20
demonstrations: 10    # per task, recorded once in-process by the simulated person
L: 3                  # Full: the L most similar learned tasks
workers: 0            # parallel processes; 0 = one per core
