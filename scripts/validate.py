"""The rover against an independent rigid rolling model: docs/VALIDATION.md from docs/data/validation.json.

The same command as ``selfrescue-mj validate``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("validate", "validate.py")
