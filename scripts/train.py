"""Train the paper's Q-learner headless: the rover in the MuJoCo pit by default, or the paper's car.

The same command as ``selfrescue-mj train``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("train", "train.py")
