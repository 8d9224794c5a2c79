"""The envs: the paper's mountain car (equation 1) and the MuJoCo rover in the pit, and what they share."""

PAPER_ENV_ID = "selfrescue_mj/PaperMountainCar-v0"
"""Gymnasium id of the paper's model, ``envs.paper_mountain_car.PaperMountainCarEnv``."""
ROVER_ENV_ID = "selfrescue_mj/PitEscape-v1"
"""Gymnasium id of the MuJoCo rover in the pit, ``envs.pit_escape.PitEscapeEnv``."""
ROVER_V0_ID = "selfrescue_mj/PitEscape-v0"
"""The rover's first version, kept for its saved runs: a wider trench, in which it could turn sideways."""
ENV_IDS = (ROVER_ENV_ID, PAPER_ENV_ID, ROVER_V0_ID)
"""The envs the paper's learner runs on: each has ``paper_state()`` and takes ``reward=``."""
SHORT_NAMES = {"paper": PAPER_ENV_ID, "rover": ROVER_ENV_ID}
"""The two envs the studies compare, by the short names their folders, figures and pages use."""

# The continuous-throttle twins (issue 24): each is its discrete env with the action u in [-1, 1].
PAPER_CONTINUOUS_ID = "selfrescue_mj/PaperMountainCarContinuous-v0"
"""Gymnasium id of the paper's model with a continuous throttle, ``envs.paper_mountain_car_continuous``."""
ROVER_CONTINUOUS_ID = "selfrescue_mj/PitEscapeContinuous-v1"
"""Gymnasium id of the rover with a continuous throttle, ``envs.pit_escape_continuous``."""
CONTINUOUS_ENV_IDS = (ROVER_CONTINUOUS_ID, PAPER_CONTINUOUS_ID)
"""The envs whose action is a throttle u in [-1, 1] (``Box(-1, 1, (1,))``): for SAC, TD3 and PPO."""
CONTINUOUS_TWINS = {ROVER_ENV_ID: ROVER_CONTINUOUS_ID, PAPER_ENV_ID: PAPER_CONTINUOUS_ID}
"""Each discrete env's continuous twin: the same physics, options and rewards."""
