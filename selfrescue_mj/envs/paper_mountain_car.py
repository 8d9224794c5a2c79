"""The paper's abstract robot: Sutton & Barto's mountain car, equation (1) of Wang et al. (2009)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from selfrescue_mj.core.dynamics import paper_step
from selfrescue_mj.core.rewards import get_reward
from selfrescue_mj.core.terrain import FORCE, GRAVITY, V_MAX, X_GOAL, X_MIN, along, decision_period, height
from selfrescue_mj.envs import randomize
from selfrescue_mj.envs.actions import THROTTLE, throttle
from selfrescue_mj.envs.starts import start_state

PHYSICS_OPTIONS = {
    "force": ((0.0, 0.005), FORCE, "PaperMountainCar: the motor's change of v per step at full throttle"),
    "gravity": ((0.0005, 0.01), GRAVITY, "PaperMountainCar: gravity's change of v per step per unit of slope"),
}
"""Equation (1)'s two constants as options: (closed range, default, help)."""


FRAME = (400, 600)
"""Height and width of a rendered frame, in pixels: Gymnasium's MountainCar's."""
_SKY, _HILL, _CAR, _FLAG = (255, 255, 255), (40, 40, 40), (200, 30, 30), (30, 140, 30)


def draw_frame(x: float) -> np.ndarray:
    """The hill height(x) over [X_MIN, X_GOAL + 0.1], the goal's flag and the car, a disc on the
    hill at ``x``: one frame as an RGB array of shape FRAME + (3,)."""
    rows, cols = FRAME
    low, high = X_MIN, X_GOAL + 0.1

    def column(value):
        return (value - low) / (high - low) * (cols - 1)

    def row(h):  # the hill's heights, [-1/3, 1/3], with a margin above and below
        return (1.0 - (h + 0.45) / 0.9) * (rows - 1)

    frame = np.full((rows, cols, 3), _SKY, dtype=np.uint8)
    hill = np.rint(row(along(height, low + (high - low) * np.arange(cols) / (cols - 1)))).astype(int)
    for thickness in range(3):
        frame[np.clip(hill + thickness, 0, rows - 1), np.arange(cols)] = _HILL
    flag, top = round(column(X_GOAL)), round(row(height(X_GOAL)))
    frame[max(top - 40, 0):top, flag] = _FLAG
    frame[max(top - 40, 0):max(top - 28, 0), flag:flag + 18] = _FLAG
    r, c = np.mgrid[0:rows, 0:cols]
    frame[(r - (row(height(x)) - 10)) ** 2 + (c - column(x)) ** 2 <= 9 ** 2] = _CAR
    return frame


