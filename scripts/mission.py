"""The rover's mission on its own sensors: drive toward a goal beyond the pit, detect being stuck, rescue itself, drive on.

The same command as ``selfrescue-mj mission``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("mission", "mission.py")
