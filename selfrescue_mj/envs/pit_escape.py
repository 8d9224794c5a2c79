"""PitEscape-v1 (and v0): the MuJoCo rover stuck in the paper's cosine pit, as a Gymnasium env."""

from __future__ import annotations

import dataclasses
import math

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from selfrescue_mj.core import rewards, terrain
from selfrescue_mj.core.errors import SetupError
from selfrescue_mj.core.grid import PAPER_HIGH, PAPER_LOW
from selfrescue_mj.envs import assets, randomize
from selfrescue_mj.envs.actions import THROTTLE, throttle
from selfrescue_mj.envs.starts import start_state

N_SUBSTEPS = 8
"""Physics steps per decision: timestep = decision_period(S) / N_SUBSTEPS (3.99 ms at S = 4)."""
SETTLE_TIME = 0.5
"""Seconds of physics that reset spends seating the rover on the terrain before time 0."""
SETTLE_FREQUENCY = 3.0
"""Hz of the critically damped spring that holds the chassis at the start x while it settles."""
FLIP_COS = 0.0
"""Flipped: the chassis' up axis more than 90 degrees from the terrain's normal (cosine below this)."""
SPEED_BOUND = 15.0
"""Observation bound on |dX/dt| and |dZ/dt|, m/s: above what the pit's energy allows (~11 m/s)."""
PITCH_RATE_BOUND = 50.0
"""Observation bound on the pitch rate, rad/s."""
RENDER_SIZE = (480, 480)
"""Default (width, height) of rgb_array frames, Gymnasium's MuJoCo default."""
_AXLE_JOINTS = ("front_axle", "rear_axle")
"""The driven axles' hinge joints (and bodies) in rover.xml, in dof order."""
SCALE_RANGE = (2.0, 8.0)
"""The S (metres per paper unit) the model is made for. Below 2 the pit's bottom and crest, of
radius S/3, are too tight for the 0.3 m wheelbase; above 8 the timestep, dt(S) / N_SUBSTEPS,
passes 5.6 ms, where the stiff tyres begin to chatter (at 8 ms they never escape)."""
NOISE_CELL = tuple(float(w) for w in (PAPER_HIGH - PAPER_LOW) / 20)
"""One cell of the paper's 20 x 20 grid in (x, v), paper units: obs_noise's unit."""
NUMERIC_OPTIONS = {
    **{name: (bounds, text, getattr(assets.PitPhysics, name)) for name, (bounds, text) in assets.PHYSICS_OPTIONS.items()},
    "roughness": ((0.0, 0.05), "standard deviation, metres, of random bumps laid on the track at every reset "
                  f"(terrain.bumps: smooth over {terrain.BUMP_LENGTH} paper units)", 0.0),
    "obs_noise": ((0.0, 5.0), "standard deviation of Gaussian noise on the (x, v) the learner senses, in cells of the "
                  "paper's 20 x 20 grid", 0.0),
}
"""Every numeric option after S: (closed range, help, default)."""
RANDOMIZABLE = (*(name for name in assets.PHYSICS_OPTIONS if name != "column_refine"), "roughness")
"""The options ``randomize`` may draw."""


V2_CANDIDATE = {"tyre_damping": 150.0}
"""The options a PitEscape-v2 would take (not registered): tyres damped at 0.43 of critical instead
of rover.xml's 0.09, which stops the wheel hop that turns half of full throttle's work into slip
(docs/VALIDATION.md, "A candidate v2")."""


SETTLED_STARTS_KEPT = 1024
"""Settled start states kept for reuse: a reset from a start seen before restores its settled
physics state instead of settling again (0.5 s of physics), to the last bit the same."""


def frame_size(width, height) -> tuple[int, int]:
    """(width, height) of rgb_array frames as ints; ValueError naming the first that is not a
    positive integer (``int()`` would take "480" and truncate 480.5)."""
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value <= 0:
            raise ValueError(f"{name} must be a positive integer (pixels of an rgb_array frame), got {value!r}")
    return int(width), int(height)


# gymnasium.Env with mujoco directly, not gymnasium's MujocoEnv: MujocoEnv needs the
# gymnasium[mujoco] extra (imageio), loads a model from a path (S needs the MjSpec loader), its
# reset() does not pass options to reset_model(), and its do_simulation() checks the action and
# runs mj_rnePostConstraint every step. Overriding those would leave only its renderer, which
# mujoco.Renderer gives in a few lines.
def check_grounded_start(x0: float, v0: float, depth_scale: float = 1.0) -> None:
    """ValueError unless the rover can start at paper (x0, v0) on the ground.

    Where the terrain is convex (height'' < 0, past the valley's inflection at x = 0) the rover
    keeps contact only while gravity's normal component can bend its path: speed^2 * curvature
    <= g cos(theta). With the track speed sqrt(1 + h'^2) |v|, the curvature -h'' / (1 + h'^2)^1.5
    and cos(theta) = 1 / sqrt(1 + h'^2), the slope terms cancel: v^2 * (-h'') <= GRAVITY, paper units
    (h the profile times ``depth_scale``).
    """
    bend = -depth_scale * terrain.pit_curvature(x0)
    if v0 * v0 * bend > terrain.GRAVITY:
        limit = math.sqrt(terrain.GRAVITY / bend)
        raise ValueError(f"start (x={x0}, v={v0}) is faster than the terrain there can hold the rover to (|v| <= {limit:.4f} at "
                         f"x = {x0}): it would leave the ground at once")


