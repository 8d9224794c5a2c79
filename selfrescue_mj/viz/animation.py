"""The rescue as an animation: a replayed rover episode through a side view of the pit, with the chassis trail and the goal gate in the 3D scene and a phase-plane inset and a caption on each frame, saved as a GIF (small enough for the README) or a video.

MuJoCo renders (``mujoco.Renderer``, offscreen: a machine without a display needs
``MUJOCO_GL=egl``, chosen before mujoco is first imported); Pillow draws the inset and caption and
writes GIF and WebP; ffmpeg, where it is installed, writes MP4 and WebM. ``replay --video`` logs
the same camera frames, without the Pillow drawing (the viewer has its own phase plane and time
panel), into its Rerun recording (``log_camera_frames``).
"""

from __future__ import annotations

import copy
import io
import itertools
import math
import os
import shutil
import subprocess
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
from PIL import Image, ImageDraw, ImageFont

from selfrescue_mj.core.errors import SetupError
from selfrescue_mj.core.terrain import V_MAX, X_GOAL, X_MIN
from selfrescue_mj.envs.actions import THROTTLE
from selfrescue_mj.learners.rollout import describe_outcome
from selfrescue_mj.viz.rerun_log.names import CAMERA, EPISODE, SIM_TIME, STEP
from selfrescue_mj.viz.rerun_log.scene import ACTION_COLORS, GOAL_COLOR, TRAIL_COLOR, LoggedEpisode, Scene

