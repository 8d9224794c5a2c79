"""Print how closely one decision of the MuJoCo rover follows one step of the paper's equation (1).

From a spread of paper-unit states (x, v) and throttles u, the rover is placed at (x, v) as
``reset(options={"x": x, "v": v})`` does, takes one decision with throttle u, and its mapped
state (x', v') is compared with equation (1)'s step from the same (x, v, u). Errors are
rover minus paper, in paper units; the velocity error is also given as a fraction of the
paper's gravity term 0.0025 (one step's change of v on a 45-degree slope). The table in
models/README.md is this script's output:

    selfrescue-mj fidelity              # S = 4 (or python scripts/fidelity.py)
    selfrescue-mj fidelity --scale 2.5
"""

from __future__ import annotations

import argparse

import numpy as np

from selfrescue_mj.core import terrain
from selfrescue_mj.core.dynamics import paper_step
from selfrescue_mj.envs.actions import THROTTLE

SUMMARY = "one rover decision against one step of equation (1), over a spread of states"
XS = (-1.05, -0.9, -0.75, -0.6, -0.45, -0.3, -0.15, 0.0, 0.15, 0.3, 0.45)
"""Start positions: the valley from near the wall to near the goal."""
VS = (-0.04, -0.02, 0.0, 0.02, 0.04)
"""Start velocities, paper units per step (|v| reaches about 0.06 while rocking out)."""


def grounded(x: float, v: float) -> bool:
    """Whether the rover can start at (x, v) on the ground (``check_grounded_start``)."""
    from selfrescue_mj.envs.pit_escape import check_grounded_start

    try:
        check_grounded_start(x, v)
    except ValueError:
        return False
    return True


def errors(env, x: float, v: float, action: int) -> tuple[float, float]:
    """(x' error, v' error) of one rover decision from (x, v) with ``action``, rover minus paper."""
    env.reset(options={"x": x, "v": v})
    x0, v0 = env.paper_state()  # where the placement really put it
    env.step(action)
    x1, v1 = env.paper_state()
    xp, vp = paper_step(x0, v0, THROTTLE[action])
    return x1 - xp, v1 - vp


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scale", type=float, default=terrain.DEFAULT_SCALE, help="S, metres per paper unit")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.envs.pit_escape import PitEscapeEnv

    env = PitEscapeEnv(scale=args.scale)
    print(f"One rover decision against one step of equation (1), S = {env.scale:g} m, dt = {env.dt * 1000:.2f} ms;")
    states = [(x, v) for x in XS for v in VS if grounded(x, v)]
    skipped = len(XS) * len(VS) - len(states)
    print(f"{len(VS)} velocities {VS} x 3 throttles per row, less {skipped} starts too fast to stay on the ground there "
          f"({3 * len(states)} decisions); errors are rover - paper, paper units.\n")
    print(f"| x | slope | mean v error | max abs v error | max abs v error / {terrain.GRAVITY:g} | max abs x error |")
    print("|---|---|---|---|---|---|")
    all_ex, all_ev = [], []
    for x in XS:
        ex, ev = zip(*(errors(env, x, v, a) for v in VS if (x, v) in states for a in range(len(THROTTLE))), strict=True)
        ex, ev = np.array(ex), np.array(ev)
        all_ex.extend(ex)
        all_ev.extend(ev)
        print(f"| {x:+.2f} | {terrain.slope(x):+.2f} | {ev.mean():+.5f} | {abs(ev).max():.5f} | "
              f"{abs(ev).max() / terrain.GRAVITY:.2f} | {abs(ex).max():.5f} |")
    all_ex, all_ev = np.abs(all_ex), np.abs(all_ev)
    print(f"| all | | | {all_ev.max():.5f} (mean {all_ev.mean():.5f}) | {all_ev.max() / terrain.GRAVITY:.2f} | "
          f"{all_ex.max():.5f} (mean {all_ex.mean():.5f}) |")
    env.close()
    return 0
