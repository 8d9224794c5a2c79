"""One trial of a policy on the paper's grid, learning or greedy: the loop that training, evaluation and replay share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym

from selfrescue_mj.core.grid import PaperGrid
from selfrescue_mj.core.trajectory import TrajectoryRecorder


@dataclass
class EpisodeResult:
    steps: int
    """Decisions taken."""
    escaped: bool
    """Whether the trial ended in a rescue (x >= 0.5)."""
    ret: float
    """Sum of the rewards."""
    failure: str | None = None
    """The env's failure that ended it (the rover: "flipped", "off_terrain"), if any."""


def describe_outcome(steps: int, escaped: bool, failure: str | None = None) -> str:
    """How a trial ended, in words: the one phrasing of an outcome the logs and replays print."""
    if escaped:
        return f"escaped in {steps} steps"
    if failure:
        return f"failed ({failure}) after {steps} steps"
    return f"did not escape in {steps} steps"


class Policy(Protocol):
    """What the loop asks of a policy; ``QLearner`` and ``sarsa.SarsaLambda`` are ones.

    ``act``, ``learn`` and ``begin_episode`` only when learning. ``learn`` does the learner's
    update for one transition and returns the action it has chosen for the next state (Sarsa
    chooses it to update with) or None (Q-learning: the loop then asks ``act``). A policy with
    ``observe(x, v)`` acts on its own view of the state (tile coding's active tiles), one with
    ``observe_env(env)`` on what it reads of the unwrapped env (``baselines.DeepPolicy`` on the
    rover's full observation); without either, on the grid's cell.
    """

    def greedy(self, state) -> int: ...

    def act(self, state) -> int: ...

    def learn(self, state, action: int, reward: float, next_state, terminated: bool) -> int | None: ...


def run_episode(
    env: gym.Env,
    grid: PaperGrid,
    policy: Policy,
    *,
    max_steps: int,
    learn: bool,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    recorder: TrajectoryRecorder | None = None,
) -> EpisodeResult:
    """One trial from ``env.reset(seed, options)``: the learner's own exploration and an update per
    step when ``learn``, else greedy without updates; ended by the env (termination) or after
    ``max_steps``.

    The state is the grid cell of the env's ``sensed_state()`` (its ``paper_state()`` with any
    sensor noise), as ``GridObservation(PaperState(env))``
    would observe it (or the policy's own ``observe`` of it). The loop drives the unwrapped env's ``advance`` (``step`` without building
    the observation, which the grid does not use) and counts the steps itself, as TimeLimit would:
    on the paper's car the wrapper chain costs more than the step. The update bootstraps on
    truncation and not on termination.
    """
    base = env.unwrapped
    base.reset(seed=seed, options=options)
    paper_state, advance = base.sensed_state, base.advance
    observe = getattr(policy, "observe", None) or grid.cell
    observe_env = getattr(policy, "observe_env", None)
    if observe_env is not None:  # a policy on the env's own observation (a network on the rover's 7 numbers)
        observe = lambda x, v: observe_env(base)
    if learn and hasattr(policy, "begin_episode"):
        policy.begin_episode()
    if recorder is not None:
        recorder.begin(base)
    state = observe(*paper_state())
    ret = 0.0
    info: dict[str, Any] = {}
    steps = 0
    chosen = None
    while steps < max_steps:
        if chosen is not None:
            action = chosen
        else:
            action = policy.act(state) if learn else policy.greedy(state)
        reward, terminated, info = advance(action)
        next_state = observe(*paper_state())
        chosen = policy.learn(state, action, reward, next_state, terminated) if learn else None
        if recorder is not None:
            recorder.record(base, action, reward, info)
        steps += 1
        ret += reward
        state = next_state
        if terminated:
            break
    return EpisodeResult(steps, bool(info.get("rescued", False)), ret, info.get("failure"))
