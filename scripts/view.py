"""Open the rover in its pit in MuJoCo's interactive viewer, at rest at the valley bottom (needs a display).

The same command as ``selfrescue-mj view``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("view", "view.py")
