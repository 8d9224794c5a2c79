"""Studies built from many runs: sweeps, the paper's figures, the learners' comparison, capability maps, near-optimal and benchmarks."""
