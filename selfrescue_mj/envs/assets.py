"""Where the MJCF models live, and the loader that builds the rover's pit at any scale S."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import mujoco
import numpy as np

from selfrescue_mj.core import terrain

SCENE = "scene.xml"
"""The rover in the pit, at terrain.DEFAULT_SCALE."""
ROVER = "rover.xml"
"""The rover alone, standing on z = 0 at qpos0."""


def model_dir() -> Path:
    """The folder holding the MJCF files.

    pyproject.toml installs the repository's top-level ``models/`` as ``selfrescue_mj/models``;
    in a source checkout (or an editable install) it is the sibling of the package.
    """
    package = Path(__file__).resolve().parents[1]
    installed = package / "models"
    if installed.is_dir():
        return installed
    return package.parent / "models"


def model_path(name: str) -> Path:
    """The path of ``models/<name>``; FileNotFoundError names the folder searched."""
    path = model_dir() / name
    if not path.is_file():
        raise FileNotFoundError(f"no model file {name!r} in {model_dir()}")
    return path


ROVER_HALF_WIDTH = 0.235
"""Metres from the rover's centre line to the outside of its tyres (rover.xml: 0.16 + 0.075)."""
TYRE_FRICTION = 1.5
"""rover.xml's tyre-terrain sliding friction (its default class ``rover``)."""
TYRE_DAMPING = 30.0
"""rover.xml's tyre contact damping, the second of the wheels' ``solref="-30000 -30"`` (direct
units, 1/s): with the stiffness 30000 a damping ratio of 30 / (2 sqrt(30000)) = 0.09."""


AXLES = ("front_axle", "rear_axle")
"""rover.xml's driven axles: each a body and its hinge joint of the same name."""
MOTORS = ("ideal", "dc")
"""The throttle's motor models: ``ideal`` a torque source (rover.xml's motor, PitEscape-v1), ``dc``
a DC motor, its torque falling linearly with wheel speed to zero at ``motor_free_speed``."""


@dataclass(frozen=True)
class PitPhysics:
    """The physical options of the rover's pit beyond S, each default the scene's own value.

    ``pit_spec`` applies them to the MjSpec (the MJCF files are never edited); PHYSICS_OPTIONS
    gives each one's meaning and range, and the PitEscape env card its physics.
    """

    trench_half_width: float = terrain.TRENCH_HALF_WIDTH
    thrust_to_weight: float = terrain.THRUST_TO_WEIGHT
    friction: float = TYRE_FRICTION
    mass_scale: float = 1.0
    depth_scale: float = 1.0
    rolling_resistance: float = terrain.ROLLING_RESISTANCE
    motor_free_speed: float = terrain.DC_FREE_SPEED
    column_refine: float = 1.0
    tyre_damping: float = TYRE_DAMPING
    motor: str = MOTORS[0]

    def differs(self) -> set[str]:
        """The options whose value is not the scene's own."""
        return {f.name for f in fields(self) if getattr(self, f.name) != f.default}


