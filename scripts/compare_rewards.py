"""The paper's claim over many seeds: trials to the first escape under each reward, with a median, its bootstrap interval and a permutation test.

The same command as ``selfrescue-mj compare``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("compare", "compare_rewards.py")
