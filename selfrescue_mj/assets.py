"""Where the MJCF models live, and the loader that builds the rover's pit at any scale S."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import mujoco

from selfrescue_mj import terrain

SCENE = "scene.xml"
"""The rover in the pit, at terrain.DEFAULT_SCALE."""
ROVER = "rover.xml"
"""The rover alone, standing on z = 0 at qpos0."""


def model_dir() -> Path:
    """The folder holding the MJCF files.

    pyproject.toml installs the repository's top-level ``models/`` as ``selfrescue_mj/models``;
    in a source checkout (or an editable install) it is the sibling of the package.
    """
    installed = Path(__file__).resolve().parent / "models"
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[1] / "models"


def model_path(name: str) -> Path:
    """The path of ``models/<name>``; FileNotFoundError names the folder searched."""
    path = model_dir() / name
    if not path.is_file():
        raise FileNotFoundError(f"no model file {name!r} in {model_dir()}")
    return path


def pit_layout(scale: float, ride_height: float, joint_qpos: Sequence[float]) -> dict[str, dict[str, list[float]]]:
    """Every number of the scene that follows from terrain.py and S, by ``"tag/name"``.

    Each entry maps an MJCF attribute (the same name on the MjSpec element) to its values in
    metres. ``ride_height`` is the chassis origin's height above flat ground (its z at qpos0 in
    rover.xml), so the home keyframe stands the rover on the valley floor, its other joints at
    ``joint_qpos`` (the qpos after the free joint's seven). The heightfield's
    elevation data is normalised, so it does not depend on S and is not here.
    """
    s = scale
    low, high = terrain.pit_elevation_range()
    columns = terrain.pit_columns()
    x_min, x_max = float(columns[0]), float(columns[-1])
    half_width = s * terrain.PIT_HALF_WIDTH
    base = s * (low - terrain.PIT_BASE_DEPTH)  # the bottom of the heightfield's solid base
    wall_top = s * terrain.WALL_TOP
    gate_centre, gate_half_size = terrain.goal_gate(s)
    return {
        "hfield/pit": {"size": [s * (x_max - x_min) / 2, half_width, s * (high - low), s * terrain.PIT_BASE_DEPTH]},
        "geom/pit": {"pos": [s * (x_min + x_max) / 2, 0.0, s * low]},
        "geom/wall": _end_wall(s, half_width),
        "geom/side_wall_left": {
            "pos": [s * (x_min + x_max) / 2, terrain.TRENCH_HALF_WIDTH + s * terrain.WALL_THICKNESS / 2,
                    (base + wall_top) / 2],
            "size": [s * (x_max - x_min) / 2, s * terrain.WALL_THICKNESS / 2, (wall_top - base) / 2],
        },
        "geom/side_wall_right": {
            "pos": [s * (x_min + x_max) / 2, -terrain.TRENCH_HALF_WIDTH - s * terrain.WALL_THICKNESS / 2,
                    (base + wall_top) / 2],
            "size": [s * (x_max - x_min) / 2, s * terrain.WALL_THICKNESS / 2, (wall_top - base) / 2],
        },
        "site/goal": {"pos": gate_centre, "size": gate_half_size},
        # Far enough back that the whole pit, wall to plateau, fills the 45-degree view.
        "camera/side": {"pos": [s * (x_min + x_max) / 2, -2.9 * s, 0.3 * s]},
        "key/home": {
            "qpos": [s * terrain.X_BOTTOM, 0.0, s * float(terrain.pit_height(terrain.X_BOTTOM)) + ride_height,
                     1.0, 0.0, 0.0, 0.0, *joint_qpos],
        },
        "statistic/": {"center": [s * (x_min + x_max) / 2, 0.0, 0.0], "extent": [s * (x_max - x_min) / 2]},
    }


def _end_wall(s: float, half_width: float) -> dict[str, list[float]]:
    """The end wall's box: its face square to the track at X_MIN, from PIT_BASE_DEPTH under the
    terrain to WALL_HEIGHT out of it."""
    angle = math.atan(terrain.pit_slope(terrain.X_MIN))  # the track's inclination there, -42 deg
    tangent = (math.cos(angle), math.sin(angle))  # (x, z), into the pit
    normal = (-math.sin(angle), math.cos(angle))
    foot = (s * terrain.X_MIN, s * float(terrain.pit_height(terrain.X_MIN)))
    half_thickness = s * terrain.WALL_THICKNESS / 2
    rise = s * (terrain.WALL_HEIGHT - terrain.PIT_BASE_DEPTH) / 2  # box centre above the foot, along the normal
    centre = [foot[i] - half_thickness * tangent[i] + rise * normal[i] for i in range(2)]
    return {
        "pos": [centre[0], 0.0, centre[1]],
        "size": [half_thickness, half_width, s * (terrain.WALL_HEIGHT + terrain.PIT_BASE_DEPTH) / 2],
        "quat": [math.cos(-angle / 2), 0.0, math.sin(-angle / 2), 0.0],  # box x axis along the track
    }


def pit_spec(scale: float = terrain.DEFAULT_SCALE, n_substeps: int | None = None) -> mujoco.MjSpec:
    """scene.xml as an MjSpec, its pit scaled to S = ``scale`` metres per paper unit.

    The rover keeps its size: only the terrain, wall, goal, side camera and home keyframe move.
    With ``n_substeps`` the timestep becomes decision_period(scale) / n_substeps exactly;
    without it the timestep scales as sqrt(S), which keeps the scene's number of substeps per
    decision (time scales as the square root of length under the same gravity).
    """
    if not scale > 0:
        raise ValueError(f"scale must be positive, got {scale}")
    spec = mujoco.MjSpec.from_file(str(model_path(SCENE)))
    if scale != terrain.DEFAULT_SCALE:
        ride_height = spec.body("chassis").pos[2]
        joint_qpos = list(spec.key("home").qpos)[7:]
        for key, attributes in pit_layout(scale, ride_height, joint_qpos).items():
            tag, name = key.split("/")
            element = spec.stat if tag == "statistic" else getattr(spec, tag)(name)
            for attribute, values in attributes.items():
                setattr(element, attribute, values[0] if attribute == "extent" else values)
        spec.option.timestep *= math.sqrt(scale / terrain.DEFAULT_SCALE)
    if n_substeps is not None:
        spec.option.timestep = terrain.decision_period(scale) / n_substeps
    return spec


def load_pit(scale: float = terrain.DEFAULT_SCALE, n_substeps: int | None = None) -> mujoco.MjModel:
    """The compiled rover-in-the-pit model at S = ``scale`` (see pit_spec)."""
    return pit_spec(scale, n_substeps).compile()