PHYSICS_OPTIONS = {
    "trench_half_width": ((ROVER_HALF_WIDTH + 0.005, 2.0), "metres from the centre line to each frictionless side wall "
                          f"(v0: {terrain.V0_TRENCH_HALF_WIDTH}; at most the heightfield's half width, S * {terrain.PIT_HALF_WIDTH})"),
    "thrust_to_weight": ((0.0, 2.0), "the throttle's full tractive force over the unloaded rover's weight (10 kg)"),
    "friction": ((0.01, 3.0), "tyre-terrain sliding friction coefficient (0.1 is ice-like)"),
    "mass_scale": ((0.25, 4.0), "chassis mass and inertia over rover.xml's, a payload: the motor is unchanged, so the "
                   "thrust over the loaded weight is thrust_to_weight * 10 / (9.6 * mass_scale + 0.4)"),
    "depth_scale": ((0.25, 2.0), "the pit's depth over the paper's sin(3x)/3 at the same width: every height and slope times it"),
    "rolling_resistance": ((0.0, 0.3), "rolling-resistance coefficient C_rr: a dry-friction torque C_rr * r * (half the static "
                           "weight) on each axle; 0.01-0.015 asphalt, 0.02-0.1 soil, 0.1-0.3 sand"),
    "column_refine": ((1.0, 4.0), "heightfield columns per terrain.PIT_COLUMN_SPACING (a whole number): finer facets of "
                      "the same profile (2: 2 cm at S = 4); they lose more energy, not less (docs/VALIDATION.md)"),
    "tyre_damping": ((10.0, 300.0), "the tyres' contact damping, solref's second term in direct units (rover.xml: 30, a "
                     "damping ratio of 0.09 at the stiffness 30000; 150 is 0.43 and stops the wheel hop that makes full "
                     "throttle slip, docs/VALIDATION.md)"),
    "motor_free_speed": ((10.0, 2000.0), "rad/s of wheel speed (relative to the chassis) where motor='dc' gives no torque "
                         "at full throttle; the ideal motor ignores it"),
}
"""Each PitPhysics option's (closed range, help): the PitEscape env checks and lists them."""


def pit_layout(scale: float, ride_height: float, joint_qpos: Sequence[float], *,
               trench_half_width: float = terrain.TRENCH_HALF_WIDTH, depth_scale: float = 1.0) -> dict[str, dict[str, list[float]]]:
    """Every number of the scene that follows from terrain.py, S and the pit's shape, by ``"tag/name"``.

    Each entry maps an MJCF attribute (the same name on the MjSpec element) to its values in
    metres. ``ride_height`` is the chassis origin's height above flat ground (its z at qpos0 in
    rover.xml), so the home keyframe stands the rover on the valley floor, its other joints at
    ``joint_qpos`` (the qpos after the free joint's seven). ``depth_scale`` multiplies every
    height of the profile (the side walls' tops keep their height above the rims). The
    heightfield's elevation data is normalised, so it depends on neither S nor the depth and is not here.
    """
    s, d = scale, depth_scale
    nominal_low, nominal_high = terrain.pit_elevation_range()
    low, high = d * nominal_low, d * nominal_high
    columns = terrain.pit_columns()
    x_min, x_max = float(columns[0]), float(columns[-1])
    half_width = s * terrain.PIT_HALF_WIDTH
    base = s * (low - terrain.PIT_BASE_DEPTH)  # the bottom of the heightfield's solid base
    wall_top = s * terrain.WALL_TOP + s * (d - 1.0) * nominal_high
    gate_centre, gate_half_size = terrain.goal_gate(s, trench_half_width)
    gate_centre[2] += s * (d - 1.0) * terrain.pit_height(terrain.X_GOAL)
    return {
        "hfield/pit": {"size": [s * (x_max - x_min) / 2, half_width, s * (high - low), s * terrain.PIT_BASE_DEPTH]},
        "geom/pit": {"pos": [s * (x_min + x_max) / 2, 0.0, s * low]},
        "geom/wall": _end_wall(s, half_width, d),
        **{f"geom/side_wall_{side}": {
            "pos": [s * (x_min + x_max) / 2, sign * (trench_half_width + s * terrain.WALL_THICKNESS / 2), (base + wall_top) / 2],
            "size": [s * (x_max - x_min) / 2, s * terrain.WALL_THICKNESS / 2, (wall_top - base) / 2],
        } for side, sign in (("left", 1.0), ("right", -1.0))},
        "site/goal": {"pos": gate_centre, "size": gate_half_size},
        # Far enough back that the whole pit, wall to plateau, fills the 45-degree view.
        "camera/side": {"pos": [s * (x_min + x_max) / 2, -2.9 * s, 0.3 * s]},
        "key/home": {
            "qpos": [s * terrain.X_BOTTOM, 0.0, s * d * float(terrain.pit_height(terrain.X_BOTTOM)) + ride_height,
                     1.0, 0.0, 0.0, 0.0, *joint_qpos],
        },
        "statistic/": {"center": [s * (x_min + x_max) / 2, 0.0, 0.0], "extent": [s * (x_max - x_min) / 2]},
    }


