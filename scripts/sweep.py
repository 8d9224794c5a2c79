"""The paper's Fig. 4 measured: trials to the first escape against the grid resolution n, for several values of alpha or epsilon, over many seeds.

The same command as ``selfrescue-mj sweep``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("sweep", "sweep.py")
