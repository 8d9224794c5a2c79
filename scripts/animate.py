"""Animate a rover's rescue (a run's greedy policy, or an open-loop policy file) as a GIF for the README.

The same command as ``selfrescue-mj animate``; ``--help`` lists every flag and its default. The
README's animation: ``python scripts/animate.py RUN --out docs/rescue.gif --force``.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("animate", "animate.py")
