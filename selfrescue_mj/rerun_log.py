"""Rerun recordings of episodes: the pit and rover in 3D, the (x, v) phase plane over the Q-table, and time series."""

from __future__ import annotations

import fcntl
import json
import os
import select
import signal
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Sequence

import gymnasium as gym
import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from selfrescue_mj.terrain import (
    PIT_HALF_WIDTH,
    V_MAX,
    X_GOAL,
    X_MIN,
    height,
    pit_columns,
    pit_height,
)
from selfrescue_mj.trajectory import TrajectoryRecorder, reward_terms, save_trajectory
from selfrescue_mj.training import EpisodeResult, TrainConfig, make_env
from selfrescue_mj.wrappers import GridObservation

APPLICATION_ID = "selfrescue_mj"

# --- Timelines ---------------------------------------------------------------------------------
STEP = "step"
"""Decision index, counted over the whole recording: each episode's states occupy steps
[start, start + T] and the next episode starts one step later, so episodes never share a step and
every view shows one moment of one episode."""
SIM_TIME = "sim_time"
"""Simulated seconds on the same clock as STEP (step times the env's decision period)."""
EPISODE = "episode"
"""The episode (trial) index."""

# --- Entity paths ------------------------------------------------------------------------------
WORLD = "world"
TERRAIN = "world/terrain"
GOAL = "world/goal"
SCENERY = "world/scenery"
"""The model's other world geoms (the wall), one child per geom."""
ROVER = "world/rover"
"""One child per MuJoCo body, holding its per-step transform; its geoms are static grandchildren."""
CAR = "world/car"
"""The paper env's car: a marker on the terrain curve (it has no 3D body)."""
TRAIL = "world/trail"
"""The chassis (or car) path of the current episode."""
PHASE = "phase"
PHASE_POLICY = "phase/policy"
"""Image of the Q-table's greedy action per grid cell."""
PHASE_VALUE = "phase/value"
"""Image of the Q-table's value, max_a Q, per grid cell."""
PHASE_PATH = "phase/path"
"""The episode's (x, v) path, drawn over both images."""
PHASE_STATE = "phase/state"
"""The current (x, v)."""
PHASE_FRAME = "phase/frame"
"""The paper's box and its axis ends, labelled."""
PHASE_SHARED = (PHASE_PATH, PHASE_STATE, PHASE_FRAME)
"""What both phase views show over their image."""
SERIES = "series"
SERIES_X = "series/x"
SERIES_V = "series/v"
SERIES_ACTION = "series/action"
SERIES_REWARD = "series/reward"
"""``series/reward/total`` and one ``series/reward/<term>`` per reward term."""
EPISODES = "episodes"
EPISODE_STEPS = "episodes/steps"
EPISODE_ESCAPED = "episodes/escaped"
EPISODE_RETURN = "episodes/return"
EPISODE_EPSILON = "episodes/epsilon"
OUTCOMES = "log/outcomes"
"""One text line per episode."""

# --- Looks -------------------------------------------------------------------------------------
PHASE_V_SCALE = (X_GOAL - X_MIN) / (2 * V_MAX)
"""Display units per unit of v in the phase plane: makes the paper's box square. Rerun's 2D views
keep the aspect ratio, and the box is 12 times wider than tall in paper units."""
ACTION_COLORS = np.array([[60, 120, 230], [150, 150, 150], [235, 140, 40]], dtype=np.uint8)
"""Greedy action colours, by action index: push left, coast, push right."""
_VALUE_COLORMAP = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float)
"""Viridis at five stops, interpolated linearly: enough for a value map without matplotlib."""
TERRAIN_COLOR = (150, 130, 105)
GOAL_COLOR = (30, 200, 60, 255)
"""Drawn as a wireframe: a filled box would hide the rover that reaches it."""
TRAIL_COLOR = (240, 60, 60)
PATH_COLOR = (255, 255, 255)
CAR_RADIUS = 0.03
"""Marker radius of the paper env's car, in paper units."""
GOAL_HALF_SIZE = (0.005, PIT_HALF_WIDTH, 0.1)
"""The goal marker's half sizes in paper units: the scene's goal site at S = 4 is 0.02 x 1 x 0.4 m."""


def value_colors(values: np.ndarray) -> np.ndarray:
    """RGB (uint8) for each value, from the lowest to the highest on the viridis stops."""
    values = np.asarray(values, dtype=float)
    low, high = float(values.min()), float(values.max())
    t = np.zeros_like(values) if high == low else (values - low) / (high - low)
    stops = np.linspace(0.0, 1.0, len(_VALUE_COLORMAP))
    rgb = np.stack([np.interp(t, stops, _VALUE_COLORMAP[:, c]) for c in range(3)], axis=-1)
    return rgb.round().astype(np.uint8)


