"""Animate a rover's rescue: a trained run's greedy policy from the bottom at rest (as replay runs it), or an open-loop policy file's sequence, filmed from the side of the pit.

The frames show the chassis trail and the goal gate in the 3D scene, and a phase-plane inset and
a caption (decision, simulated time, throttle) drawn on each; the last one is held before the loop
starts over. GIF by default (the README's animation: --out docs/rescue.gif --force), WebP, or
MP4/WebM where ffmpeg is installed. The default GIF of a rescue of about 170 decisions weighs about
0.3 MB, under the README's 2 MB, and takes about 10 s to make.

Rendering is offscreen. MuJoCo picks its OpenGL platform once, from MUJOCO_GL, when it is first
imported, and unset on Linux that is GLFW, which needs a display: on a machine without one
(DISPLAY and WAYLAND_DISPLAY unset) this command sets MUJOCO_GL=egl itself before it imports
MuJoCo, so it runs headless as it is. A MUJOCO_GL you set is kept.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from selfrescue_mj.core.errors import SetupError
from selfrescue_mj.envs import ROVER_ENV_ID

SUMMARY = "animate a rover's rescue (a run's greedy policy or a policy file) as a GIF for the README"
DEFAULT_SIZE = (640, 360)
"""(width, height) of the frames: 16:9, big enough to see the 0.4 m rover in the 8 m pit (32 px),
and the default rescue's GIF stays near 0.3 MB."""
DEFAULT_FPS = 20.0
"""Frames per simulated second, played in real time: every decision but one in three of the
rover's 31 a second (S = 4), smooth to the eye, and a whole number of GIF hundredths (0.05 s)."""
DEFAULT_NAME = "rescue.gif"
"""The default output inside a run folder: rescue.gif, then rescue.1.gif, ... (never overwritten)."""
HEADLESS_GL = "egl"
"""MuJoCo's OpenGL platform on a machine without a display: EGL, which Mesa provides in software."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", type=Path, metavar="RUN", help="a rover run folder written by train, or an open-loop policy file (.json, from min-time)")
    p.add_argument("--out", type=Path, default=None, metavar="PATH",
                   help=f"the file to write: .gif, .webp, or .mp4/.webm with ffmpeg (default: RUN/{DEFAULT_NAME}, or <policy>.gif "
                        "beside a policy file; with .1, .2, ... before the suffix if that exists)")
    p.add_argument("--fps", type=float, default=DEFAULT_FPS, help="frames per simulated second; the animation plays in real time")
    p.add_argument("--width", type=int, default=DEFAULT_SIZE[0], help="frame width, pixels")
    p.add_argument("--height", type=int, default=DEFAULT_SIZE[1], help="frame height, pixels")
    p.add_argument("--seed", type=int, default=0, help="seeds tie-breaking in cells the policy never visited, as replay --seed does")
    p.add_argument("--force", action="store_true", help="let --out overwrite an existing file")


def prepare(argv: list[str]) -> None:
    """Before the command line is parsed (its parser imports MuJoCo): the OpenGL platform."""
    prefer_headless_gl()


def prefer_headless_gl(environ=os.environ) -> None:
    """MUJOCO_GL=egl where it is unset (or empty) on a Linux machine without a display, before
    mujoco is imported.

    MuJoCo reads MUJOCO_GL once, at its first import; unset or empty on Linux it means GLFW, which
    fails without an X or Wayland display. EGL renders offscreen without one. A MUJOCO_GL the user
    set, a display, or a mujoco already imported (its choice made) leave things as they are."""
    if (sys.platform.startswith("linux") and not environ.get("MUJOCO_GL") and not environ.get("DISPLAY")
            and not environ.get("WAYLAND_DISPLAY") and "mujoco" not in sys.modules):
        environ["MUJOCO_GL"] = HEADLESS_GL


def load_animation():
    """The animation module, with MuJoCo's OpenGL platform chosen first (``prefer_headless_gl``);
    SetupError, one line, where that platform or Pillow cannot be loaded."""
    prefer_headless_gl()
    try:
        import mujoco  # noqa: F401  (loads the OpenGL platform MUJOCO_GL names)
    except Exception as err:  # an unknown MUJOCO_GL (RuntimeError), or PyOpenGL without its library (osmesa: AttributeError)
        raise SetupError(f"MuJoCo cannot load OpenGL with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} ({type(err).__name__}: {err}); "
                         f"on a machine without a display set MUJOCO_GL={HEADLESS_GL} (software Mesa is enough)") from None
    try:
        from selfrescue_mj.viz import animation
    except ModuleNotFoundError as err:
        if err.name != "PIL":
            raise
        raise SetupError("animating needs Pillow: pip install 'selfrescue_mj[figures]'") from None
    return animation


def output_path(args: argparse.Namespace, default: Path) -> Path:
    """--out checked before any work (an existing file only with --force), or the default beside
    the run, made fresh as replay makes its .rrd (``replay.fresh_path``)."""
    from selfrescue_mj.cli.outputs import refuse_own_file
    from selfrescue_mj.viz.replay import check_output, fresh_path

    if args.out is None:
        return check_output(fresh_path(default.parent, default.name))
    refuse_own_file(args.out, "--out", sources=[args.run_dir])  # even with --force
    if os.path.lexists(args.out) and not args.out.is_dir() and not args.force:
        raise ValueError(f"{args.out} exists; choose another --out, or pass --force to overwrite it")
    return check_output(args.out, force=True)


def run(args: argparse.Namespace) -> int:
    animation = load_animation()
    from selfrescue_mj.training import run_folder as runs
    from selfrescue_mj.training.policies import OpenLoopPolicy, is_policy_file
    from selfrescue_mj.viz.replay import plan_policy_replay, plan_replay

    size = (args.width, args.height)
    animation.check_frames(size, args.fps)
    if is_policy_file(args.run_dir):
        env_id = OpenLoopPolicy.load(args.run_dir).env_id
        default = args.run_dir.with_suffix(".gif")
        title = f"open-loop policy {args.run_dir.stem}"
    else:
        config = runs.load_config(args.run_dir)  # a folder that holds no run is named before anything else
        env_id = config.env_id
        default = args.run_dir / DEFAULT_NAME
        trials = len(runs.read_metrics(args.run_dir))
        title = f"greedy policy after {trials} trials, {config.reward} reward" if trials else f"greedy policy, {config.reward} reward"
    if env_id != ROVER_ENV_ID:
        raise ValueError(f"{env_id} has no 3D model to film: animate renders the MuJoCo rover ({ROVER_ENV_ID}); "
                         "replay draws the paper's car in Rerun")
    animation.check_output_format(args.out if args.out is not None else default)  # before check_output makes any folder
    out = output_path(args, default)
    if is_policy_file(args.run_dir):
        replay = plan_policy_replay(args.run_dir)
    else:
        replay = plan_replay(args.run_dir, seed=args.seed)
    episode = replay.episodes[0]
    env = replay.config.make_env()
    try:
        base = env.unwrapped
        caption = animation.episode_caption(len(episode.arrays["x"]) - 1, episode.escaped, episode.failure, title)
        result = animation.animate(episode.arrays, base.model, base.scale, out, caption, size=size, fps=args.fps, force=args.force)
    finally:
        env.close()
    print(f"{episode.source}: {caption.outcome}")
    print(result.line())
    if out.suffix.lower() == ".gif" and result.bytes > animation.MAX_README_BYTES:
        print(f"warning: {out} is over {animation.MAX_README_BYTES / 1e6:g} MB, the most the README's animation should weigh; "
              "lower --width/--height or --fps", file=sys.stderr)
    return 0