class PitEscapeEnv(gymnasium.Env):
    r"""A wheeled rover in the paper's cosine pit, simulated by MuJoCo.

    ## Description
    Wang et al. (2009) model a robot stuck in a pit as Sutton & Barto's mountain car (equation 1
    of the paper). This env puts a physically simulated rover (models/rover.xml: a free-jointed
    10 kg box chassis on two solid axles of sphere wheels) in a heightfield pit whose profile
    along world X is the paper's: X = S x, Z = S sin(3x) / 3 (S metres per paper unit, default
    4), with a flat plateau past the right crest (x >= pi/6), an end wall square to the track at
    x = -1.2, frictionless side walls 0.25 m either side of the centre line (15 mm beside each
    tyre: the trench keeps the rover square to the track), and the goal line
    at x = 0.5 (models/scene.xml). The motor can push with only 0.4 of the rover's weight, so it
    cannot climb out directly: it has to rock.

    Calibration (the paper's units to SI):

    * Lengths: one paper unit is S metres, so every slope of the terrain is the paper's.
    * Time: equation (1)'s gravity term changes v by 0.0025 * slope per step, which is g along
      the terrain once ``S * 0.0025 / dt**2 = g``: the decision period is
      ``dt = terrain.decision_period(S) = sqrt(S * 0.0025 / g)`` (31.93 ms at S = 4). One
      ``step`` is one paper step.
    * Force: the throttle's ``gear`` in rover.xml is the total wheel torque at full throttle,
      ``0.4 * m * g * r = 0.4 * 10 kg * 9.81 m/s^2 * 0.075 m = 2.943 N m``: a tractive force of
      ``terrain.THRUST_TO_WEIGHT = 0.001 / 0.0025 = 0.4`` of the weight, the paper's ratio of
      motor to gravity. (Rolling inertia, 1.6 % of the mass, slows both alike.)
    * Physics: ``timestep = dt / N_SUBSTEPS`` exactly, 8 substeps (3.99 ms). Tried with the
      final model (rocking escape / coasting loss per swing from x = -0.2 / env steps per s):
      4 substeps never escaped (the stiff tyres chatter at 7.98 ms, -1.84 J/kg); 6 escaped in
      138 (-0.95 J/kg, 7900/s) but moved the stall point by 0.011 and let the tyres leave the
      ground for two substeps on the 45-degree part; 8: 139, -0.94 J/kg, 5200/s; 10: 139,
      -0.88, 4600/s; 16: 139, -0.93, 1900/s. The stall point agrees within 0.002 from 8 to 16.
      (Measured in v0's trench; v1's rocks out in 138.)
    * Paper state: ``x = X / S`` and ``v = (dX/dt) * dt / S`` of the chassis (its free joint
      ``root``), unclipped (``paper_state()``).

    The rover is a small-slope model's real counterpart: on a 45-degree slope gravity pulls it
    along the track with g sin(45) = 0.71 g where equation (1) has 1.0 g, so it climbs further
    under full throttle, and MuJoCo's heightfield contacts cost it some energy per swing.
    scripts/fidelity.py measures both against equation (1); docs/VALIDATION.md measures the rover
    against an independent model of a rigid vehicle rolling on the profile
    (selfrescue_mj.experiments.validation) and says where the energy goes.

    ## Action Space
    ``Discrete(3)``, in Gymnasium's MountainCar order:

    | Num | Action                       | throttle u (actuator ``throttle``) |
    |-----|------------------------------|------------------------------------|
    | 0   | push left (accelerate to -x) | -1                                 |
    | 1   | coast                        | 0                                  |
    | 2   | push right (toward the goal) | +1                                 |

    ## Observation Space
    ``Box(7,)`` of float64 with finite bounds (values are clipped into them), SI units, read
    from the free joint ``root`` of body ``chassis`` and the axle joints:

    | Num | Observation                                   | Min               | Max              | XML name                      | Unit  |
    |-----|-----------------------------------------------|-------------------|------------------|-------------------------------|-------|
    | 0   | chassis position along the track, X           | heightfield start | heightfield end  | joint ``root`` qpos[0]        | m     |
    | 1   | chassis height, Z                             | below the base    | above the walls  | joint ``root`` qpos[2]        | m     |
    | 2   | pitch, nose (+X end) up                       | -pi               | pi               | joint ``root`` quaternion     | rad   |
    | 3   | velocity along the track, dX/dt               | -15               | 15               | joint ``root`` qvel[0]        | m/s   |
    | 4   | vertical velocity, dZ/dt                      | -15               | 15               | joint ``root`` qvel[2]        | m/s   |
    | 5   | pitch rate, nose up                           | -50               | 50               | joint ``root`` qvel[3:6]      | rad/s |
    | 6   | mean wheel speed (tendon ``throttle``)        | -200              | 200              | joints ``front_axle``, ``rear_axle`` | rad/s |

    The same quantities are MuJoCo sensors ``chassis_pos``, ``chassis_quat``,
    ``chassis_linvel``, ``chassis_angvel`` and ``wheel_speed``; the env reads the joints, which
    are current after ``mj_step`` where sensors lag one substep.

    rover.xml also carries the sensors the rover itself would have: an IMU at the site ``imu``
    (``imu_accel``, specific force in m/s^2; ``imu_gyro``, angular velocity in rad/s;
    ``imu_orientation``, the attitude filter's quaternion) and an encoder and a speed sensor on
    each axle (``front_axle_encoder``, ``rear_axle_encoder``, rad; ``front_axle_speed``,
    ``rear_axle_speed``, rad/s, relative to the chassis). The env never reads them:
    ``selfrescue_mj.envs.sensing.Onboard`` does, adds noise, bias, encoder resolution and latency
    (``SensorOptions``) and estimates the paper's (x, v) from them (training's ``sensing="onboard"``).
    Adding them changed no physics: a test deletes every sensor and gets the same trajectories
    to the bit.

    ## Rewards
    ``reward=`` names one of ``selfrescue_mj.core.rewards.REWARDS``, computed from the paper-unit
    state before and after the decision, ``get_reward(name)(x, v, u, x_next, v_next)``:
    ``"standard"`` (equation 3: -1 per step, 0 on reaching the goal), ``"heuristic"``
    (equation 4, its lost signs read as strict ``> 0``), ``"heuristic_geq"`` (the same read as
    ``>= 0``: coasting and a push that does not move count as along the motion), and beyond the paper ``"energy"`` (the standard reward plus the gain in the
    paper-unit mechanical energy) and ``"energy_progress"`` (that plus progress in x toward the
    goal). ``info`` carries its terms (``reward_<term>``), which sum to the reward.

    ## Starting State
    At rest at the valley bottom, x = -pi/6, by default. ``reset(options=...)`` takes a
    paper-unit start as ``selfrescue_mj.envs.starts.start_state`` reads it: ``{"x": x0, "v": v0}``
    or ``{"low": lo, "high": hi}`` (x uniform, at rest), each a finite real number (a string, a
    bool, None or NaN raises ValueError naming the option). The rover is placed on the terrain at
    X = S x0, pitched to the slope, and settled for 0.5 s with gravity along the track
    cancelled and its X held by a damped spring, so its tyres carry their load; then every
    velocity is zeroed (a start at rest is at rest) and the chassis and wheels are given the
    rolling speed whose dX/dt is v0 S / dt.

    A start the rover could not hold on the ground is refused (ValueError): on the convex part of
    the pit, past x = 0, following the terrain takes a normal acceleration of speed^2 times its
    curvature, and gravity supplies only g cos(theta); in paper units that is the condition
    ``v0^2 * (-height''(x0)) <= 0.0025`` (``check_grounded_start``), |v0| <= 0.029 near the crest.
    From faster starts the rover left the ground at once and landed on the 45-degree wall nose
    first: in a soak of random starts over the whole box every flip came from such a start
    (x0 >= 0.3, v0 <= -0.04 moving left), none from a start this test accepts.

    ## Episode End
    Termination: *rescue*, paper x >= 0.5 (``info["rescued"]``); or *failure*
    (``info["failure"]``): ``"flipped"`` when the chassis' up axis is more than 90 degrees from
    the terrain's normal, ``"off_terrain"`` when the chassis leaves the heightfield's extent or
    falls below its base. Neither has been seen from a start ``reset`` accepts: 10^6 decisions of
    random throttle from random accepted starts gave none (``selfrescue-mj soak``).
    Truncation: none here; ``gymnasium.make`` adds TimeLimit (``max_episode_steps=1000``).

    ## Arguments
    ``gymnasium.make("selfrescue_mj/PitEscape-v1", render_mode=None, reward="standard",
    scale=4.0, width=480, height=480, camera_name="side")``: ``render_mode`` None or
    ``"rgb_array"`` (MuJoCo's offscreen renderer; headless machines need ``MUJOCO_GL=egl`` or
    ``osmesa``); ``reward`` as above (an unknown name raises ValueError); ``scale`` S in metres
    per paper unit, in [2, 8] (``SCALE_RANGE``: the rover keeps its size, and the pit's bottom and
    crest have radius S/3; the timestep grows as sqrt(S)); anything else raises ValueError, as does
    an action other than 0, 1 or 2; ``width`` and ``height`` the frame's pixels, positive integers;
    ``camera_name`` ``"side"`` (fixed, whole pit) or ``"track"`` (follows the rover).
    ``env.unwrapped.paper_state()``, ``.scale`` and ``.dt`` give the calibration.

    The pit's physics (``selfrescue_mj.envs.assets.PitPhysics``, applied to the MjSpec; each default
    is the scene's own value, and gives the same trajectories to the bit as the env without it):

    * ``trench_half_width=0.25``: metres from the centre line to each frictionless side wall.
    * ``thrust_to_weight=0.4``: the throttle's full tractive force over the unloaded rover's
      weight, 10 kg * g: the actuator's gear is 2.943 N m scaled by thrust_to_weight / 0.4.
      Full throttle from rest at the bottom drives straight out above
      ``terrain.straight_out_thrust(depth_scale)``, 0.575 for this pit (work and energy: the
      motor's work must exceed the potential gained at every point of the way; measured
      0.572-0.573), though holding still on the steepest slope, 45 degrees at x = 0, takes
      sin(45 deg) = 0.707: the rover's momentum carries it over. The motor is an ideal torque
      source (no speed limit; ``motor="dc"`` gives it one): a strong motor brings the rover to 2.8 m/s by the steepest part,
      where it bounces onto its rear wheels and the wheels' torque pitches it over backwards
      (``"flipped"``). From 0.83 to 0.94 it flips at some values and not at others 0.005 apart
      (chaotically: the bounce decides); at 0.95, 0.97 and 1.0 it flipped.
    * ``friction=1.5``: the tyres' sliding friction with the terrain (the tyres' geoms have
      contact priority, so theirs is used). Four driven wheels can push with at most friction
      times the normal force, friction * cos(theta) of the weight: below thrust_to_weight on
      flat ground the tyres spin at full throttle, and below tan(theta) the rover cannot hold
      itself on a slope of angle theta whatever its motor. The axles take equal torque and
      climbing moves load to the rear, so the front tyres spin first: at rest on the 45-degree
      part a motor of 0.9 of the weight slides back at friction 1.5.
    * ``mass_scale=1``: the chassis' mass and inertia times it (a payload carried at the centre
      of mass; the wheels and the motor are unchanged), so the thrust over the loaded weight is
      ``thrust_to_weight * 10 / (9.6 * mass_scale + 0.4)``.
    * ``depth_scale=1``: every height of the profile times it, Z = depth_scale * S sin(3x) / 3,
      at the same width, so every slope is depth_scale times the paper's. x = X / S and
      v = dX/dt * dt / S keep their meaning, but equation (1) with gravity 0.0025 * depth_scale
      is then the small-slope model the rover is compared with.
    * ``roughness=0``: bumps laid on the heightfield at every reset, of this standard deviation in
      metres, smooth over ``terrain.BUMP_LENGTH`` (0.2 m at S = 4), drawn from the env's
      generator (a seed of their own, ``info["physics"]["bumps_seed"]``): a new rough pit each
      trial, the same for the same seed. The rover's placement and the flip test still read the
      smooth profile, so bumps should stay centimetres.
    * ``obs_noise=0``: Gaussian noise on the (x, v) the learner senses (``sensed_state()``), in
      cells of the paper's 20 x 20 grid (0.085 in x and 0.007 in v per cell), from the env's
      generator; rewards, the episode's end and ``paper_state()`` stay true. The 7-number
      observation has no noise.
    * ``motor="ideal"``: the throttle's motor. ``"ideal"`` is a torque source, u * 2.943 N m (scaled
      by thrust_to_weight) at any speed, PitEscape-v1's. ``"dc"`` is a DC motor under a voltage
      u * V: torque ``stall * (u - omega / motor_free_speed)``, omega the mean wheel speed relative
      to the chassis (tendon ``throttle``), so full throttle's torque falls linearly to zero at
      the free speed; coasting (u = 0) opens the circuit (no current, no torque, no back-EMF
      braking). Pushing against the motion draws more than the stall torque, as a real motor does.
      With either, ``info["motor_work"]`` is the episode's mechanical work of the motor on the
      wheels so far, J (torque times the axles' turn, summed over substeps); with ``"dc"``
      ``info["electrical_energy"]`` is the electrical energy drawn, J: V I dt = u * free speed *
      torque * dt, the work plus the copper loss torque^2 * free speed / stall torque. The
      ideal motor's work includes spinning an unloaded axle up without bound (over the crest,
      1300 rad/s at the goal line), which the dc motor caps at its free speed. Code that steps
      ``model`` itself, rather than through ``step``, sets the throttle with
      ``env.set_throttle(u)``, not by writing ``data.ctrl``: it also switches the dc motor's
      back-EMF on while a voltage is applied and off while coasting.
    * ``motor_free_speed=200``: rad/s (``terrain.DC_FREE_SPEED``: 15 m/s at the rim, above the
      11 m/s the pit allows); the ideal motor ignores it. Rocking out takes 145 decisions at 400,
      163 at 200, 296 at 100.
    * ``rolling_resistance=0``: a rolling-resistance coefficient C_rr, applied as a dry-friction
      torque of C_rr * r * (half the rover's static weight) on each axle (MuJoCo's
      ``frictionloss``): on level ground a drag of C_rr times the weight, measured to 1 %. The
      load is the nominal one, not the contact's (the slope's cos(theta) and the floor's
      centripetal load are left out). v1's own loss is the heightfield contacts': 2 % to 11 % of
      the swing's energy per half swing, growing with speed, not a constant C_rr
      (docs/VALIDATION.md).
    * ``column_refine=1``: heightfield columns per 0.01 paper units, a whole number: a finer
      sampling of the same profile. It loses more energy per swing, not less (more edges).
    * ``tyre_damping=30``: the tyres' contact damping (solref's second term, direct units): a
      damping ratio of 0.09 at the tyres' stiffness 30000. ``V2_CANDIDATE`` (150, 0.43) stops the
      wheel hop that turns over half of full throttle's work into slip; not registered.
    * ``randomize=None``: ranges of any of trench_half_width, thrust_to_weight, friction,
      mass_scale, depth_scale, rolling_resistance, tyre_damping, motor_free_speed and
      roughness, as a mapping ``{name: (low, high)}`` or text
      ``"name=low:high,..."`` (each range a pair of finite numbers, each name once), drawn
      uniformly at every reset from the env's generator; the model is compiled again when they
      change, so ``model`` and ``data`` are new objects then.
      ``info["physics"]`` of the reset, ``episode_physics()`` and every saved episode say what
      was drawn.

    ``PitEscapeEnv.OPTIONS`` lists the ranges; a value outside, or one that is not a number (a
    string, a bool, None; NaN lies in no range), raises ValueError naming it before any model is built.

    ## Version History
    * v1: side walls 0.25 m from the centre line (v0: 0.3, wider than the rover is long, so random
      throttle could turn it sideways, where it stuck; terrain.TRENCH_HALF_WIDTH); the physics
      options above.
    * v0: initial version (still registered, ``trench_half_width=0.3``, for its saved runs).
    """

    metadata = {"render_modes": ["rgb_array"]}
    _throttle = staticmethod(throttle)
    """The throttle u of an action (ValueError unless it is 0, 1 or 2): the continuous twin's
    (``pit_escape_continuous``) reads a u in [-1, 1] instead, and shares the rest."""
    _get_reward = staticmethod(rewards.get_reward)
    """The reward of a name: the continuous twin's also knows Gymnasium's continuous reward."""
    OPTIONS = {
        "scale": (float, terrain.DEFAULT_SCALE, f"PitEscape: S, metres per paper unit, in [{SCALE_RANGE[0]:g}, {SCALE_RANGE[1]:g}]"),
        **{name: (float, default, f"PitEscape: {text}, in [{low:g}, {high:g}]")
           for name, ((low, high), text, default) in NUMERIC_OPTIONS.items()},
        "motor": (str, assets.MOTORS[0], f"PitEscape: the throttle's motor, one of {', '.join(assets.MOTORS)} ('ideal' a "
                  "torque source; 'dc' torque falling linearly with wheel speed to zero at motor_free_speed)"),
        "randomize": (randomize.ranges, None, f"{randomize.RANDOMIZE_HELP}; PitEscape draws {', '.join(RANDOMIZABLE)}"),
    }
    """Keyword options for ``gymnasium.make`` that change the physics: (type, default, help) by name."""

    @classmethod
    def check_options(cls, options) -> dict:
        """The env's physical options checked and converted (ValueError naming what is wrong)."""
        options = dict(options)
        motor = options.pop("motor", assets.MOTORS[0])
        if motor not in assets.MOTORS:
            raise ValueError(f"motor must be one of {', '.join(assets.MOTORS)}, got {motor!r}")
        known = [n for n in cls.OPTIONS if n not in ("randomize", "motor")]
        checked = randomize.parse("PitEscape", options, known, RANDOMIZABLE)
        scale = checked.get("scale", terrain.DEFAULT_SCALE)
        if not SCALE_RANGE[0] <= scale <= SCALE_RANGE[1]:  # NaN fails this too
            raise ValueError(f"scale must be in [{SCALE_RANGE[0]:g}, {SCALE_RANGE[1]:g}] metres per paper unit, got {scale}")
        randomize.check_bounds(checked, {name: bounds for name, (bounds, _, _) in NUMERIC_OPTIONS.items()})
        widest = max([checked.get("trench_half_width", terrain.TRENCH_HALF_WIDTH),
                      *checked.get("randomize", {}).get("trench_half_width", [])])
        if widest > scale * terrain.PIT_HALF_WIDTH:
            raise ValueError(f"trench_half_width {widest} m is wider than the heightfield at S = {scale:g} "
                             f"({scale * terrain.PIT_HALF_WIDTH:g} m either side)")
        refine = checked.get("column_refine", 1.0)
        if refine != int(refine):
            raise ValueError(f"column_refine must be a whole number of heightfield columns per {terrain.PIT_COLUMN_SPACING} "
                             f"paper units, got {refine}")
        if "column_refine" in checked.get("randomize", {}):
            raise ValueError("randomize cannot draw 'column_refine' (a whole number)")
        if motor != assets.MOTORS[0]:
            checked["motor"] = motor
        return checked

    def __init__(
        self,
        render_mode: str | None = None,
        reward: str = "standard",
        scale: float = terrain.DEFAULT_SCALE,
        width: int = RENDER_SIZE[0],
        height: int = RENDER_SIZE[1],
        camera_name: str = "side",
        **physics,
    ):
        self._reward = self._get_reward(reward)  # raises ValueError on an unknown name first
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.reward_name = reward
        self.render_mode = render_mode
        checked = self.check_options({"scale": scale, **physics})
        self.scale = checked.pop("scale")
        self.roughness = checked.pop("roughness", 0.0)
        self.obs_noise = checked.pop("obs_noise", 0.0)
        self.ranges: dict[str, list[float]] = checked.pop("randomize", {})
        """What ``randomize`` draws at each reset: option -> [low, high]."""
        self.nominal = assets.PitPhysics(**checked)
        """The pit's physics as given; with ``randomize`` each reset draws around it (``physics``)."""
        self.n_substeps = N_SUBSTEPS
        self._dt = terrain.decision_period(self.scale)
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self._dt)}  # follows S
        self._render_size, self._camera_name = frame_size(width, height), camera_name
        self._renderer: mujoco.Renderer | None = None
        self.action_space = spaces.Discrete(len(THROTTLE))
        self._drawn: dict[str, float] = {}
        self._bumps_seed: int | None = None
        self._build(self.nominal)
        self.observation_space = self._observation_box()
        self._obs_low_list = self.observation_space.low.tolist()
        self._obs_high_list = self.observation_space.high.tolist()
        self._place(terrain.X_BOTTOM, 0.0)

    def _build(self, physics: assets.PitPhysics) -> None:
        """Compile the pit with ``physics`` and look up what the env reads of it. A randomised
        reset calls it again, so ``model`` and ``data`` are new objects after such a reset."""
        self.physics = physics
        self._depth = physics.depth_scale
        self.model = m = assets.load_pit(self.scale, N_SUBSTEPS, **{name: getattr(physics, name) for name in physics.differs()})
        self.data = mujoco.MjData(m)
        self._camera = m.camera(self._camera_name).id
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._pit_hfield = m.hfield("pit").id
        self._smooth_elevation = m.hfield_data.copy()  # the profile without bumps
        self._qpos, self._qvel = self.data.qpos, self.data.qvel  # views into mjData, valid for its life
        root = m.joint("root")
        self._root_q, self._root_v = int(root.qposadr[0]), int(root.dofadr[0])
        axles = [m.joint(j) for j in _AXLE_JOINTS]
        self._wheel_v = slice(int(axles[0].dofadr[0]), int(axles[-1].dofadr[0]) + 1)
        assert self._wheel_v.stop - self._wheel_v.start == len(axles)
        self._home = m.key("home").id
        self._wheel_radius = float(m.geom("front_left_wheel").size[0])
        self._axle_half_base = float(abs(m.body(_AXLE_JOINTS[0]).pos[0]))
        self._ride_height = float(m.body("chassis").pos[2])  # chassis origin above flat ground at qpos0
        self._chassis = chassis = m.body("chassis").id
        self._rover_bodies = np.array([b for b in range(m.nbody) if m.body_rootid[b] == chassis])
        self._rover_mass = float(m.body_subtreemass[chassis])
        low, _ = terrain.pit_elevation_range()
        columns = terrain.pit_columns()
        s = self.scale
        self._x_range = (s * float(columns[0]), s * float(columns[-1]))
        self._half_width = s * terrain.PIT_HALF_WIDTH
        self._z_floor = s * (self._depth * low - terrain.PIT_BASE_DEPTH - terrain.OFF_TERRAIN_DROP)
        self._state_kind = mujoco.mjtState.mjSTATE_INTEGRATION
        self._settled: dict[float, np.ndarray] = {}
        self._axle_q = [int(m.joint(j).qposadr[0]) for j in _AXLE_JOINTS]
        self._gear = float(m.actuator_gear[0, 0])
        self._dc = physics.motor == "dc"
        self._back_emf = float(m.actuator_biasprm[0, 2])  # the dc motor's torque slope; 0 for the ideal motor
        self._free_speed = physics.motor_free_speed
        m.actuator_biasprm[0, 2] = 0.0  # coasting until a decision pushes (set_throttle)
        self.motor_work = 0.0
        self.electrical_energy = 0.0

    # --- what the physics is -----------------------------------------------------------------
    @property
    def dt(self) -> float:
        """Seconds per decision: terrain.decision_period(S), one paper step."""
        return self._dt

    def paper_state(self) -> tuple[float, float]:
        """The rover's (x, v) in paper units, unclipped: x = chassis X / S, v = dX/dt * dt / S."""
        return (float(self._qpos[self._root_q]) / self.scale, float(self._qvel[self._root_v]) * self._dt / self.scale)

    def sensed_state(self) -> tuple[float, float]:
        """What the learner observes: ``paper_state()`` with, under ``obs_noise``, Gaussian noise
        of obs_noise cells of the paper's 20 x 20 grid (0.085 in x, 0.007 in v per cell) drawn
        from the env's generator. Rewards and the episode's end read the true state."""
        x, v = self.paper_state()
        if self.obs_noise:
            noise = self.np_random.standard_normal(2)
            x += self.obs_noise * NOISE_CELL[0] * float(noise[0])
            v += self.obs_noise * NOISE_CELL[1] * float(noise[1])
        return x, v

    def episode_physics(self) -> dict[str, float | int] | None:
        """What this episode's reset drew (randomised options, the bumps' seed), or None if nothing."""
        drawn = dict(self._drawn)
        if self._bumps_seed is not None:
            drawn["bumps_seed"] = self._bumps_seed
        return drawn or None

    def heading_degrees(self) -> float:
        """How far the rover has turned from the track: the angle, in degrees, between the
        chassis' x axis projected on the ground and world X (0 square to the track, 90 sideways)."""
        q = self._qpos
        i = self._root_q
        w, qx, qy, qz = q[i + 3], q[i + 4], q[i + 5], q[i + 6]
        axis_x, axis_y = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + w * qz)
        return math.degrees(math.atan2(abs(axis_y), axis_x))

    def chassis_up_cosine(self) -> float:
        """Cosine of the angle between the chassis' up axis and the terrain normal beneath it."""
        q = self._qpos
        i = self._root_q
        w, qx, qy, qz = q[i + 3], q[i + 4], q[i + 5], q[i + 6]
        up_x, up_z = 2.0 * (qx * qz + w * qy), 1.0 - 2.0 * (qx * qx + qy * qy)
        grade = self._depth * terrain.pit_slope(float(q[i]) / self.scale)
        return (up_z - grade * up_x) / math.sqrt(1.0 + grade * grade)

    def failure(self) -> str | None:
        """``"flipped"``, ``"off_terrain"`` or None, from the chassis pose."""
        q, i = self._qpos, self._root_q
        if not (self._x_range[0] <= q[i] <= self._x_range[1] and abs(q[i + 1]) <= self._half_width
                and q[i + 2] >= self._z_floor):
            return "off_terrain"
        if self.chassis_up_cosine() < FLIP_COS:
            return "flipped"
        return None

    # --- what the task is --------------------------------------------------------------------
    def step(self, action):
        reward, terminated, info = self.advance(action)
        return self._get_obs(), reward, terminated, False, info

    def advance(self, action) -> tuple[float, bool, dict]:
        """One decision without the observation: ``step``'s reward, termination and info. The
        training loop reads ``paper_state()`` instead, and building the 7 numbers would cost it
        more than the rest of the decision's Python."""
        u = self._throttle(action)
        x, v = self.paper_state()
        if self._dc:
            self._dc_decision(u)
        else:
            self.data.ctrl[0] = u
            angle = self._axle_angle()
            mujoco.mj_step(self.model, self.data, nstep=N_SUBSTEPS)
            self.motor_work += self._gear * u * (self._axle_angle() - angle)  # constant torque times the turn
        x_next, v_next = self.paper_state()
        reward, terms = self._reward(x, v, u, x_next, v_next)
        failure = self.failure()
        rescued = failure is None and x_next >= terrain.X_GOAL  # an upturned rover past the line is not rescued
        info = {"paper_x": x_next, "paper_v": v_next, "rescued": rescued, "failure": failure, **terms, **self._energy_info()}
        return reward, rescued or failure is not None, info

    # --- the motor and its energy account ---------------------------------------------------------
    def _axle_angle(self) -> float:
        """The mean axle angle relative to the chassis, rad: the motor's torque does work on it."""
        q = self._qpos
        return 0.5 * (q[self._axle_q[0]] + q[self._axle_q[1]])

    def set_throttle(self, u: float) -> None:
        """Set the throttle u for the substeps that follow: ctrl, and with the dc motor its back-EMF
        term (the actuator's velocity bias) on while a voltage is applied, off while coasting (the
        driver opens the circuit: no current, no torque). Code that steps ``model`` itself calls
        this rather than writing ctrl, or a dc motor runs without its back-EMF."""
        self.data.ctrl[0] = u
        if self._dc:
            self.model.actuator_biasprm[0, 2] = self._back_emf if u else 0.0

    def _dc_decision(self, u: float) -> None:
        """One decision of the dc motor, substep by substep for its energy account: the mechanical
        work is the torque MuJoCo applied times the axles' turn in each substep; the electrical
        energy V I dt, where V = u V_max and I = torque / k_t, is u * free_speed * torque * dt
        (V_max / k_t is the free speed)."""
        m, d = self.model, self.data
        self.set_throttle(u)
        h = m.opt.timestep
        for _ in range(N_SUBSTEPS):
            angle = self._axle_angle()
            mujoco.mj_step(m, d)
            torque = self._gear * float(d.actuator_force[0])  # the force this substep used
            self.motor_work += torque * (self._axle_angle() - angle)
            self.electrical_energy += u * self._free_speed * torque * h

    def _energy_info(self) -> dict[str, float]:
        """The episode's energy account so far, J: the motor's mechanical work on the wheels, and with
        the dc motor the electrical energy it drew (mechanical plus copper losses)."""
        if self._dc:
            return {"motor_work": float(self.motor_work), "electrical_energy": float(self.electrical_energy)}
        return {"motor_work": float(self.motor_work)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        x0, v0 = start_state(options, self.np_random)
        roughness = self.roughness
        if self.ranges:
            self._drawn = randomize.draw(self.ranges, self.np_random)
            physics = dataclasses.replace(self.nominal, **{k: v for k, v in self._drawn.items() if k in assets.PHYSICS_OPTIONS})
            roughness = self._drawn.get("roughness", roughness)
            if physics != self.physics:
                self._build(physics)
        check_grounded_start(x0, v0, self._depth)
        self._roughen(roughness)
        if self._dc:
            self.set_throttle(0.0)  # settle coasting, whatever the last episode ended with
        self._place(x0, v0)
        self.motor_work = self.electrical_energy = 0.0
        return self._get_obs(), self._get_reset_info()

    def _roughen(self, roughness: float) -> None:
        """Lay fresh bumps of standard deviation ``roughness`` metres on the heightfield (from the
        env's generator), or smooth it again; settled starts of another ground are forgotten."""
        if roughness == 0.0 and self._bumps_seed is None:
            return
        m = self.model
        self._settled.clear()
        self._bumps_seed = None
        elevation = self._smooth_elevation
        if roughness > 0.0:
            self._bumps_seed = int(self.np_random.integers(2**63))
            bumps = terrain.bumps(np.random.default_rng(self._bumps_seed))
            if self.physics.column_refine != 1.0:  # the same bumps on the finer columns
                bumps = np.interp(assets.refined_columns(self.physics.column_refine), terrain.pit_columns(), bumps)
            elevation = elevation + np.tile(roughness * bumps / m.hfield_size[self._pit_hfield, 2], terrain.PIT_NROW)
        m.hfield_data[:] = elevation
        if self._renderer is not None:
            mujoco.mjr_uploadHField(m, self._renderer._mjr_context, self._pit_hfield)

    def render(self):
        """An RGB frame (height x width x 3, uint8) from the env's camera, or None without render_mode."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            width, height = self._render_size
            try:
                self._renderer = mujoco.Renderer(self.model, height=height, width=width)
            except mujoco.FatalError as err:
                raise SetupError(f"MuJoCo cannot render here ({err}); on a machine without a display set MUJOCO_GL=egl "
                                 "(software Mesa is enough) or MUJOCO_GL=osmesa (Debian's libosmesa6)") from None
        self._renderer.update_scene(self.data, camera=self._camera)
        return self._renderer.render()

    def close(self):
        """Free the offscreen renderer, if one was made."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _get_reset_info(self) -> dict:
        x, v = self.paper_state()
        info = {"paper_x": x, "paper_v": v, "rescued": False, "failure": None, **self._energy_info()}
        drawn = self.episode_physics()
        if drawn is not None:
            info["physics"] = drawn
        return info

    def _get_obs(self) -> np.ndarray:
        # Plain floats (tolist) and a Python clip: numpy on single elements would cost more than
        # the rest of step, and the benchmark holds step to the physics bound.
        x, _, z, w, qx, qy, qz = self._qpos[self._root_q:self._root_q + 7].tolist()
        vx, _, vz, wx, wy, wz = self._qvel[self._root_v:self._root_v + 6].tolist()
        pitch = math.atan2(2.0 * (qx * qz - w * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        # Free-joint angular velocity is in the chassis frame; nose-up rate is minus world y.
        world_wy = 2.0 * (qx * qy + w * qz) * wx + (1.0 - 2.0 * (qx * qx + qz * qz)) * wy + 2.0 * (qy * qz - w * qx) * wz
        wheel = sum(self._qvel[self._wheel_v].tolist()) / len(_AXLE_JOINTS)
        values = (x, z, pitch, vx, vz, -world_wy, wheel)
        return np.array([min(max(value, lo), hi) for value, lo, hi in zip(values, self._obs_low_list, self._obs_high_list, strict=True)])

    def _observation_box(self) -> spaces.Box:
        wheel_bound = SPEED_BOUND / self._wheel_radius
        lo = [self._x_range[0], self._z_floor, -math.pi, -SPEED_BOUND, -SPEED_BOUND, -PITCH_RATE_BOUND, -wheel_bound]
        wall_top = self.scale * terrain.WALL_TOP + self.scale * (self._depth - 1.0) * terrain.pit_elevation_range()[1]
        hi = [self._x_range[1], wall_top + 1.0, math.pi, SPEED_BOUND, SPEED_BOUND,
              PITCH_RATE_BOUND, wheel_bound]
        return spaces.Box(np.array(lo), np.array(hi), dtype=np.float64)

    def _place(self, x0: float, v0: float) -> None:
        """Put the rover at rest on the terrain at paper x0, settle it, then give it paper speed v0."""
        m, d, s = self.model, self.data, self.scale
        grade = self._depth * terrain.pit_slope(x0)
        curvature = self._depth * terrain.pit_curvature(x0) / s  # d2Z/dX2, 1/m
        theta = math.atan(grade)
        tangent = np.array([math.cos(theta), 0.0, math.sin(theta)])
        settled = self._settled.get(x0)
        if settled is None:
            self._settle(x0, grade, curvature, theta, tangent)
            if len(self._settled) >= SETTLED_STARTS_KEPT:
                self._settled.pop(next(iter(self._settled)))
            settled = self._settled[x0] = np.empty(mujoco.mj_stateSize(m, self._state_kind))
            mujoco.mj_getState(m, d, settled, self._state_kind)
        else:
            mujoco.mj_setState(m, d, settled, self._state_kind)
        if v0:
            speed = v0 * s / self._dt / math.cos(theta)  # along the track, so that dX/dt maps to v0
            pitch_rate = curvature * speed * math.cos(theta) / (1.0 + grade * grade)
            j = self._root_v
            d.qvel[j:j + 3] = speed * tangent
            d.qvel[j + 4] = -pitch_rate
            d.qvel[self._wheel_v] = speed / self._wheel_radius + pitch_rate
        mujoco.mj_forward(m, d)

    def _settle(self, x0: float, grade: float, curvature: float, theta: float, tangent: np.ndarray) -> None:
        """From the home keyframe, stand the rover on the terrain at paper x0 and let its tyres seat
        for SETTLE_TIME, then stop it: at rest at time 0."""
        m, d, s = self.model, self.data, self.scale
        mujoco.mj_resetDataKeyframe(m, d, self._home)
        # Chassis origin a wheel radius off the surface, raised by the sagitta of the wheelbase.
        kappa = curvature / (1.0 + grade * grade) ** 1.5
        lift = (self._ride_height + max(kappa, 0.0) * self._axle_half_base**2 / 2.0) / math.cos(theta)
        q, i = self._qpos, self._root_q
        q[i:i + 3] = (s * x0, 0.0, s * self._depth * terrain.pit_height(x0) + lift)
        q[i + 3:i + 7] = (math.cos(theta / 2.0), 0.0, -math.sin(theta / 2.0), 0.0)
        # Settle: cancel gravity along the track and hold X with a damped spring, so the tyres
        # seat under their true load without rolling away.
        g = -m.opt.gravity[2]
        omega = 2.0 * math.pi * SETTLE_FREQUENCY
        stiffness, damping = self._rover_mass * omega**2, 2.0 * self._rover_mass * omega
        support = np.outer(m.body_mass[self._rover_bodies] * g * math.sin(theta), tangent)  # each body's share
        for _ in range(round(SETTLE_TIME / m.opt.timestep)):
            d.xfrc_applied[self._rover_bodies, :3] = support
            d.xfrc_applied[self._chassis, 0] += stiffness * (s * x0 - q[i]) - damping * self._qvel[self._root_v]
            mujoco.mj_step(m, d)
        d.xfrc_applied[:] = 0.0
        d.qvel[:] = 0.0
        d.time = 0.0
