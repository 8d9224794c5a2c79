"""Replay a trained run's greedy policy (or its saved episodes) to a Rerun .rrd; --serve hosts the web viewer on 127.0.0.1.

The same command as ``selfrescue-mj replay``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("replay", "replay.py")