# --- What is filmed ----------------------------------------------------------------------------
MAX_FPS = 50.0
"""Above this a GIF frame would last under 0.02 s, which browsers stretch to 0.1 s."""
MIN_SIDE = 64
"""Pixels: the smallest frame side the inset and caption fit in."""
HOLD_END_SECONDS = 1.5
"""How long the last frame, the rover at the goal, stays before the GIF loops back to the bottom."""
MAX_README_BYTES = 2_000_000
"""The most the README's animation may weigh: every visit to the repository's page fetches it."""
SIDE_CAMERA = "side"
"""The scene's fixed camera in front of the pit (models/scene.xml); the view keeps its direction."""
VIEW_FOVY = 20.0
"""Degrees of the view's vertical field: from about as far as the side camera (12 m at S = 4), so
the pit's near edge does not loom over the rover as it does from close up."""
VIEW_X = (X_MIN - 0.08, X_GOAL + 0.22)
"""Paper-unit x the view spans: the end wall on the left to a little past the goal gate on the right."""
VIEW_Z = (-0.5, 0.58)
"""Paper-unit height the view spans: from below the valley floor (room for the caption) to above the goal gate."""
TRAIL_WIDTH_FRACTION = 0.011
"""The chassis path's width as a fraction of the frame's height (4 px at 360): drawn as GL lines,
which software GL draws in a third of the time a tube of capsules takes."""
TRAIL_RGBA = (*(c / 255 for c in TRAIL_COLOR), 1.0)
"""The Rerun replay's trail colour, so the animation and the 3D view read alike."""
TRAIL_EMISSION = 0.5
"""Self-lit share of the trail's colour: it stays red on the valley's shaded side too."""
SHADOW_SIZE = 1024
"""Shadow map side, on the renderer's copy of the model: the scene's 4096 costs software GL half
of each frame's time, and at these frame sizes looks no different."""
PALETTE_SAMPLES = 8
"""Frames, spread over the episode, that the GIF's one palette is made from."""
FORMATS = {".gif": "Pillow", ".webp": "Pillow", ".mp4": "ffmpeg", ".webm": "ffmpeg"}
"""Output suffixes and what writes each."""
FFMPEG_CODECS = {".mp4": ("mp4", ["-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "26"]),
                 ".webm": ("webm", ["-c:v", "libvpx-vp9", "-pix_fmt", "yuv420p", "-crf", "36", "-b:v", "0"])}
"""ffmpeg's muxer and encoder options per video suffix: yuv420p plays in every browser."""
WEBP_QUALITY = 75
"""Lossy WebP, without the GIF's palette banding; it stores whole frames, so it weighs about twice the GIF."""
VIDEO_SIZE = (640, 360)
"""(width, height) of the frames replay --video logs: the README animation's size."""
JPEG_QUALITY = 80
"""Of the frames replay --video logs: about 14 kB a frame at 640 x 360, where raw RGB is 690 kB."""

# --- What is drawn on the frames ---------------------------------------------------------------
INSET_FRACTION = (0.3, 0.27)
"""The phase-plane inset's width and height as fractions of the frame's."""
MARGIN_FRACTION = 0.02
"""Gap between the frame's edge and the inset or caption, as a fraction of the frame's height."""
FONT_FRACTION = 0.05
"""Caption font size as a fraction of the frame's height (18 px at 360)."""
PANEL_RGBA = (15, 20, 30, 170)
"""Translucent dark behind the inset and caption: legible over sky and terrain alike."""
TEXT_RGB = (235, 235, 235)
AXIS_RGB = (120, 125, 135)
GOAL_RGB = GOAL_COLOR[:3]
ACTION_WORDS = ("push left", "coast", "push right")
"""The actions' names, by index, as the README's action table gives them."""


def check_frames(size: tuple[int, int], fps: float) -> None:
    """ValueError, before any work, for a frame size or rate that cannot be filmed."""
    if min(size) < MIN_SIDE:
        raise ValueError(f"frames must be at least {MIN_SIDE} x {MIN_SIDE} pixels, got {size[0]} x {size[1]}")
    if not 0 < fps <= MAX_FPS:  # NaN fails this too
        raise ValueError(f"--fps must be in (0, {MAX_FPS:g}], got {fps}")


def check_output_format(path: Path) -> str:
    """What writes ``path`` (``FORMATS``), checked before any work: ValueError for an unknown suffix,
    SetupError for a video when ffmpeg is not installed."""
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"cannot write {path.name}: the animation is written as {', '.join(FORMATS)}")
    if FORMATS[suffix] == "ffmpeg" and shutil.which("ffmpeg") is None:
        raise SetupError(f"writing {suffix} needs ffmpeg on PATH (apt-get install ffmpeg); .gif and .webp need only Pillow")
    return FORMATS[suffix]


# --- The 3D frames -----------------------------------------------------------------------------
def side_view(model: mujoco.MjModel, scale: float, aspect: float) -> mujoco.MjvCamera:
    """A free camera looking as the model's side camera does, framed on VIEW_X x VIEW_Z.

    The fixed camera frames the whole pit, its base and sky included, for a square picture; at
    16:9 the rover would be a few pixels. This one keeps its pitch and looks along +y, at the
    middle of the view box, from as far as the box needs at the field of view of free cameras,
    ``model.vis.global_.fovy`` (``SideCamera`` sets VIEW_FOVY on its own copy of the model)."""
    quat = model.cam_quat[model.camera(SIDE_CAMERA).id]
    forward = np.empty(3)
    mujoco.mju_rotVecQuat(forward, np.array([0.0, 0.0, -1.0]), quat)  # a camera looks along its -z
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.azimuth = 90.0
    camera.elevation = math.degrees(math.asin(float(forward[2])))
    half_w, half_h = scale * (VIEW_X[1] - VIEW_X[0]) / 2, scale * (VIEW_Z[1] - VIEW_Z[0]) / 2
    camera.lookat[:] = (scale * (VIEW_X[0] + VIEW_X[1]) / 2, 0.0, scale * (VIEW_Z[0] + VIEW_Z[1]) / 2)
    tan_half = math.tan(math.radians(model.vis.global_.fovy) / 2)
    camera.distance = max(half_h, half_w / aspect) / tan_half
    return camera


class SideCamera:
    """Offscreen frames of the pit model from the side: the rover at a recorded qpos, the chassis
    path so far as a red line, and the goal gate (the scene's ``goal`` site). Our own MjData, so
    the env that made the model is never touched. Close it (or use ``with``) to free the GL context."""

    def __init__(self, model: mujoco.MjModel, scale: float, width: int, height: int):
        limit = (model.vis.global_.offwidth, model.vis.global_.offheight)
        if width > limit[0] or height > limit[1]:
            raise ValueError(f"frames of {width} x {height} exceed the model's offscreen buffer, {limit[0]} x {limit[1]}")
        model = copy.copy(model)  # the env's model keeps its own view settings
        model.vis.global_.fovy = VIEW_FOVY
        model.vis.quality.shadowsize = SHADOW_SIZE
        try:
            with warnings.catch_warnings():  # GLFW warns of the missing display too: the error below says it once
                warnings.simplefilter("ignore")
                self._renderer = mujoco.Renderer(model, height=height, width=width)
        except (mujoco.FatalError, ImportError) as err:  # ImportError: the platform's Python package is missing
            raise SetupError(f"MuJoCo cannot render here ({err}); on a machine without a display set MUJOCO_GL=egl "
                             "(software Mesa is enough) or MUJOCO_GL=osmesa (Debian's libosmesa6)") from None
        self.model, self.size = model, (width, height)
        self._data = mujoco.MjData(model)
        self._camera = side_view(model, scale, width / height)
        self._chassis = model.body("chassis").id
        self._trail_width = max(1.0, TRAIL_WIDTH_FRACTION * height)
        # Sites are hidden but for the goal's group: the rover's imu site (group 4) stays out.
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0
        self._option.sitegroup[model.site_group[model.site("goal").id]] = 1

    def chassis_path(self, qpos: np.ndarray) -> np.ndarray:
        """The chassis' world position (metres) at each recorded qpos: the trail."""
        path = np.empty((len(qpos), 3))
        for i, q in enumerate(qpos):
            self._data.qpos[:] = q
            mujoco.mj_kinematics(self.model, self._data)
            path[i] = self._data.xpos[self._chassis]
        return path

    def render(self, qpos: np.ndarray, trail: np.ndarray) -> np.ndarray:
        """An RGB frame (height x width x 3, uint8) of the rover at ``qpos`` with ``trail`` (points,
        metres) drawn as a line from each point to the next."""
        self._data.qpos[:] = qpos
        mujoco.mj_forward(self.model, self._data)
        self._renderer.update_scene(self._data, camera=self._camera, scene_option=self._option)
        scene = self._renderer.scene
        rgba = np.array(TRAIL_RGBA, dtype=np.float32)
        for a, b in itertools.pairwise(trail):
            if scene.ngeom >= scene.maxgeom:
                break
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, self._trail_width, a, b)
            geom.emission = TRAIL_EMISSION
            scene.ngeom += 1
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> SideCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def jpeg(frame: np.ndarray, quality: int = JPEG_QUALITY) -> bytes:
    """An RGB frame as JPEG bytes (for Rerun's EncodedImage)."""
    buffer = io.BytesIO()
    Image.fromarray(frame).save(buffer, format="JPEG", quality=quality)
    return buffer.getvalue()


