"""Open the rover in its pit in MuJoCo's interactive viewer, at rest at the valley bottom (needs a display)."""

from __future__ import annotations

import os

import mujoco

from selfrescue_mj import assets, terrain
from selfrescue_mj.cli import Parser, run_main


def main(argv=None) -> int:
    p = Parser(prog="view.py", description=__doc__)
    p.add_argument("--scale", type=float, default=terrain.DEFAULT_SCALE, help="metres per paper unit (default %(default)s)")
    args = p.parse_args(argv)
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise ValueError("no display: MuJoCo's viewer needs one (headless, use scripts/replay.py --serve)")
    import mujoco.viewer

    model = assets.load_pit(args.scale)
    data = mujoco.MjData(model)
    # qpos0 stands the rover at the origin, on the 45-degree wall; "home" is the valley bottom.
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.viewer.launch(model, data)
    return 0


if __name__ == "__main__":
    run_main(main, "view.py")
