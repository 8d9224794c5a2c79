"""The pit's profile and the paper's units: the one source that models, envs, wrappers and views read.

Everything here is in *paper units* (position units and decisions, as in equation (1) of the
paper) unless a name says metres or seconds. The rover's calibration maps paper units to SI with
two numbers: the scale S (metres per paper unit) and the decision period dt (seconds per paper
step). Deriving them:

* Equation (1) changes v by ``-GRAVITY * cos(3x)`` per step. That is the along-track
  acceleration of a body on the terrain ``height(x) = sin(3x) / 3`` under gravity ``GRAVITY``
  (paper units per step squared), since ``d height / dx = cos(3x)``. Scaling lengths by S keeps
  every slope, so in metres the terrain is ``S * height(X / S)``.
* One paper step is one decision of dt seconds when the paper's gravity, converted to SI, equals
  g: ``S * GRAVITY / dt**2 = g``, hence ``dt = sqrt(S * GRAVITY / g)`` (0.0319 s for S = 4 m).
  Then a paper velocity v (units per step) is ``v * S / dt`` metres per second.
* The motor changes v by at most ``FORCE`` per step, so its tractive force is
  ``FORCE / GRAVITY = 0.4`` of the weight: it stalls where the slope is 0.4 and cannot climb the
  steeper middle of the wall, whose slope reaches 1 (45 degrees) at x = 0.
"""

from __future__ import annotations

import math

import numpy as np

# --- Equation (1), paper units -------------------------------------------------------------
X_MIN = -1.2
"""Left bound: an inelastic wall (velocity set to 0 there)."""
X_GOAL = 0.5
"""Right bound and goal G: reaching x >= X_GOAL is a rescue."""
V_MAX = 0.07
"""Velocity bound, |v| <= V_MAX."""
FORCE = 0.001
"""Velocity change per step at full throttle (u = +-1)."""
GRAVITY = 0.0025
"""Velocity change per step per unit of slope: v += -GRAVITY * slope(x)."""
X_BOTTOM = -math.pi / 6
"""Valley bottom: the start S, where the slope is 0 and the height is lowest."""
X_CREST = math.pi / 6
"""Right crest: beyond it the rover's pit has a flat plateau."""
START_RANGE = (-0.6, -0.4)
"""Gymnasium's MountainCar-v0 start range, used for evaluation from spread starts."""
THRUST_TO_WEIGHT = FORCE / GRAVITY
"""Maximum tractive force over weight: 0.4."""
ROLLING_RESISTANCE = 0.0
"""PitEscape's explicit rolling-resistance coefficient C_rr (resistive torque C_rr * r * N on each
tyre, N its normal force): 0 in v1, whose only losses are the heightfield contacts'
(docs/VALIDATION.md). Pneumatic rubber rolls at 0.01 to 0.015 on asphalt, 0.02 to 0.1 on soil and
grass, 0.1 to 0.3 in sand."""
DC_FREE_SPEED = 200.0
"""rad/s of wheel speed (relative to the chassis) at which ``motor="dc"`` gives no torque at full
throttle: 15 m/s at r = 0.075 m, the observation's speed bound, above the 11 m/s the pit's energy
allows, so the motor still pulls at every speed the rover reaches, with half its stall torque at
rocking's top speed (7.3 m/s, 97 rad/s)."""


# The profile functions take and return plain floats and use only ``math``: the per-step code of
# the envs and rewards calls them, and the compiled training kernel (selfrescue_mj.training.compiled) compiles
# them as they are. ``along`` applies one to an array.
def height(x: float) -> float:
    """Height implied by equation (1), sin(3x)/3, paper units."""
    return math.sin(3.0 * x) / 3.0


def slope(x: float) -> float:
    """d height / dx = cos(3x), the term equation (1) multiplies by GRAVITY."""
    return math.cos(3.0 * x)


def slope_array(x: np.ndarray) -> np.ndarray:
    """``slope`` over an array at numpy's speed, for searches over millions of states."""
    return np.cos(3.0 * np.asarray(x, dtype=float))


def along(profile, xs) -> np.ndarray:
    """``profile`` (a function of one float, such as ``pit_height``) at each x of ``xs``."""
    return np.array([profile(float(x)) for x in np.ravel(xs)], dtype=float).reshape(np.shape(xs))


# --- The rover's pit -----------------------------------------------------------------------
DEFAULT_SCALE = 4.0
"""S, metres per paper unit."""
STANDARD_GRAVITY = 9.81
"""g in m/s^2, MuJoCo's default gravity."""
TERRAIN_X_MIN = -1.3
"""Paper x where the heightfield starts (at its first column, at or left of this): a little left
of the wall so the wall stands on ground."""
TERRAIN_X_MAX = 1.0
"""Paper x where the plateau beyond the crest ends (at the last column, at or right of this)."""