def log_camera_frames(rec: rr.RecordingStream, camera: SideCamera, scene: Scene, episodes: Sequence[LoggedEpisode]) -> int:
    """Every state of each episode through ``camera``, trail and goal gate drawn, as JPEG images at
    CAMERA on the rows the scene logs its states on (``Scene.log_episodes``: step0 + i,
    sim time from step0 * dt); one ``send_columns`` per episode. Returns the frames logged.

    No inset or caption: the viewer shows the phase plane and the time beside them itself."""
    logged = 0
    for ep in episodes:
        qpos = ep.arrays["qpos"]
        trail = camera.chassis_path(qpos)
        blobs = [jpeg(camera.render(q, trail[: i + 1])) for i, q in enumerate(qpos)]
        n = len(blobs)
        times = ep.step0 * scene.dt + (ep.arrays["time"] - ep.arrays["time"][0])
        indexes = [rr.TimeColumn(STEP, sequence=ep.step0 + np.arange(n)), rr.TimeColumn(SIM_TIME, duration=times),
                   rr.TimeColumn(EPISODE, sequence=np.full(n, ep.episode))]
        rec.send_columns(CAMERA, indexes=indexes, columns=rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * n))
        logged += n
    return logged


# --- Which states become frames ----------------------------------------------------------------
def frame_schedule(times: np.ndarray, fps: float, hold: float = HOLD_END_SECONDS) -> tuple[list[int], list[int]]:
    """The recorded states to show and how long each frame lasts (ms), in simulated real time.

    A GIF stores delays in hundredths of a second, so the period is ``1 / fps`` rounded to one:
    the frames sample the episode every period (the state nearest each instant) and play at the
    speed it happened, to within a period. Consecutive instants on the same state (``fps`` above
    the decision rate) become one longer frame; the last state, the escape, is always shown, and
    held ``hold`` s.
    """
    check_frames((MIN_SIDE, MIN_SIDE), fps)
    period_cs = max(1, round(100 / fps))
    t = np.asarray(times, dtype=float) - float(times[0])
    instants = np.arange(int(t[-1] * 100 / period_cs + 1e-9) + 1) * (period_cs / 100)
    nearest = np.abs(t[None, :] - instants[:, None]).argmin(axis=1)
    indices: list[int] = []
    durations: list[int] = []
    for i in nearest.tolist():
        if indices and indices[-1] == i:
            durations[-1] += period_cs * 10
        else:
            indices.append(int(i))
            durations.append(period_cs * 10)
    if indices[-1] != len(t) - 1:  # the escape falls between the last instant and the next
        indices.append(len(t) - 1)
        durations.append(0)
    durations[-1] += round(hold * 100) * 10
    return indices, durations


