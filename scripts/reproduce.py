"""Rebuild every figure and table of docs/RESULTS.md from nothing, through the sweep engine (--quick: a small version).

The same command as ``selfrescue-mj reproduce``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("reproduce", "reproduce.py")
