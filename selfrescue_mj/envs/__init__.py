"""The envs: the paper's mountain car (equation 1) and the MuJoCo rover in the pit."""
