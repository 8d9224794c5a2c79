"""The bottom layer, shared by every other: the terrain and equation (1), rewards, the paper's grid, statistics, errors and safe file writing."""
