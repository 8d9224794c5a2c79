"""Print how closely one decision of the MuJoCo rover follows one step of the paper's equation (1).

The same command as ``selfrescue-mj fidelity``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("fidelity", "fidelity.py")
