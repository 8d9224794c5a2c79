"""Issue 13's figure of merit: the learned escapes against minimum time over held-out seeds.

The same command as ``selfrescue-mj near-optimal``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("near-optimal", "near_optimal.py")
