"""Where self-rescue works: heat maps of the rover's escapes (motor x tyre friction, pit depth x payload, ...) for rules and learned policies.

The same command as ``selfrescue-mj capability``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("capability", "capability.py")
