"""The fastest escape from a start, found by search and checked by replaying it, saved as a policy that evaluate and replay take.

The same command as ``selfrescue-mj min-time``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("min-time", "min_time.py")