def phase_point(x, v) -> np.ndarray:
    """Phase-plane display coordinates of (x, v): x across, v up (Rerun's 2D y axis points down)."""
    return np.stack([np.asarray(x, dtype=float), -PHASE_V_SCALE * np.asarray(v, dtype=float)], axis=-1)


EYE = (-0.3, -1.55, 0.5)
"""Default camera of the 3D view, in paper units (times the scale): in front of the pit, a little above."""
EYE_TARGET = (-0.25, 0.0, -0.05)
"""Where it looks: the middle of the pit, between the wall and the goal."""


def blueprint(scale: float = 1.0) -> rrb.Blueprint:
    """The default layout: the 3D pit beside the two phase planes, time series and outcomes below."""
    eye = rrb.EyeControls3D(position=[scale * c for c in EYE], look_target=[scale * c for c in EYE_TARGET], eye_up=[0.0, 0.0, 1.0])
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(origin=WORLD, name="pit", eye_controls=eye),
                rrb.Vertical(
                    rrb.Spatial2DView(origin=PHASE, contents=[PHASE_POLICY, *PHASE_SHARED], name="phase (x, v): greedy action (blue left, grey coast, orange right)"),
                    rrb.Spatial2DView(origin=PHASE, contents=[PHASE_VALUE, *PHASE_SHARED], name="phase (x, v): value max_a Q"),
                ),
                column_shares=[3, 2],
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin=SERIES_X, name="x"),
                rrb.TimeSeriesView(origin=SERIES_V, name="v"),
                rrb.TimeSeriesView(origin=SERIES, contents=[SERIES_ACTION, f"{SERIES_REWARD}/**"], name="action u and reward"),
                rrb.Tabs(
                    rrb.TimeSeriesView(origin=EPISODE_STEPS, name="steps per episode"),
                    rrb.TimeSeriesView(origin=EPISODE_RETURN, name="return per episode"),
                    rrb.TimeSeriesView(origin=EPISODES, contents=[EPISODE_ESCAPED, EPISODE_EPSILON], name="escaped, epsilon"),
                    rrb.TextLogView(origin=OUTCOMES, name="outcomes"),
                ),
            ),
            row_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=STEP),
        collapse_panels=True,
    )


def new_recording(path: str | os.PathLike, *extra_sinks, scale: float = 1.0, recording_id: str | None = None) -> rr.RecordingStream:
    """A recording stream writing to ``path`` (and to ``extra_sinks``, e.g. a served viewer), with the
    default blueprint for a world of ``scale`` attached. Nothing global: the stream is passed to
    whatever logs."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    if extra_sinks:
        rec.set_sinks(rr.FileSink(str(path)), *extra_sinks, default_blueprint=blueprint(scale))
    else:
        rec.save(path, default_blueprint=blueprint(scale))
    return rec


# --- The scene ---------------------------------------------------------------------------------
def _geom_archetype(geom_type: int, size: np.ndarray, rgba: np.ndarray):
    """A MuJoCo primitive as a Rerun archetype centred on the geom's frame, or None if not drawn."""
    color = [rgba]
    if geom_type == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=color, fill_mode="solid")
    if geom_type == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=color, fill_mode="solid")
    if geom_type == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=color, fill_mode="solid")
    if geom_type == mujoco.mjtGeom.mjGEOM_CYLINDER:  # MuJoCo's size[1] is the half-length
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=color, fill_mode="solid")
    if geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE:  # Rerun's capsule starts at the origin and runs along +z
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]], colors=color, fill_mode="solid")
    return None  # planes, heightfields (the terrain is drawn from the profile) and meshes


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's w-first quaternions as Rerun's w-last ones."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def _drawn_geoms(model: mujoco.MjModel) -> list[int]:
    """The geoms to draw: visual ones where the model splits visual (group < 3) from collision
    (group 3, Menagerie's convention), else all."""
    geoms = list(range(model.ngeom))
    visual = [g for g in geoms if model.geom_group[g] < 3]
    return visual if visual else geoms


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, index: int, fallback: str) -> str:
    return mujoco.mj_id2name(model, kind, index) or f"{fallback}_{index}"


