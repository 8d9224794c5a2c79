"""PitEscapeContinuous-v1: the MuJoCo rover in the paper's pit with its throttle u anywhere in [-1, 1]."""

from __future__ import annotations

from selfrescue_mj.envs.continuous import ContinuousThrottle
from selfrescue_mj.envs.pit_escape import PitEscapeEnv


class PitEscapeContinuousEnv(ContinuousThrottle, PitEscapeEnv):
    r"""
    ## Description

    ``PitEscape-v1`` (``envs.pit_escape.PitEscapeEnv``, whose card has the rover, the pit and
    their calibration) with the throttle as a continuous action: the actuator ``throttle``
    (models/rover.xml) takes u in [-1, 1] rather than one of -1, 0, +1, a wheel torque of
    u * 2.943 N m at the default ``thrust_to_weight`` (with ``motor="dc"``, a voltage of u times
    the full one). The decision is the discrete env's own ``advance`` (its 8 substeps, the motor
    and its energy account): only the reading of the action differs, so u = 1.0, 0.0 and -1.0
    reproduce actions 2, 1 and 0 to the bit. With ``motor="dc"`` a u of exactly 0 opens the
    circuit (coasting, no back-EMF braking) and any other u applies its voltage.

    What differs from Gymnasium's ``MountainCarContinuous-v0``: it is a simulated vehicle, not
    equation (1). The motor can push with 0.4 of the rover's weight (``thrust_to_weight``;
    Gymnasium's power 0.0015 is 0.6 of its gravity term); the slopes are the paper's cosine pit
    at S metres per paper unit, with gravity along the true slope, heightfield contacts and
    tyre slip; the goal is x >= 0.5 in paper units (Gymnasium's x >= 0.45 with v >= 0); an
    episode also ends in failure (flipped, off the terrain); the observation is the rover's 7
    numbers in SI units; the start is at rest at the bottom (Gymnasium's x uniform in
    [-0.6, -0.4]); the time limit is 1000 decisions (Gymnasium's 999); the reward charges the
    clipped u (Gymnasium's charges the action as given), and the paper's rewards are offered too.

    ## Action Space

    ``Box(-1.0, 1.0, (1,), float32)``, as Gymnasium's:

    | Num | Action                          | Min  | Max | XML name                | Discrete twin            |
    |-----|---------------------------------|------|-----|-------------------------|--------------------------|
    | 0   | throttle u (+ toward the goal)  | -1.0 | 1.0 | actuator ``throttle``   | -1.0: 0, 0.0: 1, 1.0: 2  |

    Clipped and checked as on PaperMountainCarContinuous-v0 (``envs.continuous.throttle``): a
    finite value outside [-1, 1] is clipped into it, anything but one finite float raises
    ValueError, an integer (likely a discrete index) included.

    ## Observation Space

    The discrete env's ``Box(7,)`` of float64, SI units, clipped into finite bounds:

    | Num | Observation                                   | XML name                             | Unit  |
    |-----|-----------------------------------------------|--------------------------------------|-------|
    | 0   | chassis position along the track, X           | joint ``root`` qpos[0]               | m     |
    | 1   | chassis height, Z                             | joint ``root`` qpos[2]               | m     |
    | 2   | pitch, nose (+X end) up                       | joint ``root`` quaternion            | rad   |
    | 3   | velocity along the track, dX/dt               | joint ``root`` qvel[0]               | m/s   |
    | 4   | vertical velocity, dZ/dt                      | joint ``root`` qvel[2]               | m/s   |
    | 5   | pitch rate, nose up                           | joint ``root`` qvel[3:6]             | rad/s |
    | 6   | mean wheel speed (tendon ``throttle``)        | joints ``front_axle``, ``rear_axle`` | rad/s |

    The bounds are ``PitEscapeEnv``'s (its card); ``paper_state()`` gives the paper's (x, v).

    ## Rewards

    ``reward="continuous"`` (the default): Gymnasium's continuous reward, ``-0.1 u^2`` every
    decision (``reward_control``) plus 100 on the decision that reaches paper x >= 0.5
    (``reward_goal``); ``envs.continuous.CONTINUOUS_REWARD``. The discrete env's rewards are
    taken too, on the same paper-unit transition with u as it is; equation (4)
    (``"heuristic"``, ``"heuristic_geq"``) reads u through the sign of ``(x_next - x) * u``
    alone: any push along the motion earns +2 (v >= 0) or +1 (v < 0) however weak, any push
    against it -1, and u = 0 exactly is coasting (-1 under ``"heuristic"``, +2 / +1 under
    ``"heuristic_geq"``), as ``PaperMountainCarContinuousEnv``'s card says in full. ``info``
    carries the terms (``reward_<term>``), which sum to the reward, and the motor's energy
    account (``motor_work``, with ``motor="dc"`` ``electrical_energy``).

    ## Starting State

    The discrete env's: at rest at the bottom, x = -pi/6, settled on its tyres;
    ``reset(options={"x": x0, "v": v0})`` or ``{"low": lo, "high": hi}``, with starts the rover
    cannot hold on the ground refused.

    ## Episode End

    The discrete env's. Termination: rescue, paper x >= 0.5 (``info["rescued"]``), or failure
    (``info["failure"]``: ``"flipped"``, ``"off_terrain"``). Truncation: the registration's
    time limit, 1000 decisions.

    ## Arguments

    ``gymnasium.make("selfrescue_mj/PitEscapeContinuous-v1", render_mode=None,
    reward="continuous", scale=4.0, width=480, height=480, camera_name="side", ...)``: every
    option of PitEscape-v1 (``PitEscapeEnv.OPTIONS``: the pit's physics, the motor, roughness,
    obs_noise, randomize), with the same ranges and checks. ``reward`` is a name in
    ``envs.continuous.REWARDS``.

    ## Version History

    * v1: first version, on PitEscape-v1's physics (its number follows the rover's).
    """
