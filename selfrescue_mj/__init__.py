"""selfrescue_mj: a robot stuck in a pit learns to rock itself out (Wang et al. 2009), on equation (1) and on MuJoCo."""

import gymnasium

from selfrescue_mj.core.terrain import V0_TRENCH_HALF_WIDTH
from selfrescue_mj.envs import PAPER_CONTINUOUS_ID, PAPER_ENV_ID, ROVER_CONTINUOUS_ID, ROVER_ENV_ID, ROVER_V0_ID

__version__ = "0.1.0"

MAX_EPISODE_STEPS = 1000
"""The paper's step cap for one trial; ``gymnasium.make(..., max_episode_steps=N)`` overrides it."""

_REGISTERED = (
    (PAPER_ENV_ID, "paper_mountain_car:PaperMountainCarEnv", {}),
    (ROVER_ENV_ID, "pit_escape:PitEscapeEnv", {}),
    # v0 as it was, for its saved runs and figures: the wider trench in which the rover could turn
    # sideways (terrain.TRENCH_HALF_WIDTH says why v1 narrowed it).
    (ROVER_V0_ID, "pit_escape:PitEscapeEnv", {"trench_half_width": V0_TRENCH_HALF_WIDTH}),
    # The continuous-throttle twins (issue 24): each discrete env with u in [-1, 1].
    (PAPER_CONTINUOUS_ID, "paper_mountain_car_continuous:PaperMountainCarContinuousEnv", {}),
    (ROVER_CONTINUOUS_ID, "pit_escape_continuous:PitEscapeContinuousEnv", {}),
)
"""Every env of the package: its id, its class under selfrescue_mj.envs, and the options it is registered with."""

for _env_id, _entry_point, _kwargs in _REGISTERED:
    gymnasium.register(id=_env_id, entry_point=f"selfrescue_mj.envs.{_entry_point}", max_episode_steps=MAX_EPISODE_STEPS, kwargs=_kwargs)
del _env_id, _entry_point, _kwargs