@dataclass
class Scene:
    """What a recording draws of one env: its kind, scale, grid and (for MuJoCo) model."""

    scale: float
    """Metres per paper unit of the world view; 1 for the paper env, drawn in paper units."""
    dt: float
    """Seconds per decision."""
    centres: tuple[np.ndarray, np.ndarray]
    """Grid cell centres along x and along v (``GridObservation.centres()``)."""
    model: mujoco.MjModel | None = None
    data: mujoco.MjData | None = field(default=None, repr=False)
    """Our own MjData: forward kinematics of a recorded qpos never touches the env's."""

    @classmethod
    def from_env(cls, env: gym.Env) -> "Scene":
        """The scene of a ``training.make_env`` env (a GridObservation over PaperState)."""
        grid = env
        while not isinstance(grid, GridObservation):
            if not isinstance(grid, gym.Wrapper):
                raise TypeError(f"{env!r} has no GridObservation wrapper: its phase plane is unknown")
            grid = grid.env
        base = env.unwrapped
        model = getattr(base, "model", None)
        scale = float(getattr(base, "scale", 1.0)) if model is not None else 1.0
        return cls(
            scale=scale,
            dt=float(base.dt),
            centres=tuple(np.asarray(c, dtype=float) for c in grid.centres()),
            model=model,
            data=mujoco.MjData(model) if model is not None else None,
        )

    @property
    def is_mujoco(self) -> bool:
        return self.model is not None

    @property
    def body_names(self) -> list[str]:
        """Entity names of the moving bodies (every body but the world), by body id from 1."""
        return [_name(self.model, mujoco.mjtObj.mjOBJ_BODY, b, "body") for b in range(1, self.model.nbody)] if self.is_mujoco else []

    # --- static -----------------------------------------------------------------------------
    def log_static(self, rec: rr.RecordingStream) -> None:
        """The terrain, the goal, the rover's geoms in their body frames and the phase frames, once."""
        s = self.scale
        if self.is_mujoco:
            rec.log(TERRAIN, terrain_mesh(s), static=True)
        else:  # the paper's valley as a curve, in paper units, up to the goal
            xs = np.linspace(X_MIN, X_GOAL, 200)
            rec.log(TERRAIN, rr.LineStrips3D([np.c_[xs, np.zeros_like(xs), height(xs)]], colors=[TERRAIN_COLOR], radii=0.005), static=True)
        hx, hy, hz = GOAL_HALF_SIZE
        goal_z = float(pit_height(X_GOAL)) + hz
        rec.log(GOAL, rr.Boxes3D(centers=[[s * X_GOAL, 0.0, s * goal_z]], half_sizes=[[s * hx, s * hy, s * hz]], colors=[GOAL_COLOR], fill_mode="majorwireframe", labels=["goal"]), static=True)
        if self.is_mujoco:
            self._log_geoms(rec)
        (x0, y0), (x1, y1) = phase_point(X_MIN, V_MAX), phase_point(X_GOAL, -V_MAX)
        rec.log(PHASE_FRAME, rr.LineStrips2D([[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]], colors=[(200, 200, 200)], radii=0.004), static=True)
        # Axis ends as labelled points: 2D views draw no axes of their own.
        labels = [f"x={X_MIN}", f"x={X_GOAL} (goal)", f"v=+{V_MAX}", f"v=-{V_MAX}"]
        where = phase_point([X_MIN, X_GOAL, X_MIN, X_MIN], [0.0, 0.0, V_MAX, -V_MAX])
        rec.log(f"{PHASE_FRAME}/axes", rr.Points2D(where, labels=labels, radii=0.005, colors=[(200, 200, 200)], show_labels=True), static=True)
        # Image pixel (column ix, row r) covers the grid cell (ix, nv - 1 - r): placed once, here.
        cx, cv = self.centres
        dx, dv = self.cell_size
        left, top = phase_point(cx[0] - dx / 2, cv[-1] + dv / 2)
        for image in (PHASE_POLICY, PHASE_VALUE):
            rec.log(image, rr.Transform3D(translation=[left, top, 0.0], scale=[dx, dv * PHASE_V_SCALE, 1.0]), static=True)
        # Looks that never change, once: the per-step rows then carry positions alone.
        rec.log(PHASE_STATE, rr.Points2D.from_fields(radii=0.012, colors=[TRAIL_COLOR]), static=True)
        rec.log(PHASE_PATH, rr.LineStrips2D.from_fields(radii=0.004, colors=[PATH_COLOR]), static=True)
        rec.log(TRAIL, rr.LineStrips3D.from_fields(radii=0.01 * s, colors=[TRAIL_COLOR]), static=True)
        if not self.is_mujoco:
            rec.log(CAR, rr.Points3D.from_fields(radii=CAR_RADIUS, colors=[TRAIL_COLOR]), static=True)
        for path, name in ((SERIES_X, "x"), (SERIES_V, "v"), (SERIES_ACTION, "u")):
            rec.log(path, rr.SeriesLines(names=name), static=True)
        for path, name in ((EPISODE_STEPS, "steps"), (EPISODE_ESCAPED, "escaped"), (EPISODE_RETURN, "return"), (EPISODE_EPSILON, "epsilon")):
            rec.log(path, rr.SeriesPoints(names=name), static=True)

    def _log_geoms(self, rec: rr.RecordingStream) -> None:
        model = self.model
        for g in _drawn_geoms(model):
            body = int(model.geom_bodyid[g])
            rgba = model.mat_rgba[model.geom_matid[g]] if model.geom_matid[g] >= 0 else model.geom_rgba[g]
            shape = _geom_archetype(int(model.geom_type[g]), model.geom_size[g], (np.asarray(rgba) * 255).round().astype(np.uint8))
            if shape is None:
                continue
            geom = _name(model, mujoco.mjtObj.mjOBJ_GEOM, g, "geom")
            parent = SCENERY if body == 0 else f"{ROVER}/{self.body_names[body - 1]}"
            # The geom's pose in its body's frame; the body's own transform is logged per step.
            rec.log(f"{parent}/{geom}", rr.Transform3D(translation=model.geom_pos[g], quaternion=_xyzw(model.geom_quat[g])), shape, static=True)

    # --- per episode ------------------------------------------------------------------------
    def body_poses(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (T, nbody-1, 3) and xyzw quaternions (T, nbody-1, 4) of the bodies at each qpos."""
        model, data = self.model, self.data
        positions = np.empty((len(qpos), model.nbody - 1, 3))
        quats = np.empty((len(qpos), model.nbody - 1, 4))
        for i, q in enumerate(qpos):
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            positions[i] = data.xpos[1:]
            quats[i] = data.xquat[1:]
        return positions, _xyzw(quats)

    @property
    def cell_size(self) -> tuple[float, float]:
        """(dx, dv) of a grid cell."""
        return tuple(float(c[1] - c[0]) for c in self.centres)

    def log_table(self, rec: rr.RecordingStream, q: np.ndarray, step: int, time: float, episode: int) -> None:
        """The Q-table's greedy action and value per cell as images on the phase plane."""
        policy, value = table_images(q, *(len(c) for c in self.centres))
        self._set_time(rec, step, time, episode)
        rec.log(PHASE_POLICY, rr.Image(policy, draw_order=-10.0))
        rec.log(PHASE_VALUE, rr.Image(value, draw_order=-10.0))

    def _set_time(self, rec: rr.RecordingStream, step: int, time: float, episode: int) -> None:
        rec.set_time(STEP, sequence=int(step))
        rec.set_time(SIM_TIME, duration=float(time))
        rec.set_time(EPISODE, sequence=int(episode))

    def log_episodes(self, rec: rr.RecordingStream, episodes: Sequence[LoggedEpisode]) -> None:
        """Episodes in bulk, one ``send_columns`` per entity for all of them (the Python side of
        Rerun costs per call, not per row): each episode's states at steps step0..step0+T, its
        decisions and rewards at step0..step0+T-1, its table and paths once at step0."""
        if not episodes:
            return
        states, decisions, starts = [], [], []
        terms: dict[str, list[tuple[int, np.ndarray]]] = {}
        for i, ep in enumerate(episodes):
            n = len(ep.arrays["x"])
            time0 = ep.step0 * self.dt
            states.append((ep.step0 + np.arange(n), time0 + (ep.arrays["time"] - ep.arrays["time"][0]), np.full(n, ep.episode)))
            decisions.append(tuple(column[:-1] for column in states[-1]))
            starts.append((ep.step0, time0, ep.episode))
            if ep.q is not None:
                self.log_table(rec, ep.q, ep.step0, time0, ep.episode)
            episode_terms = reward_terms(ep.arrays)
            if len(episode_terms) != 1:  # a single term is the total: sent once
                episode_terms["total"] = ep.arrays["reward"]
            for term, values in episode_terms.items():
                terms.setdefault(term, []).append((i, values))
        state_index = _time_columns(*(np.concatenate(c) for c in zip(*states)))
        decision_index = _time_columns(*(np.concatenate(c) for c in zip(*decisions)))
        start_index = _time_columns(*(np.array(c) for c in zip(*starts)))
        x = np.concatenate([ep.arrays["x"] for ep in episodes])
        v = np.concatenate([ep.arrays["v"] for ep in episodes])
        rec.send_columns(SERIES_X, indexes=state_index, columns=rr.Scalars.columns(scalars=x))
        rec.send_columns(SERIES_V, indexes=state_index, columns=rr.Scalars.columns(scalars=v))
        rec.send_columns(SERIES_ACTION, indexes=decision_index, columns=rr.Scalars.columns(scalars=np.concatenate([ep.arrays["action"] for ep in episodes]) - 1))
        for term, pieces in terms.items():
            index = _time_columns(*(np.concatenate([decisions[i][c] for i, _ in pieces]) for c in range(3)))
            rec.send_columns(f"{SERIES_REWARD}/{term}", indexes=index, columns=rr.Scalars.columns(scalars=np.concatenate([values for _, values in pieces])))
        plane = phase_point(x, v)
        rec.send_columns(PHASE_STATE, indexes=state_index, columns=rr.Points2D.columns(positions=plane))
        if self.is_mujoco:
            positions, quats = self.body_poses(np.concatenate([ep.arrays["qpos"] for ep in episodes]))
            for b, name in enumerate(self.body_names):
                rec.send_columns(f"{ROVER}/{name}", indexes=state_index, columns=rr.Transform3D.columns(translation=positions[:, b], quaternion=quats[:, b]))
            trail = positions[:, 0]  # body 1, the root: the chassis
        else:
            trail = np.c_[x, np.zeros(len(x)), height(x)] * self.scale
            rec.send_columns(CAR, indexes=state_index, columns=rr.Points3D.columns(positions=trail))
        # Whole paths at each episode's first step: latest-at shows them for all of its steps.
        ends = np.cumsum([len(ep.arrays["x"]) for ep in episodes])[:-1]
        rec.send_columns(TRAIL, indexes=start_index, columns=rr.LineStrips3D.columns(strips=np.split(trail, ends)))
        rec.send_columns(PHASE_PATH, indexes=start_index, columns=rr.LineStrips2D.columns(strips=np.split(plane, ends)))


class LoggedEpisode(NamedTuple):
    """One episode to log: its arrays (``TrajectoryRecorder.arrays``), index, first step, and the
    Q-table to draw under its phase path (None: none)."""

    arrays: dict[str, np.ndarray]
    episode: int
    step0: int
    q: np.ndarray | None = None


def _time_columns(steps: np.ndarray, times: np.ndarray, episodes: np.ndarray) -> list[rr.TimeColumn]:
    """The three timelines of a batch of rows."""
    return [rr.TimeColumn(STEP, sequence=steps), rr.TimeColumn(SIM_TIME, duration=times), rr.TimeColumn(EPISODE, sequence=episodes)]


def table_images(q: np.ndarray, nx: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """RGB images (nv rows, nx columns) of a Q-table's greedy action and of its value max_a Q.

    Cells are numbered ``ix * nv + iv`` (``GridObservation``); image rows run top-down, so row r
    holds iv = nv - 1 - r and the highest v comes first. Ties go to the lowest action index.
    """
    if q.shape[0] != nx * nv:
        raise ValueError(f"a Q-table of {q.shape[0]} rows does not fit the {nx} x {nv} grid")
    grid = q.reshape(nx, nv, -1).transpose(1, 0, 2)[::-1]
    policy = ACTION_COLORS[np.argmax(grid, axis=-1)]
    return np.ascontiguousarray(policy), np.ascontiguousarray(value_colors(grid.max(axis=-1)))


def terrain_mesh(scale: float) -> rr.Mesh3D:
    """The pit's surface from ``terrain.pit_height``, extruded across the track, in metres."""
    xs = pit_columns()
    zs = pit_height(xs)
    slope = np.gradient(zs, xs)
    y = PIT_HALF_WIDTH * scale
    n = len(xs)
    vertices = np.concatenate([np.c_[xs * scale, np.full(n, -y), zs * scale], np.c_[xs * scale, np.full(n, y), zs * scale]])
    normals = np.c_[-slope, np.zeros(n), np.ones(n)] / np.sqrt(1 + slope**2)[:, None]
    i = np.arange(n - 1)
    triangles = np.concatenate([np.c_[i, i + 1, n + i], np.c_[i + 1, n + i + 1, n + i]])
    return rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles, vertex_normals=np.concatenate([normals, normals]), albedo_factor=TERRAIN_COLOR)


# --- Episode outcomes --------------------------------------------------------------------------
@dataclass
class Outcomes:
    """Per-episode rows (steps, escaped, return, epsilon, a text line), buffered and sent in bulk:
    one send per column instead of five log calls per episode."""

    rows: list[tuple] = field(default_factory=list)

    def add(self, episode: int, end_step: int, end_time: float, steps: int, escaped: bool, ret: float, epsilon: float, failure: str | None = None) -> None:
        self.rows.append((episode, end_step, end_time, steps, escaped, ret, epsilon, failure))

    def send(self, rec: rr.RecordingStream) -> None:
        if not self.rows:
            return
        episode, end_step, end_time, steps, escaped, ret, epsilon, failure = (np.array(c) for c in zip(*self.rows))
        index = _time_columns(end_step, end_time.astype(float), episode)
        for path, values in ((EPISODE_STEPS, steps), (EPISODE_ESCAPED, escaped), (EPISODE_RETURN, ret), (EPISODE_EPSILON, epsilon)):
            rec.send_columns(path, indexes=index, columns=rr.Scalars.columns(scalars=values.astype(float)))
        text = [outcome_line(*row[:1], *row[3:]) for row in self.rows]
        level = ["INFO" if e else "WARN" for e in escaped]
        rec.send_columns(OUTCOMES, indexes=index, columns=rr.TextLog.columns(text=text, level=level))
        self.rows = []


def outcome_line(episode: int, steps: int, escaped: bool, ret: float, epsilon: float, failure: str | None = None) -> str:
    """The text logged for one episode's outcome."""
    what = f"escaped in {steps} steps" if escaped else (f"failed ({failure}) after {steps} steps" if failure else f"did not escape in {steps} steps")
    return f"episode {episode}: {what}, return {ret:g}, epsilon {epsilon:g}"


# --- Training ----------------------------------------------------------------------------------
EPISODES_DIR = "episodes"
"""Folder, beside the .rrd by default, of the logged episodes as .npz: the data each .rrd is made from."""


FLUSH_PERIOD = 1.0
"""Seconds between flushes of the .rrd (and the writes of the .npz that wait for them)."""


def episode_file(directory: str | os.PathLike, episode: int) -> Path:
    return Path(directory) / f"episode_{episode:06d}.npz"


class EpisodeWriter:
    """The writing half of a TrainingLogger: the scene, the stream, the per-episode rows and the .npz."""

    def __init__(self, path: Path, config: TrainConfig, episodes_dir: Path, extra_sinks=()):
        env = make_env(config.env_id, config.reward, config.bins, config.max_steps, **config.env_kwargs)
        try:
            self.scene = Scene.from_env(env)
        finally:
            env.close()
        self.episodes_dir = episodes_dir
        self.rec = new_recording(path, *extra_sinks, scale=self.scene.scale)
        self.scene.log_static(self.rec)
        self.rec.flush()
        self.outcome_rows = Outcomes()
        self._pending: list[tuple[LoggedEpisode, dict[str, Any]]] = []
        self._last_flush = time.monotonic()

    def outcomes(self, rows: list[tuple]) -> None:
        """Episodes' (episode, end step, steps, escaped, return, epsilon, failure)."""
        for episode, end_step, steps, escaped, ret, epsilon, failure in rows:
            self.outcome_rows.add(episode, end_step, end_step * self.scene.dt, steps, escaped, ret, epsilon, failure)

    def episode(self, episode: int, step0: int, arrays: dict[str, np.ndarray], q: np.ndarray, metadata: dict[str, Any]) -> None:
        self._pending.append((LoggedEpisode(arrays, episode, step0, q), metadata))
        # Logging costs per call more than per row: the episodes of a FLUSH_PERIOD go in together.
        if self.flush_due_in() == 0.0:
            self.flush()

    def flush_due_in(self) -> float | None:
        """Seconds until the episodes waiting here are due in the files (0: now), None if none wait."""
        if not self._pending:
            return None
        return max(0.0, FLUSH_PERIOD - (time.monotonic() - self._last_flush))

    def flush(self) -> None:
        """Log the waiting episodes and outcomes, flush the .rrd, then save their .npz."""
        self.scene.log_episodes(self.rec, [ep for ep, _ in self._pending])
        self.outcome_rows.send(self.rec)
        # On disk before their .npz: a saved episode is always in the .rrd, whenever the writer dies.
        self.rec.flush()
        for ep, metadata in self._pending:
            save_trajectory(episode_file(self.episodes_dir, ep.episode), {**ep.arrays, "q": ep.q}, metadata)
        self._pending = []
        self._last_flush = time.monotonic()

    def close(self) -> None:
        self.flush()
        self.rec.disconnect()  # writes the footer: the file is complete from here on


_LENGTH = struct.Struct("<Q")
_ARRAY_KINDS = "biuf"
"""The dtype kinds an episode message carries: booleans and numbers, so no bytes are ever
interpreted as objects."""


def encode_message(kind: str, header: dict[str, Any], arrays: dict[str, np.ndarray] | None = None) -> bytes:
    """One message to the writer process: a length-prefixed JSON header naming each array's dtype
    and shape, then the arrays' raw bytes, length-prefixed. Plain data both ways: nothing is
    pickled, and nothing is compressed (an .npz costs the sender more than the pipe does)."""
    arrays = {} if arrays is None else {key: np.ascontiguousarray(value) for key, value in arrays.items()}
    layout = [[key, value.dtype.str, list(value.shape)] for key, value in arrays.items()]
    head = json.dumps({"kind": kind, **header, "arrays": layout}).encode()
    blob = b"".join(value.tobytes() for value in arrays.values())
    return _LENGTH.pack(len(head)) + head + _LENGTH.pack(len(blob)) + blob


class Outbox:
    """The training side of the pipe to the writer process, which never blocks training.

    Whatever the pipe does not take at once (the writer is still starting, or busy) waits here and
    goes with the next ``send``; ``close`` waits for all of it. No thread: a second Python thread
    in the training process takes the GIL whenever a numpy call lets it go, and costs training
    far more than the writes themselves.
    """

    PIPE_SIZE = 1 << 20
    """Bytes the pipe itself holds, asked for with F_SETPIPE_SZ (Linux's default is 64 KiB)."""

    def __init__(self, pipe):
        self._pipe = pipe
        self._fd = pipe.fileno()
        self._buffer = bytearray()
        self._broken = False
        try:
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, self.PIPE_SIZE)
        except (AttributeError, OSError):
            pass  # not Linux, or over the system's limit: the default pipe still works
        os.set_blocking(self._fd, False)

    @property
    def pending(self) -> int:
        """Bytes sent but not yet in the pipe."""
        return len(self._buffer)

    def send(self, message: bytes) -> None:
        if not self._broken:
            self._buffer += message
            self._write()

    def _write(self) -> None:
        while self._buffer:
            try:
                written = os.write(self._fd, self._buffer)
            except BlockingIOError:
                return
            except OSError:  # the writer died; it said why on stderr
                self._broken = True
                self._buffer.clear()
                return
            del self._buffer[:written]

    def close(self) -> None:
        """Send what waits (blocking now), then close the pipe: end of file tells the writer to finish."""
        os.set_blocking(self._fd, True)
        self._write()
        try:
            self._pipe.close()
        except OSError:
            pass