# --- What is drawn on them ---------------------------------------------------------------------
@dataclass(frozen=True)
class Caption:
    """The words of an animation: its title, and how the episode ended (shown on its last frame)."""

    title: str
    outcome: str


def _font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    """Pillow's own font at ``size`` px (its bitmap font where Pillow was built without FreeType)."""
    return ImageFont.load_default(size=size)


class Overlay:
    """Draws the phase-plane inset (the (x, v) path so far in the paper's box, the goal as its
    right edge) and the caption (title, decision, simulated time, throttle) onto frames of one size."""

    def __init__(self, size: tuple[int, int], caption: Caption):
        width, height = size
        self.size, self.caption = size, caption
        self._margin = max(2, round(MARGIN_FRACTION * height))
        self._font = _font(max(8, round(FONT_FRACTION * height)))
        self._small = _font(max(7, round(0.8 * FONT_FRACTION * height)))
        m = self._margin
        self._inset = (m, m, m + round(INSET_FRACTION[0] * width), m + round(INSET_FRACTION[1] * height))
        line = self._font.getbbox("Ag")[3] + m // 2
        self._band = (0, height - 2 * line - m, width, height)
        # The paper's box inside the inset, below its label.
        x0, y0, x1, y1 = self._inset
        label = self._small.getbbox("Ag")[3]
        self._box = (x0 + m, y0 + label + m, x1 - m, y1 - m)

    def _phase_xy(self, x: np.ndarray, v: np.ndarray) -> list[tuple[float, float]]:
        """Pixel positions of (x, v) in the inset's box: x across, v up, clipped to the box."""
        bx0, by0, bx1, by1 = self._box
        px = bx0 + (np.clip(x, X_MIN, X_GOAL) - X_MIN) / (X_GOAL - X_MIN) * (bx1 - bx0)
        py = by1 - (np.clip(v, -V_MAX, V_MAX) + V_MAX) / (2 * V_MAX) * (by1 - by0)
        return list(zip(px.tolist(), py.tolist(), strict=True))

    def draw(self, frame: np.ndarray, arrays: dict[str, np.ndarray], i: int) -> Image.Image:
        """``frame`` with the inset and caption of state ``i`` of the episode ``arrays``."""
        image = Image.fromarray(frame).convert("RGBA")
        layer = Image.new("RGBA", image.size, (0, 0, 0, 0))
        pen = ImageDraw.Draw(layer)
        pen.rectangle(self._inset, fill=PANEL_RGBA)
        pen.rectangle(self._band, fill=PANEL_RGBA)
        image = Image.alpha_composite(image, layer)
        pen = ImageDraw.Draw(image)
        self._draw_phase(pen, arrays["x"][: i + 1], arrays["v"][: i + 1])
        self._draw_caption(pen, arrays, i)
        return image.convert("RGB")

    def _draw_phase(self, pen: ImageDraw.ImageDraw, x: np.ndarray, v: np.ndarray) -> None:
        m = self._margin
        bx0, by0, bx1, by1 = self._box
        pen.text((self._inset[0] + m, self._inset[1] + m // 2), "phase (x, v)", font=self._small, fill=TEXT_RGB)
        pen.rectangle(self._box, outline=AXIS_RGB)
        zero = by1 - (by1 - by0) / 2
        pen.line([(bx0, zero), (bx1, zero)], fill=AXIS_RGB)
        pen.line([(bx1, by0), (bx1, by1)], fill=GOAL_RGB, width=2)  # x = X_GOAL: the goal line
        points = self._phase_xy(np.asarray(x), np.asarray(v))
        if len(points) > 1:
            pen.line(points, fill=TRAIL_COLOR, width=2, joint="curve")
        r = max(2, m // 2 + 1)
        px, py = points[-1]
        pen.ellipse((px - r, py - r, px + r, py + r), fill=TEXT_RGB, outline=TRAIL_COLOR)

    def _draw_caption(self, pen: ImageDraw.ImageDraw, arrays: dict[str, np.ndarray], i: int) -> None:
        m = self._margin
        x0, y0, x1, _ = self._band
        line = (self._band[3] - y0 - m) / 2
        steps = len(arrays["x"]) - 1
        pen.text((x0 + m, y0 + m // 2), self.caption.title, font=self._font, fill=TEXT_RGB)
        seconds = float(arrays["time"][i] - arrays["time"][0])
        status = f"decision {i} of {steps}   t = {seconds:4.2f} s"
        if i == steps:
            status = f"{self.caption.outcome} ({seconds:.2f} s)"
        pen.text((x0 + m, y0 + m // 2 + line), status, font=self._font, fill=TEXT_RGB)
        if i < steps:  # the throttle of the decision under way, in its Rerun colour
            u = float(arrays["action"][i]) - 1.0  # u = action - 1 (core.trajectory), for either kind of action
            action = int(np.rint(u)) + 1  # a continuous throttle in the colour of the nearest action
            words = f"throttle {THROTTLE[action]:+d}: {ACTION_WORDS[action]}" if u == THROTTLE[action] else f"throttle {u:+.2f}"
            right = x1 - m - self._font.getlength(words)
            pen.text((right, y0 + m // 2 + line), words, font=self._font, fill=tuple(int(c) for c in ACTION_COLORS[action]))


# --- Writing -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Film:
    """The frames of an animation, rendered when a writer asks for them: a long episode is never
    held in memory whole as RGB (the GIF writer keeps one byte a pixel, the video writer none)."""

    frame: Callable[[int], Image.Image]
    """The k-th frame, drawn."""
    durations: list[int]
    """Milliseconds each frame is shown."""

    def __len__(self) -> int:
        return len(self.durations)

    def __iter__(self) -> Iterator[Image.Image]:
        return (self.frame(k) for k in range(len(self)))


def shared_palette(film: Film) -> Image.Image:
    """One 255-colour palette for every frame, from PALETTE_SAMPLES frames spread over the film.

    One palette lets the GIF store each frame as its change from the last (the still pit is
    written once); 255 leaves an index free for the GIF's transparent "unchanged" pixels."""
    picks = sorted({round(k) for k in np.linspace(0, len(film) - 1, min(PALETTE_SAMPLES, len(film)))})
    samples = [film.frame(k) for k in picks]
    width, height = samples[0].size
    mosaic = Image.new("RGB", (width, height * len(samples)))
    for k, image in enumerate(samples):
        mosaic.paste(image, (0, k * height))
    return mosaic.quantize(colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)


def write_gif(file, film: Film) -> None:
    """An endlessly looping GIF to an open binary file: one palette, no dithering (it would change
    pixels of the still background from frame to frame), each frame stored as its difference from
    the one before (Pillow's ``optimize``)."""
    palette = shared_palette(film)
    frames = (image.quantize(palette=palette, dither=Image.Dither.NONE) for image in film)
    first = next(frames)
    first.save(file, format="GIF", save_all=True, append_images=frames, duration=film.durations, loop=0, optimize=True)


def write_webp(file, film: Film) -> None:
    """An endlessly looping animated WebP (lossy, Pillow's libwebp) to an open binary file."""
    images = list(film)  # Pillow's WebP writer counts its frames first
    images[0].save(file, format="WEBP", save_all=True, append_images=images[1:], duration=film.durations, loop=0,
                   quality=WEBP_QUALITY)


def write_ffmpeg(path: Path, film: Film) -> None:
    """A video at a constant rate (the shortest frame's), longer frames repeated, encoded by ffmpeg
    from raw RGB on its stdin into the container ``path``'s suffix names."""
    muxer, codec = FFMPEG_CODECS[path.suffix.lower()]
    period = min(film.durations)
    first = film.frame(0)
    width, height = first.size
    crop = f"crop={width - width % 2}:{height - height % 2}:0:0"  # yuv420p needs even sides
    command = ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}",
               "-r", f"{1000 / period:g}", "-i", "-", "-vf", crop, *codec, "-f", muxer, str(path)]
    process = subprocess.Popen(command, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        for k, duration in enumerate(film.durations):
            image = first if k == 0 else film.frame(k)
            process.stdin.write(image.tobytes() * max(1, round(duration / period)))
        process.stdin.close()
    except BrokenPipeError:
        pass  # ffmpeg stopped early: its status and stderr say why, below
    error = process.stderr.read().decode(errors="replace").strip()
    if process.wait() != 0:
        raise OSError(f"ffmpeg could not write {path.name}: {error.splitlines()[-1] if error else f'exit status {process.returncode}'}")


def write_film(path: Path, film: Film) -> None:
    """``film`` to ``path``, in the format its suffix names (``FORMATS``)."""
    suffix = path.suffix.lower()
    if FORMATS[suffix] == "ffmpeg":
        write_ffmpeg(path, film)
        return
    with open(path, "xb") as f:
        (write_gif if suffix == ".gif" else write_webp)(f, film)
        f.flush()
        os.fsync(f.fileno())


def publish(write: Callable[[Path], None], path: Path, force: bool) -> None:
    """Run ``write(tmp)`` on a temporary name beside ``path``, then move it into place: a killed run
    leaves no half file, and without ``force`` a file that appeared meanwhile is not replaced."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
    try:
        write(tmp)
        if force:
            os.replace(tmp, path)
        else:
            os.link(tmp, path)  # FileExistsError rather than over a file another process wrote
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)


@dataclass(frozen=True)
class Animation:
    """What was written: where, how many frames, how long it plays and how big it is."""

    path: Path
    frames: int
    seconds: float
    """Playing time, the final hold included."""
    bytes: int
    size: tuple[int, int]

    def line(self) -> str:
        """The one line the command prints about it."""
        return (f"wrote {self.path} ({self.bytes / 1e6:.2f} MB, {self.frames} frames of {self.size[0]} x {self.size[1]}, "
                f"{self.seconds:.1f} s a loop)")


def animate(
    arrays: dict[str, np.ndarray],
    model: mujoco.MjModel,
    scale: float,
    path: str | os.PathLike,
    caption: Caption,
    *,
    size: tuple[int, int],
    fps: float,
    force: bool = False,
) -> Animation:
    """Film one recorded episode of the rover (``TrajectoryRecorder.arrays``, with qpos) in frames
    of ``size`` at ``fps`` and write it to ``path``: GIF or WebP by Pillow, MP4 or WebM by ffmpeg,
    by its suffix. The file appears whole or not at all; an existing one is replaced only with ``force``."""
    path = Path(path)
    check_output_format(path)
    check_frames(size, fps)
    if "qpos" not in arrays:
        raise ValueError("the episode holds no qpos: only a MuJoCo episode can be filmed")
    if arrays["qpos"].shape[1] != model.nq:
        raise ValueError(f"the episode has qpos of width {arrays['qpos'].shape[1]}, the model has nq = {model.nq}")
    indices, durations = frame_schedule(arrays["time"], fps)
    overlay = Overlay(size, caption)
    with SideCamera(model, scale, *size) as camera:
        trail = camera.chassis_path(arrays["qpos"])

        def frame(k: int) -> Image.Image:
            i = indices[k]
            return overlay.draw(camera.render(arrays["qpos"][i], trail[: i + 1]), arrays, i)

        film = Film(frame, durations)
        publish(lambda tmp: write_film(tmp, film), path, force)
    return Animation(path, len(film), sum(durations) / 1000, path.stat().st_size, size)


def episode_caption(steps: int, escaped: bool, failure: str | None, title: str) -> Caption:
    """The caption of an episode that ended as ``describe_outcome`` puts it."""
    return Caption(title, describe_outcome(steps, escaped, failure))
