"""Export a run's greedy policy as one dependency-free C99 file or as JSON, for a robot's controller.

The same command as ``selfrescue-mj export``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("export", "export.py")