def _read_exactly(stream, n: int) -> bytes:
    """``n`` bytes from ``stream``, buffered or not (an unbuffered pipe returns what is there)."""
    chunks, remaining = [], n
    while remaining:
        data = stream.read(remaining)
        if not data:
            raise EOFError
        chunks.append(data)
        remaining -= len(data)
    return b"".join(chunks)


def read_message(stream) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The next message of ``encode_message``; EOFError when the pipe closed (even mid-message)."""
    (n,) = _LENGTH.unpack(_read_exactly(stream, _LENGTH.size))
    header = json.loads(_read_exactly(stream, n))
    (n,) = _LENGTH.unpack(_read_exactly(stream, _LENGTH.size))
    blob = memoryview(_read_exactly(stream, n))
    arrays, offset = {}, 0
    for key, dtype, shape in header.pop("arrays"):
        dtype = np.dtype(dtype)
        if dtype.kind not in _ARRAY_KINDS:
            raise ValueError(f"array {key!r} has dtype {dtype}, not a number")
        size = dtype.itemsize * int(np.prod(shape, dtype=np.int64))
        arrays[key] = np.frombuffer(blob[offset : offset + size], dtype=dtype).reshape(shape)
        offset += size
    if offset != n:
        raise ValueError(f"message of {n} bytes holds {offset} bytes of arrays")
    return header, arrays


WRITER_NICENESS = 10
"""How much lower than training the writer process is scheduled (``os.nice``)."""


def _writer_main(argv: list[str]) -> None:
    """The writer process (``python -m selfrescue_mj.rerun_log PATH EPISODES_DIR``): logs the
    messages training writes to its stdin until the pipe closes, then closes the file.

    Training holding the pipe's only write end, end of file means it stopped, normally or killed:
    either way what it sent is written and the file gets its footer.
    """
    # Ctrl-C reaches the whole process group; training decides when logging stops.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Training comes first: on two cores this process and Rerun's threads otherwise take turns
    # with it, and a late .rrd costs nothing while a slower training run costs the user.
    os.nice(WRITER_NICENESS)
    path, episodes_dir = argv
    # Unbuffered, so that select sees every byte not yet read: no buffer hides a waiting message.
    stdin = open(sys.stdin.fileno(), "rb", buffering=0, closefd=False)
    header, _ = read_message(stdin)
    writer = EpisodeWriter(Path(path), TrainConfig.from_json(header["config"]), Path(episodes_dir))
    try:
        while True:
            # Waiting episodes go in when due even if training sends nothing more for a while
            # (a first escape shortly after a logged episode, then long rover trials).
            due = writer.flush_due_in()
            if due is not None and not select.select([stdin], [], [], due)[0]:
                writer.flush()
                continue
            try:
                header, arrays = read_message(stdin)
            except EOFError:
                break
            if header["kind"] == "outcomes":
                writer.outcomes([tuple(row) for row in header["rows"]])
            else:
                q = arrays.pop(_Q_KEY)
                writer.episode(header["episode"], header["step0"], arrays, q, header["metadata"])
    finally:
        writer.close()


_Q_KEY = "__q_table__"
"""Where an episode message carries the Q-table among the episode's arrays."""


