"""One training run and what it leaves: the config, run folders with checkpoints, evaluation, the compiled learner, and the open-loop and minimum-time policies."""
