"""Learning and adapting a skill (paper §3): the objectives (eq. 8-9), the demonstrations' start,
Bayesian optimisation (plain and trust-region), the training loop and its configuration, the
search space and its parameterisation, transfer to a new shape (eq. 11), seeds, significance."""