def _end_wall(s: float, half_width: float, depth_scale: float = 1.0) -> dict[str, list[float]]:
    """The end wall's box: its face square to the track at X_MIN, from PIT_BASE_DEPTH under the
    terrain to WALL_HEIGHT out of it."""
    angle = math.atan(depth_scale * terrain.pit_slope(terrain.X_MIN))  # the track's inclination there, -42 deg
    tangent = (math.cos(angle), math.sin(angle))  # (x, z), into the pit
    normal = (-math.sin(angle), math.cos(angle))
    foot = (s * terrain.X_MIN, s * depth_scale * float(terrain.pit_height(terrain.X_MIN)))
    half_thickness = s * terrain.WALL_THICKNESS / 2
    rise = s * (terrain.WALL_HEIGHT - terrain.PIT_BASE_DEPTH) / 2  # box centre above the foot, along the normal
    centre = [foot[i] - half_thickness * tangent[i] + rise * normal[i] for i in range(2)]
    return {
        "pos": [centre[0], 0.0, centre[1]],
        "size": [half_thickness, half_width, s * (terrain.WALL_HEIGHT + terrain.PIT_BASE_DEPTH) / 2],
        "quat": [math.cos(-angle / 2), 0.0, math.sin(-angle / 2), 0.0],  # box x axis along the track
    }


def pit_spec(scale: float = terrain.DEFAULT_SCALE, n_substeps: int | None = None, **physics) -> mujoco.MjSpec:
    """scene.xml as an MjSpec, its pit scaled to S = ``scale`` metres per paper unit, with the
    PitPhysics options in ``physics``.

    The rover keeps its size: only the terrain, walls, goal, side camera and home keyframe move.
    With ``n_substeps`` the timestep becomes decision_period(scale) / n_substeps exactly;
    without it the timestep scales as sqrt(S), which keeps the scene's number of substeps per
    decision (time scales as the square root of length under the same gravity). An option at its
    default leaves the scene's numbers as scene.xml writes them, to the last bit.
    """
    if not scale > 0:
        raise ValueError(f"scale must be positive, got {scale}")
    options = PitPhysics(**physics)
    changed = options.differs()
    spec = mujoco.MjSpec.from_file(str(model_path(SCENE)))
    if scale != terrain.DEFAULT_SCALE or "depth_scale" in changed:
        ride_height = spec.body("chassis").pos[2]
        joint_qpos = list(spec.key("home").qpos)[7:]
        layout = pit_layout(scale, ride_height, joint_qpos, trench_half_width=options.trench_half_width,
                            depth_scale=options.depth_scale)
        for key, attributes in layout.items():
            tag, name = key.split("/")
            element = spec.stat if tag == "statistic" else getattr(spec, tag)(name)
            for attribute, values in attributes.items():
                setattr(element, attribute, values[0] if attribute == "extent" else values)
    elif "trench_half_width" in changed:  # only the walls' and the gate's y: the rest keeps scene.xml's digits
        for side, sign in (("left", 1.0), ("right", -1.0)):
            wall = spec.geom(f"side_wall_{side}")
            wall.pos[1] = sign * (options.trench_half_width + wall.size[1])
        spec.site("goal").size[1] = options.trench_half_width
    if "column_refine" in changed:
        refine_columns(spec.hfield("pit"), options.column_refine)
    if scale != terrain.DEFAULT_SCALE:
        spec.option.timestep *= math.sqrt(scale / terrain.DEFAULT_SCALE)
    if n_substeps is not None:
        spec.option.timestep = terrain.decision_period(scale) / n_substeps
    rover_physics(spec, options)
    return spec