def pit_height(x: float) -> float:
    """The rover's terrain in paper units: the paper's valley, then a flat plateau past the crest.

    Continuous with a continuous slope at the crest (slope 0 there), so the rover drives onto the
    plateau without a kink.
    """
    return height(x) if x < X_CREST else height(X_CREST)


def pit_slope(x: float) -> float:
    """d pit_height / dx: the paper's slope cos(3x) in the valley, 0 on the plateau past the crest."""
    return slope(x) if x < X_CREST else 0.0


def pit_curvature(x: float) -> float:
    """d^2 pit_height / dx^2, per paper unit: -3 sin(3x) in the valley, 0 on the plateau."""
    return -3.0 * math.sin(3.0 * x) if x < X_CREST else 0.0


def straight_out_thrust(depth_scale: float = 1.0, samples: int = 20_001, *, paper: bool = False) -> float:
    """The least thrust-to-weight with which full throttle from rest at the bottom reaches the goal.

    Work and energy along the track: from rest at X_BOTTOM under a constant tractive force F the
    kinetic energy (rotation of the wheels included) after a track length s(x) is
    ``F s(x) - m g (h(x) - h(X_BOTTOM))``, with h the profile times ``depth_scale``. The rover gets
    out if that stays positive up to X_GOAL, that is if F / (m g) exceeds the largest mean grade
    ``(h(x) - h(X_BOTTOM)) / s(x)`` over the way; at the threshold the speed is zero, so the
    wheels' inertia drops out. 0.575 for the paper's pit, reached at x = 0.26, past the steepest
    point: the momentum gathered at the bottom carries the rover up slopes steeper than its
    motor can hold (sin(45 deg) = 0.707 of the weight at x = 0, the thrust that climbs from rest
    anywhere). Sampled on ``samples`` points, trapezoidal arc length.

    ``paper=True`` gives equation (1)'s own threshold on FORCE / GRAVITY: its motor pushes along
    x, not along the track, and its valley has no plateau, so the work is F times the distance
    in x and the rise follows ``height``.
    """
    xs = np.linspace(X_BOTTOM, X_GOAL, samples)
    profile = height if paper else pit_height
    rise = depth_scale * (along(profile, xs) - profile(X_BOTTOM))
    if not paper:
        grade = depth_scale * along(pit_slope, xs)
        step = np.sqrt(1.0 + grade * grade)
        distance = np.concatenate([[0.0], np.cumsum((step[1:] + step[:-1]) / 2.0 * np.diff(xs))])
    else:
        distance = xs - X_BOTTOM
    return float(np.max(rise[1:] / distance[1:]))


def decision_period(scale: float = DEFAULT_SCALE, gravity: float = STANDARD_GRAVITY) -> float:
    """dt in seconds such that one decision is one paper step: sqrt(S * GRAVITY / g)."""
    return math.sqrt(scale * GRAVITY / gravity)


