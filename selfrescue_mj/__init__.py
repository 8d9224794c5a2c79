"""selfrescue_mj: a robot stuck in a pit learns to rock itself out (Wang et al. 2009), on equation (1) and on MuJoCo."""

import gymnasium

from selfrescue_mj.core.terrain import V0_TRENCH_HALF_WIDTH
from selfrescue_mj.envs import PAPER_CONTINUOUS_ID, PAPER_ENV_ID, ROVER_CONTINUOUS_ID, ROVER_ENV_ID, ROVER_V0_ID

__version__ = "0.1.0"

MAX_EPISODE_STEPS = 1000
"""The paper's step cap for one trial; ``gymnasium.make(..., max_episode_steps=N)`` overrides it."""

gymnasium.register(
    id=PAPER_ENV_ID,
    entry_point="selfrescue_mj.envs.paper_mountain_car:PaperMountainCarEnv",
    max_episode_steps=MAX_EPISODE_STEPS,
)
gymnasium.register(
    id=ROVER_ENV_ID,
    entry_point="selfrescue_mj.envs.pit_escape:PitEscapeEnv",
    max_episode_steps=MAX_EPISODE_STEPS,
)
# v0 as it was, for its saved runs and figures: the wider trench in which the rover could turn
# sideways (terrain.TRENCH_HALF_WIDTH says why v1 narrowed it).
gymnasium.register(
    id=ROVER_V0_ID,
    entry_point="selfrescue_mj.envs.pit_escape:PitEscapeEnv",
    max_episode_steps=MAX_EPISODE_STEPS,
    kwargs={"trench_half_width": V0_TRENCH_HALF_WIDTH},
)
# The continuous-throttle twins (issue 24): each discrete env with u in [-1, 1], its time limit.
gymnasium.register(
    id=PAPER_CONTINUOUS_ID,
    entry_point="selfrescue_mj.envs.paper_mountain_car_continuous:PaperMountainCarContinuousEnv",
    max_episode_steps=MAX_EPISODE_STEPS,
)
gymnasium.register(
    id=ROVER_CONTINUOUS_ID,
    entry_point="selfrescue_mj.envs.pit_escape_continuous:PitEscapeContinuousEnv",
    max_episode_steps=MAX_EPISODE_STEPS,
)