class TrainingLogger:
    """A ``training.EpisodeObserver`` logging chosen training episodes to a Rerun .rrd file.

    Logs episode 0, every ``every``-th, the first escape and the last (``config.episodes - 1``),
    each sent in bulk after it ends; each logged episode is also saved as .npz in
    ``episodes_dir`` (default: ``episodes/`` beside ``path``). Every episode's outcome goes in too.

    With ``background`` (the default) a separate process does the logging, so training only pays
    for handing over the arrays (an ``Outbox``, which never blocks): Rerun's Python layer costs
    a few ms per call, as much as a short episode of the paper's car. That process logs and
    flushes what it was sent at most once a ``FLUSH_PERIOD`` and, if training is killed, still
    writes what it was sent and closes the file with its footer. ``close`` waits for it.
    """

    def __init__(self, path: str | os.PathLike, config: TrainConfig, every: int = 10, *, episodes_dir: str | os.PathLike | None = None, background: bool = True):
        if every < 1:
            raise ValueError(f"every must be at least 1, got {every}")
        self.path = Path(path)
        self.config = config
        self.every = every
        self.episodes_dir = Path(episodes_dir) if episodes_dir is not None else self.path.parent / EPISODES_DIR
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.episodes_dir.mkdir(parents=True, exist_ok=True)
        self.escaped_once = False
        self.next_step = 0
        self.logged: list[int] = []
        self._closed = False
        self._outcomes: list[tuple] = []
        self._writer: EpisodeWriter | None = None
        self._process = None
        if background:
            # A fresh interpreter, not multiprocessing: no fork of Rerun's threads, and no
            # re-import of the caller's __main__ (which spawn would do).
            self._process = subprocess.Popen([sys.executable, "-m", __name__, str(self.path), str(self.episodes_dir)], stdin=subprocess.PIPE)
            self._outbox = Outbox(self._process.stdin)
            self._outbox.send(encode_message("config", {"config": config.to_json()}))
        else:
            self._writer = EpisodeWriter(self.path, config, self.episodes_dir)

    @property
    def writer_pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    def _send_outcomes(self) -> None:
        if not self._outcomes:
            return
        if self._writer is not None:
            self._writer.outcomes(self._outcomes)
        else:
            self._outbox.send(encode_message("outcomes", {"rows": self._outcomes}))
        self._outcomes = []

    def _send_episode(self, episode: int, step0: int, arrays: dict[str, np.ndarray], q: np.ndarray, metadata: dict[str, Any]) -> None:
        if self._writer is not None:
            self._writer.episode(episode, step0, arrays, q, metadata)
        else:
            self._outbox.send(encode_message("episode", {"episode": episode, "step0": step0, "metadata": metadata}, {**arrays, _Q_KEY: q}))

    def scheduled(self, episode: int) -> bool:
        """Logged whatever happens: the first, every k-th and the last episode."""
        return episode % self.every == 0 or episode == self.config.episodes - 1

    def wants_trajectory(self, episode: int) -> bool:
        # Until the first escape any episode may turn out to be it, and that is known only after.
        return not self.escaped_once or self.scheduled(episode)

    def on_episode(self, episode: int, result: EpisodeResult, trajectory: TrajectoryRecorder | None, learner) -> None:
        step0 = self.next_step
        self.next_step += result.steps + 1
        first_escape = result.escaped and not self.escaped_once
        self.escaped_once |= result.escaped
        # Outcomes wait for the next logged episode: one message per logged episode, not per episode.
        self._outcomes.append((episode, step0 + result.steps, result.steps, result.escaped, result.ret, self.config.epsilon, result.failure))
        if trajectory is None or not (self.scheduled(episode) or first_escape):
            return
        self._send_outcomes()
        metadata = {
            "episode": episode,
            "step0": step0,
            "steps": result.steps,
            "escaped": result.escaped,
            "return": result.ret,
            "epsilon": self.config.epsilon,
            "first_escape": first_escape,
            "config": self.config.to_json(),
            "q_note": "q is the table when the episode ended",
        }
        self._send_episode(episode, step0, trajectory.arrays(), learner.q.copy(), metadata)
        self.logged.append(episode)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._send_outcomes()
        if self._writer is not None:
            self._writer.close()
            return
        self._outbox.close()
        self._process.wait()


if __name__ == "__main__":
    _writer_main(sys.argv[1:])
