"""PaperMountainCarContinuous-v0: the paper's mountain car, equation (1), with its throttle u anywhere in [-1, 1]."""

from __future__ import annotations

from selfrescue_mj.envs.continuous import ContinuousThrottle
from selfrescue_mj.envs.paper_mountain_car import PaperMountainCarEnv


class PaperMountainCarContinuousEnv(ContinuousThrottle, PaperMountainCarEnv):
    """
    ## Description

    ``PaperMountainCar-v0`` (``envs.paper_mountain_car.PaperMountainCarEnv``, whose card has the
    model and its derivation) with a continuous throttle: equation (1),

        v[t+1] = clip(v[t] + 0.001 * u[t] - 0.0025 * cos(3 x[t]), -0.07, 0.07)
        x[t+1] = clip(x[t] + v[t+1], -1.2, 0.5)
        v[t+1] = 0 if x[t+1] == -1.2

    with u[t] any number in [-1, 1] rather than one of -1, 0, +1. The step is the discrete env's
    own (``core.dynamics.paper_step``, through the discrete env's ``advance``): only the reading of
    the action differs, so u = 1.0, 0.0 and -1.0 reproduce actions 2, 1 and 0 to the bit.

    What differs from Gymnasium's ``MountainCarContinuous-v0``, which has the same update shape:

    * the motor: 0.001 per step at full throttle (the paper's, 0.4 of the gravity term), where
      Gymnasium's has ``power = 0.0015`` (0.6 of it): escaping takes more rocking here;
    * the goal: x >= 0.5 (the paper's G, also the right bound), where Gymnasium's is x >= 0.45
      with v >= ``goal_velocity`` and a right bound of 0.6;
    * the left wall: v is set to 0 whenever x reaches -1.2 (Sutton & Barto); Gymnasium's only
      when v < 0 there (the same transitions, as v < 0 is how x gets there);
    * the state is kept in float64 (Gymnasium's is rounded to float32 after every step);
    * the start: at rest at the bottom, x = -pi/6, where Gymnasium's is x uniform in
      [-0.6, -0.4] (``reset(options={"low": -0.6, "high": -0.4})`` gives Gymnasium's);
    * the time limit: 1000 decisions (the paper's), Gymnasium's 999;
    * the reward charges the clipped u (Gymnasium's charges the action as given, even outside
      [-1, 1]), and the paper's rewards are offered too.

    ## Action Space

    ``Box(-1.0, 1.0, (1,), float32)``, as Gymnasium's: the throttle u, negative pushing left
    (toward -x), positive pushing right (toward the goal).

    | Num | Action      | Min  | Max | Discrete twin            |
    |-----|-------------|------|-----|--------------------------|
    | 0   | throttle u  | -1.0 | 1.0 | -1.0: 0, 0.0: 1, 1.0: 2  |

    A finite value outside [-1, 1] is clipped into it, as Gymnasium's MountainCarContinuous
    clips it; an action that is not one finite float (NaN, an infinity, a bool, a string, an
    array of two, an integer) raises ValueError naming it (``envs.continuous.throttle``). A
    plain float is taken as well as an array of one. Integers are refused because they are most
    likely discrete action indices, 0 meaning push left, that would here drive u = 0 and 1: a
    discrete policy run on this env fails at its first step rather than driving it wrongly.

    ## Observation Space

    ``Box([-1.2, -0.07], [0.5, 0.07], (2,), float32)``, the discrete env's: the paper's (x, v)
    (no MJCF model; the names are those of ``paper_state()``).

    | Num | Observation                        | Min   | Max  | Unit            |
    |-----|------------------------------------|-------|------|-----------------|
    | 0   | x, position along the valley       | -1.2  | 0.5  | paper units     |
    | 1   | v, velocity                        | -0.07 | 0.07 | units per step  |

    ## Rewards

    ``reward="continuous"`` (the default): Gymnasium's continuous reward, ``-0.1 u^2`` every step
    (``reward_control``) plus 100 on the step that reaches x >= 0.5 (``reward_goal``);
    ``envs.continuous.CONTINUOUS_REWARD``.

    Every reward of the discrete env is taken as well, computed on the same transition
    ``(x, v, u, x_next, v_next)`` with u as it is: ``"standard"`` (equation 3), ``"energy"``,
    ``"energy_progress"`` (which do not read u), and equation (4), ``"heuristic"`` and
    ``"heuristic_geq"``. Equation (4) asks whether the push goes along the displacement, the sign
    of ``(x_next - x) * u``, and a continuous u enters it through that product's sign alone:
    any push along the motion, however weak (u = 0.01 as u = 1), earns +2 when v >= 0 and +1
    when v < 0; any push against it -1; u = 0 exactly is coasting, -1 under ``"heuristic"``
    (product 0, not > 0) and +2 / +1 under ``"heuristic_geq"`` (product 0 >= 0). At u = -1, 0,
    +1 this is the discrete env's reward to the bit. The reward does not weigh the push by
    |u|: a weak push the right way pays as a full one. ``info`` carries every term under
    ``"reward_<term>"``; they sum to the reward.

    ## Starting State

    The discrete env's: at rest at the valley bottom, (x, v) = (-pi/6, 0);
    ``reset(options={"x": x0, "v": v0})`` or ``{"low": lo, "high": hi}`` (``envs.starts``).

    ## Episode End

    Termination: x >= 0.5 (``info["rescued"]``). Truncation: the registration's time limit,
    1000 decisions (``gymnasium.make(..., max_episode_steps=N)``).

    ## Arguments

    ``gymnasium.make("selfrescue_mj/PaperMountainCarContinuous-v0", reward="continuous",
    force=0.001, gravity=0.0025, randomize=None)``: the discrete env's options, with the same
    ranges and checks (``PaperMountainCarEnv.OPTIONS``); ``force`` is the change of v per step
    at u = 1. ``reward`` is a name in ``envs.continuous.REWARDS``.

    ## Version History

    * v0: first version, on PaperMountainCar-v0's physics.
    """

