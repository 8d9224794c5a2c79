"""What a recording draws: the pit and rover (or the paper's curve and car) in 3D, the (x, v) phase plane over the Q-table, time series and outcomes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import gymnasium as gym
import mujoco
import numpy as np
import rerun as rr

from selfrescue_mj.core.grid import PaperGrid
from selfrescue_mj.core.terrain import PIT_HALF_WIDTH, V_MAX, X_GOAL, X_MIN, along, goal_gate, height, pit_columns, pit_height, pit_slope
from selfrescue_mj.core.trajectory import reward_terms
from selfrescue_mj.learners.rollout import describe_outcome
from selfrescue_mj.viz.rerun_log.names import (
    CAR,
    EPISODE,
    EPISODE_EPSILON,
    EPISODE_ESCAPED,
    EPISODE_RETURN,
    EPISODE_STEPS,
    GOAL,
    OUTCOMES,
    PHASE_FRAME,
    PHASE_PATH,
    PHASE_POLICY,
    PHASE_STATE,
    PHASE_VALUE,
    ROVER,
    SCENERY,
    SERIES_ACTION,
    SERIES_REWARD,
    SERIES_V,
    SERIES_X,
    SIM_TIME,
    STEP,
    TERRAIN,
    TRAIL,
)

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


def xyzw(wxyz: np.ndarray) -> np.ndarray:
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
    """What a recording draws of one env: its scale, decision period, grid and (for MuJoCo) model.

    Built from those alone (``for_env`` reads them off an env): the writer process makes one from
    a run's config without a training loop.
    """

    scale: float
    """Metres per paper unit of the world view; 1 for the paper env, drawn in paper units."""
    dt: float
    """Seconds per decision."""
    centres: tuple[np.ndarray, np.ndarray]
    """Grid cell centres along x and along v (``PaperGrid.centres()``)."""
    model: mujoco.MjModel | None = None
    data: mujoco.MjData | None = field(default=None, repr=False)
    """Our own MjData: forward kinematics of a recorded qpos never touches the env's."""
    depth_scale: float = 1.0
    """The pit's depth over the paper's (PitEscape's ``depth_scale``): the terrain is drawn this deep."""

    @classmethod
    def for_env(cls, env: gym.Env, grid: PaperGrid) -> Scene:
        """The scene of any of the project's envs (``model``, ``scale`` and ``dt`` read from the
        unwrapped env; the paper env has no model and is drawn in paper units) on ``grid``."""
        base = env.unwrapped
        model = getattr(base, "model", None)
        physics = getattr(base, "physics", None)
        return cls(
            scale=float(base.scale) if model is not None else 1.0,
            dt=float(base.dt),
            centres=grid.centres(),
            model=model,
            depth_scale=float(physics.depth_scale) if physics is not None else 1.0,
        )

    def __post_init__(self):
        if self.model is not None and self.data is None:
            self.data = mujoco.MjData(self.model)

    def goal_box(self) -> tuple[list[float], list[float]]:
        """Centre and half sizes of the goal gate in the world view: the model's ``goal`` site for
        a MuJoCo scene, else the gate terrain.goal_gate describes (in paper units)."""
        if self.is_mujoco:
            site = self.model.site("goal")
            return site.pos.tolist(), site.size.tolist()
        return goal_gate(self.scale)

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
            rec.log(TERRAIN, terrain_mesh(s, self.depth_scale), static=True)
        else:  # the paper's valley as a curve, in paper units, up to the goal
            xs = np.linspace(X_MIN, X_GOAL, 200)
            rec.log(TERRAIN, rr.LineStrips3D([np.c_[xs, np.zeros_like(xs), along(height, xs)]], colors=[TERRAIN_COLOR], radii=0.005), static=True)
        centre, half_size = self.goal_box()
        rec.log(GOAL, rr.Boxes3D(centers=[centre], half_sizes=[half_size], colors=[GOAL_COLOR], fill_mode="majorwireframe", labels=["goal"]), static=True)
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
            rec.log(f"{parent}/{geom}", rr.Transform3D(translation=model.geom_pos[g], quaternion=xyzw(model.geom_quat[g])), shape, static=True)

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
        return positions, xyzw(quats)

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
        state_index = _time_columns(*(np.concatenate(c) for c in zip(*states, strict=True)))
        decision_index = _time_columns(*(np.concatenate(c) for c in zip(*decisions, strict=True)))
        start_index = _time_columns(*(np.array(c) for c in zip(*starts, strict=True)))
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
            trail = np.c_[x, np.zeros(len(x)), along(height, x)] * self.scale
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


def terrain_mesh(scale: float, depth_scale: float = 1.0) -> rr.Mesh3D:
    """The pit's surface at the heightfield's columns, extruded across the heightfield's width, in
    metres, ``depth_scale`` times the paper's depth (the smooth profile: a rough pit's bumps,
    drawn per reset, are not in it)."""
    xs = pit_columns()
    zs = depth_scale * along(pit_height, xs)
    slope = depth_scale * along(pit_slope, xs)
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
        episode, end_step, end_time, steps, escaped, ret, epsilon, _failure = (np.array(c) for c in zip(*self.rows, strict=True))
        index = _time_columns(end_step, end_time.astype(float), episode)
        for path, values in ((EPISODE_STEPS, steps), (EPISODE_ESCAPED, escaped), (EPISODE_RETURN, ret), (EPISODE_EPSILON, epsilon)):
            rec.send_columns(path, indexes=index, columns=rr.Scalars.columns(scalars=values.astype(float)))
        text = [outcome_line(*row[:1], *row[3:]) for row in self.rows]
        level = ["INFO" if e else "WARN" for e in escaped]
        rec.send_columns(OUTCOMES, indexes=index, columns=rr.TextLog.columns(text=text, level=level))
        self.rows = []


def outcome_line(episode: int, steps: int, escaped: bool, ret: float, epsilon: float, failure: str | None = None) -> str:
    """The text logged for one episode's outcome."""
    return f"episode {episode}: {describe_outcome(steps, escaped, failure)}, return {ret:g}, epsilon {epsilon:g}"