def refined_columns(refine: float) -> np.ndarray:
    """The paper x of a heightfield ``refine`` times finer than terrain.pit_columns(), over the same
    extent (so the layout, the bottom column and the normalisation stay)."""
    if refine != int(refine):
        raise ValueError(f"column_refine must be a whole number, got {refine}")
    columns = terrain.pit_columns()
    return np.linspace(columns[0], columns[-1], int(refine) * (len(columns) - 1) + 1)


def refine_columns(hfield: mujoco.MjsHField, refine: float) -> None:
    """Resample the pit's heightfield ``refine`` times finer along x (rows unchanged)."""
    low, high = terrain.pit_elevation_range()
    elevation = (terrain.along(terrain.pit_height, refined_columns(refine)) - low) / (high - low)
    hfield.ncol = len(elevation)
    hfield.userdata = np.tile(elevation, terrain.PIT_NROW).tolist()


def rover_physics(spec: mujoco.MjSpec, physics: PitPhysics) -> mujoco.MjSpec:
    """Apply the options of ``physics`` that belong to the rover (motor, tyres, payload) to
    ``spec``, which holds rover.xml alone or the scene: the same edit on either."""
    changed = physics.differs()
    if "thrust_to_weight" in changed:
        throttle = spec.actuator("throttle")
        throttle.gear[0] *= physics.thrust_to_weight / terrain.THRUST_TO_WEIGHT
    if "friction" in changed:
        for geom in spec.geoms:
            if geom.name.endswith("_wheel"):  # the tyres: priority 1, so their friction sets the contact
                geom.friction[0] = physics.friction
    if "mass_scale" in changed:
        chassis = spec.body("chassis")
        chassis.mass *= physics.mass_scale
        chassis.inertia = [physics.mass_scale * i for i in chassis.inertia]
    if "rolling_resistance" in changed:
        rolling_resistance(spec, physics.rolling_resistance)
    if "tyre_damping" in changed:
        for geom in spec.geoms:
            if geom.name.endswith("_wheel"):  # priority 1: the tyres' solref sets the contact
                geom.solref[1] = -physics.tyre_damping
    if physics.motor == "dc":
        dc_motor(spec.actuator("throttle"), physics.motor_free_speed)
    return spec


def rolling_resistance(spec: mujoco.MjSpec, coefficient: float) -> None:
    """Resist each axle's turning with a dry-friction torque of C_rr * r * N, N the axle's share of
    the rover's static weight (half): on level ground a force of C_rr times the weight, the textbook
    rolling resistance. MuJoCo's joint ``frictionloss`` is that torque (a constraint, so it holds a
    wheel at rest rather than reversing it). The load is the nominal one: neither the slope's
    cos(theta) nor the floor's centripetal load changes it (docs/VALIDATION.md measures what that
    leaves out). Contact rolling friction (condim 6) was tried and not kept: under the scene's
    pyramidal cones it gave 0.29 to 0.83 of the coefficient asked, depending on it."""
    weight = -spec.option.gravity[2] * sum(spec.body(name).mass for name in ("chassis", *AXLES))
    for name in AXLES:
        spec.joint(name).frictionloss = coefficient * spec.geom(f"{name.split('_')[0]}_left_wheel").size[0] * weight / len(AXLES)


def dc_motor(throttle: mujoco.MjsActuator, free_speed: float) -> None:
    """Make the throttle a DC motor: torque = stall * (u - omega / free_speed), omega the mean wheel
    speed relative to the chassis (the tendon's velocity). The bias is affine in the actuator's
    velocity, which is gear times the tendon's, so its slope is -1 / (gear * free_speed). The
    env switches the bias off while coasting (the driver opens the circuit, so no back-EMF
    current flows): PitEscapeEnv.set_throttle."""
    throttle.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    throttle.biasprm[2] = -1.0 / (throttle.gear[0] * free_speed)


def load_pit(scale: float = terrain.DEFAULT_SCALE, n_substeps: int | None = None, **physics) -> mujoco.MjModel:
    """The compiled rover-in-the-pit model at S = ``scale`` with PitPhysics options (see pit_spec)."""
    return pit_spec(scale, n_substeps, **physics).compile()
