"""Benchmarks, as ratios measured in one run: env step rates, training throughput, physics bound, logging cost.

The same command as ``selfrescue-mj bench``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("bench", "bench.py")
