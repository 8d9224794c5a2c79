"""Soak the rover's physics: random throttle from random starts, counting MuJoCo's warnings, NaN, flips and resets.

The same command as ``selfrescue-mj soak``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("soak", "soak.py")
