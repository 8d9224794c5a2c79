"""Evaluate a trained run's greedy policy from the valley bottom and from spread starts; prints a summary (--json writes the whole report).

The same command as ``selfrescue-mj evaluate``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("evaluate", "evaluate.py")
