"""Open the rover in its pit in MuJoCo's interactive viewer, at rest at the valley bottom (needs a display)."""

from __future__ import annotations

import argparse

from selfrescue_mj.core import terrain
from selfrescue_mj.core.errors import SetupError

SUMMARY = "the scene in MuJoCo's interactive viewer (needs a display)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scale", type=float, default=terrain.DEFAULT_SCALE, help="S, metres per paper unit")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.viz.rerun_log.server import has_display

    if not has_display():
        raise SetupError("no display: MuJoCo's viewer needs one (DISPLAY or WAYLAND_DISPLAY is unset; headless, use replay --serve)")
    import mujoco
    import mujoco.viewer

    from selfrescue_mj.envs import assets
    from selfrescue_mj.envs.pit_escape import PitEscapeEnv

    model = assets.load_pit(PitEscapeEnv.check_options({"scale": args.scale})["scale"])
    data = mujoco.MjData(model)
    # qpos0 stands the rover at the origin, on the 45-degree wall; "home" is the valley bottom.
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.viewer.launch(model, data)
    return 0