class PaperMountainCarEnv(gym.Env):
    """
    ## Description

    The robot of Wang et al. (2009), "Reactive self-rescue control for autonomous mobile robot
    based on reinforcement learning": a car at the bottom of a cosine valley whose motor is too
    weak to drive straight out. It is Sutton & Barto's mountain car with their boundary
    semantics, which the paper uses: equation (1), per decision,

        v[t+1] = clip(v[t] + 0.001 * u[t] - 0.0025 * cos(3 x[t]), -0.07, 0.07)
        x[t+1] = clip(x[t] + v[t+1], -1.2, 0.5)
        v[t+1] = 0 if x[t+1] == -1.2                       (an inelastic wall)

    with u = action - 1. The terrain implied is height(x) = sin(3x)/3 (``terrain.height``): the
    bottom at x = -pi/6, the right crest at pi/6. The motor supplies 0.4 of the gravity term, so
    the car must rock back and forth to escape.

    Gymnasium's ``MountainCar-v0`` has the same update but a right bound of 0.6, a goal test
    ``x >= 0.5 and v >= 0`` and resets v at the left bound only when negative; the two agree
    wherever x stays inside (-1.2, 0.5). The step is ``selfrescue_mj.core.dynamics.paper_step``; the
    constants live in ``selfrescue_mj.core.terrain``.

    ## Action Space

    ``Discrete(3)``, Gymnasium's MountainCar order:

    | Num | Action     | u  |
    |-----|------------|----|
    | 0   | push left  | -1 |
    | 1   | coast      | 0  |
    | 2   | push right | +1 |

    Anything else (another number, a float, a bool, a string) raises ValueError naming it.

    ## Observation Space

    ``Box([-1.2, -0.07], [0.5, 0.07], (2,), float32)``: the paper's state. (There is no MJCF
    model; the names are those of ``paper_state()``.)

    | Num | Observation                        | Min   | Max  | Unit            |
    |-----|------------------------------------|-------|------|-----------------|
    | 0   | x, position along the valley       | -1.2  | 0.5  | paper units     |
    | 1   | v, velocity                        | -0.07 | 0.07 | units per step  |

    ## Rewards

    ``reward="standard"`` (equation 3): -1 per step, 0 on the step that reaches x >= 0.5.
    ``reward="heuristic"`` (equation 4): +2 when the push goes along the displacement and
    v >= 0, +1 when it does and v < 0, -1 otherwise (coasting included). Beyond the paper,
    ``reward="energy"``: the standard reward plus the gain in mechanical energy, a
    potential-based shaping (``rewards.energy_term``); ``reward="energy_progress"``: that plus
    progress in x toward the goal (``rewards.progress_term``). All are computed by
    ``selfrescue_mj.core.rewards`` on the transition ``(x, v, u, x_next, v_next)``; ``info`` carries
    each term under ``"reward_<term>"``.

    ## Starting State

    At rest at the valley bottom, (x, v) = (-pi/6, 0), the paper's S. ``reset(options=...)``
    takes ``{"x": x0, "v": v0}`` for a given start or ``{"low": lo, "high": hi}`` for x uniform in
    [lo, hi) at rest (Gymnasium's starts are ``low=-0.6, high=-0.4``); see ``envs.starts``. Each
    value is a finite real number (a Python or numpy int or float, or a 0-d array); a string, a
    bool, None or NaN raises ValueError naming the option.

    ## Episode End

    Termination: x >= 0.5 (the goal G; ``info["rescued"]`` is True). Truncation: the time limit
    of the registration, 1000 decisions by default (``gymnasium.make(..., max_episode_steps=N)``).

    ## Arguments

    ``gymnasium.make("selfrescue_mj/PaperMountainCar-v0", reward="standard", force=0.001,
    gravity=0.0025)``; ``reward`` is a name in ``selfrescue_mj.core.rewards.REWARDS``, anything else
    raises ValueError listing them. ``force`` (in [0, 0.005]) and ``gravity`` (in [0.0005,
    0.01]) are equation (1)'s constants, the motor's and gravity's change of v per step; the
    motor drives straight out from the bottom when force / gravity exceeds the largest mean
    grade over x from the bottom, 0.725 (``terrain.straight_out_thrust(paper=True)``: its work
    is force times the distance in x), and that ratio is the rover's thrust_to_weight. The rewards keep the paper's constants (``energy`` measures the potential
    with gravity 0.0025), and the compiled training kernel runs only the defaults.
    ``randomize="force=LOW:HIGH,gravity=LOW:HIGH"`` (or a mapping ``{name: (low, high)}``, each
    range a pair of finite numbers, each name once) draws them anew at every
    reset from the env's generator; ``info["physics"]`` of the reset says what was drawn.
    ``render_mode="rgb_array"`` makes ``render()`` return the hill and the car, 600 x 400, as
    Gymnasium's MountainCar frames them (``draw_frame``, numpy only: no pygame); SB3's
    ``make_vec_env`` asks for it by default. Rendering changes nothing of the dynamics.

    ## Version History

    * v0: first version (``force`` and ``gravity`` added as options, their defaults unchanged).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}
    _throttle = staticmethod(throttle)
    """The throttle u of an action (ValueError unless it is 0, 1 or 2): the continuous twin's
    (``paper_mountain_car_continuous``) reads a u in [-1, 1] instead, and shares the rest."""
    _get_reward = staticmethod(get_reward)
    """The reward of a name: the continuous twin's also knows Gymnasium's continuous reward."""

    def __init__(self, reward: str = "standard", render_mode: str | None = None, **physics):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"PaperMountainCar-v0 renders only rgb_array, got render_mode={render_mode!r}")
        checked = self.check_options(physics)
        self.nominal = {"force": checked.get("force", FORCE), "gravity": checked.get("gravity", GRAVITY)}
        self.ranges: dict[str, list[float]] = checked.get("randomize", {})
        """What ``randomize`` draws at each reset: option -> [low, high]."""
        self.force, self.gravity = self.nominal["force"], self.nominal["gravity"]
        self._drawn: dict[str, float] = {}
        self.reward_name = reward
        self._reward = self._get_reward(reward)
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(len(THROTTLE))
        self.observation_space = spaces.Box(
            np.array([X_MIN, -V_MAX], dtype=np.float32), np.array([X_GOAL, V_MAX], dtype=np.float32), dtype=np.float32
        )
        self._x, self._v = 0.0, 0.0
        # Seconds per step, as for the rover at the default scale, so time axes of both envs compare.
        self.dt = decision_period()

    def paper_state(self) -> tuple[float, float]:
        """The current (x, v) in paper units."""
        return self._x, self._v

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``, the hill and the car as Gymnasium's MountainCar frames
        them (600 x 400 RGB, uint8), drawn with numpy alone; else None."""
        if self.render_mode is None:
            return None
        return draw_frame(self._x)

    def sensed_state(self) -> tuple[float, float]:
        """What the learner observes: the state itself (the model has no sensors to be noisy)."""
        return self._x, self._v

    OPTIONS = {
        **{name: (float, default, f"{text}, in [{low:g}, {high:g}]") for name, ((low, high), default, text) in PHYSICS_OPTIONS.items()},
        "randomize": (randomize.ranges, None, f"{randomize.RANDOMIZE_HELP}; PaperMountainCar draws {', '.join(PHYSICS_OPTIONS)}"),
    }
    """Keyword options for ``gymnasium.make`` beyond ``reward``: (type, default, help) by name."""

    @classmethod
    def check_options(cls, options) -> dict:
        """The env's keyword options, checked (ValueError naming an unknown one or a bad value)."""
        checked = randomize.parse("PaperMountainCar-v0", options, tuple(PHYSICS_OPTIONS), tuple(PHYSICS_OPTIONS))
        randomize.check_bounds(checked, {name: bounds for name, (bounds, _, _) in PHYSICS_OPTIONS.items()})
        return checked

    def step(self, action):
        reward, rescued, info = self.advance(action)
        return np.array((self._x, self._v), dtype=np.float32), reward, rescued, False, info

    def advance(self, action) -> tuple[float, bool, dict]:
        """One step without the observation: ``step``'s reward, termination and info (the training
        loop reads ``paper_state()``)."""
        x, v = self._x, self._v
        u = self._throttle(action)
        x_next, v_next = paper_step(x, v, u, self.force, self.gravity)
        self._x, self._v = x_next, v_next
        reward, terms = self._reward(x, v, u, x_next, v_next)
        rescued = x_next >= X_GOAL
        info = {**terms, "rescued": rescued}
        return reward, rescued, info

    def episode_physics(self) -> dict[str, float] | None:
        """What this episode's reset drew under ``randomize``, or None."""
        return dict(self._drawn) or None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._x, self._v = start_state(options, self.np_random)
        if self.ranges:
            self._drawn = randomize.draw(self.ranges, self.np_random)
            drawn = {**self.nominal, **self._drawn}
            self.force, self.gravity = drawn["force"], drawn["gravity"]
        return np.array((self._x, self._v), dtype=np.float32), {"physics": self._drawn} if self._drawn else {}