# --- The pit's heightfield, walls and goal (paper units: the loader multiplies them by S) -----
PIT_COLUMN_SPACING = 0.01
"""Heightfield column spacing along x (4 cm at S = 4).

MuJoCo collides a wheel with each triangular prism of the heightfield separately, so every edge
a wheel crosses, even between coplanar triangles, gives a short extra contact that costs energy:
finer columns mean more edges. Coarser ones make real kinks: the slope changes by 0.03 rad from
column to column at the bottom and crest (curvature 3 per unit). 2, 3, 4 and 8 cm were tried;
4 cm lost least (models/README.md). One column lies exactly on X_BOTTOM, so the sampled valley
is symmetric about it and the rover at rest settles there.
"""
_COLUMNS_LEFT = math.ceil((X_BOTTOM - TERRAIN_X_MIN) / PIT_COLUMN_SPACING - 1e-9)
_COLUMNS_RIGHT = math.ceil((TERRAIN_X_MAX - X_BOTTOM) / PIT_COLUMN_SPACING - 1e-9)
PIT_NCOL = _COLUMNS_LEFT + 1 + _COLUMNS_RIGHT
"""Heightfield samples along x, covering at least [TERRAIN_X_MIN, TERRAIN_X_MAX]."""
PIT_NROW = 2
"""Heightfield samples across the track: the profile is extruded, so two rows suffice."""
PIT_HALF_WIDTH = 0.25
"""Half the heightfield's width across the track (1 m at S = 4)."""
TRENCH_HALF_WIDTH = 0.25
"""Metres (not scaled by S: it fits the rover) from the centre line to each frictionless side
wall, PitEscape-v1's trench: 15 mm of play beside each tyre of the 0.47 m wide rover.

Without side walls the heightfield's contacts alone yawed the rover off the terrain within about
150 decisions of rocking. v0's walls stood at V0_TRENCH_HALF_WIDTH, wider than the rover is long
(0.45 m over the tyres), and random throttle could turn it: uniformly random throttle from the
bottom turned 4 of 5 rovers past 45 degrees within 589 to 836 decisions, and in the standard
reward's single life 18 of 20 rovers stood sideways within 10,000 decisions, where no throttle
moves them along the track. In a trench this narrow the walls stop the turn before it starts:
20,000 decisions of uniformly random throttle from the bottom (5 seeds) kept the heading, the
chassis' x axis on the ground against the track, within 7 degrees (v0: 90 within 1,500;
tests/test_rover_physics.py). Rocking u = sign(v) escapes from the bottom in 138 decisions, v0's
139 less the little heading drift v0's walls allowed."""
V0_TRENCH_HALF_WIDTH = 0.3
"""PitEscape-v0's trench half-width, metres (see TRENCH_HALF_WIDTH for why v1 narrowed it)."""
PIT_BASE_DEPTH = 0.1
"""Depth of the solid base MuJoCo adds below the heightfield's lowest point (0.4 m at S = 4)."""
WALL_THICKNESS = 0.05
"""Thickness of the end wall, whose face stands at x = X_MIN, and of the side walls."""
WALL_TOP = 0.4
"""Height of the side walls' tops, above the valley's rims."""
WALL_HEIGHT = 0.15
"""How far the end wall stands out of the terrain, along the terrain's normal at X_MIN.

The end wall's face is square to the track at x = X_MIN (the slope there is 42 degrees), not
vertical: a vertical wall stops only the horizontal part of the rover's motion and launches it
up the wall, while the paper's wall stops the car.
"""
GOAL_GATE_HALF_HEIGHT = 0.1
"""Half the height of the translucent goal gate standing on the goal line at X_GOAL."""
GOAL_GATE_HALF_THICKNESS = 0.005
"""Half the gate's thickness along the track (2 cm at S = 4). Its half-width across the track is
the trench's, so the gate spans the trench the rover drives in."""
OFF_TERRAIN_DROP = 0.25
"""A rover this far below the heightfield's base, or beyond its edges, has fallen off the terrain."""


def pit_columns() -> np.ndarray:
    """The paper x of each heightfield column: PIT_NCOL of them, PIT_COLUMN_SPACING apart, one on X_BOTTOM."""
    return X_BOTTOM + PIT_COLUMN_SPACING * np.arange(-_COLUMNS_LEFT, _COLUMNS_RIGHT + 1)


def pit_elevation_range() -> tuple[float, float]:
    """The lowest and highest sampled pit_height: the heightfield spans exactly this range.

    MuJoCo normalises the elevation data to [0, 1] by its own min and max, so the scene places
    the heightfield's zero at the sampled minimum (the bottom column: -1/3) and its top at the
    plateau (+1/3).
    """
    heights = along(pit_height, pit_columns())
    return float(heights.min()), float(heights.max())


def pit_elevation() -> np.ndarray:
    """pit_height at each column, normalised to [0, 1] as the MJCF ``elevation`` attribute holds it."""
    low, high = pit_elevation_range()
    return (along(pit_height, pit_columns()) - low) / (high - low)


BUMP_LENGTH = 0.05
"""Correlation length of the random bumps ``roughness`` lays on the track, paper units (0.2 m at
S = 4, under three wheel radii): bumps a tyre rolls over rather than single-column spikes."""


def bumps(rng: np.random.Generator) -> np.ndarray:
    """Random bumps at each heightfield column, of standard deviation 1 (the env multiplies them
    by ``roughness`` metres): white noise drawn from ``rng`` smoothed by a Gaussian of width
    BUMP_LENGTH. The same generator state gives the same bumps. Their length is in paper units,
    so it scales with S like the pit; their height is the env's, in metres."""
    width = BUMP_LENGTH / PIT_COLUMN_SPACING
    offsets = np.arange(-math.ceil(3 * width), math.ceil(3 * width) + 1)
    kernel = np.exp(-0.5 * (offsets / width) ** 2)
    noise = rng.standard_normal(PIT_NCOL + 2 * offsets[-1])
    smooth = np.convolve(noise, kernel, mode="valid")
    return (smooth - smooth.mean()) / smooth.std()


def goal_gate(scale: float, trench_half_width: float = TRENCH_HALF_WIDTH) -> tuple[list[float], list[float]]:
    """Centre and half sizes, in metres at S = ``scale``, of the goal gate: a thin box standing on
    the goal line x = X_GOAL, as wide as the trench. The scene's ``goal`` site is this box."""
    half_height = scale * GOAL_GATE_HALF_HEIGHT
    centre = [scale * X_GOAL, 0.0, scale * pit_height(X_GOAL) + half_height]
    return centre, [scale * GOAL_GATE_HALF_THICKNESS, trench_half_width, half_height]
