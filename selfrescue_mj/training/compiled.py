"""The paper model's learner compiled with numba: ``training.train`` on the paper's car, to the bit, with no Python per step.

An experiment engine runs thousands of short trainings (Fig. 4 of the paper: trials to the first
escape over seeds and settings); ``train()`` spends its time in Python's per-step overhead.
``train_runs`` runs the same trainings in one compiled loop per run and returns what ``train()``
writes: the per-trial steps, escapes and returns of metrics.csv, the final table and the
learner's generator state.

Nothing of the model is written here. The kernel calls the project's own functions
(``dynamics.paper_step``, the term functions of ``rewards.REWARDS``, and through them
``terrain.slope``, ``terrain.height``, ``rewards.mechanical_energy``), compiled as they are:
``_compiled`` njit-compiles a copy of a function whose globals are a copy of its module's, in
which every project function it names is replaced by its own compiled copy, recursively. The
originals stay plain Python, so the envs keep calling them uncompiled and numba stays optional;
no project module needs a decorator or a numba import. This works because those functions use
floats and ``math`` only and call each other by bare names (``from ... import``); a project
function reached through a module attribute would fail to compile, loudly. The one piece of
code generated here is ``_reward_total``: the terms of each reward summed in their order from
0.0, exactly as ``rewards.Reward.__call__`` sums them, one branch per reward, so any reward of
``REWARDS``, whatever its number of terms, is one compiled call.

The kernel also restates three small things the env chain does per step, because the objects
that do them (the env, ``PaperGrid.cell``, ``QLearner``) are Python objects: the start at the
valley bottom at rest, the cell of a state (the float32 rounding of x and v, then the float32
edges at or below it, which is how ``PaperGrid`` and Gymnasium's ``DiscretizeObservation`` place
it), and ``QLearner``'s epsilon-greedy choice, tie-breaking and update, draw for draw on the
same ``np.random.Generator`` (numba reproduces numpy's ``random()`` and ``integers(0, k)``
streams and advances the generator passed in). tests/test_fast.py checks every run against
``train()`` itself, to the last bit of the table, with and without exploration.

Compilation is cached on disk across processes, in ``cache_dir(key)``: the user's cache directory
(``NUMBA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME`` or ``~/.cache``) under
``selfrescue_mj/numba/<key>``, so an installed, read-only package still caches. Numba's own
cache checks only the source file of the cached function itself, not of the functions it
calls; the key (``cache_key``) hashes every compiled function's source file and the value of
every constant it freezes (such as ``GRAVITY`` and ``THROTTLE``), so any change to them lands
in a new directory and old compiled code is never used.

Speed, measured on the 2-core machine this was written on: 40 to 60 ns a step, 17 to 25 million
steps a second, about 100 times ``train()`` (160 to 190 thousand). The floor is ``paper_step``'s
own chain, since each step's cosine waits for the x of the step before: 29 ns a step with a fixed
policy and no learning. Compiling takes 2.5 s once; a later process loads the kernel in 0.15 s
(plus 0.15 s to import numba). 1,610 Fig.-4-like runs (100 trials of at most 1000 steps, ended
at the first escape) take 4.5 s in a fresh process with an empty cache, 2.3 s with a full one.

Without numba (``available()`` False, or ``compiled=False``) ``train_runs`` runs the project's
own loop, ``training.learn`` (``train()``'s trials on ``config.make_env()`` with a ``QLearner``,
without its files): slower, with the same results.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
import tempfile
import types
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from selfrescue_mj.core.dynamics import paper_step
from selfrescue_mj.core.grid import PaperGrid
from selfrescue_mj.core.rewards import REWARDS
from selfrescue_mj.core.terrain import X_BOTTOM, X_GOAL
from selfrescue_mj.envs import PAPER_ENV_ID
from selfrescue_mj.envs.actions import THROTTLE
from selfrescue_mj.learners.q_learning import QLearner
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.training.run import learn

N_ACTIONS = len(THROTTLE)
"""Actions per state, the Q-table's columns: a constant of the compiled code, so its loops unroll."""
PROJECT_PACKAGE = __name__.split(".")[0]
"""Functions of modules in this package are compiled along with the kernel; others (``math``) numba knows."""
JIT_OPTIONS = {"nogil": True, "error_model": "numpy"}
"""numba.njit options of every compiled function. ``nogil``: runs may go on threads side by side.
``error_model="numpy"``: no zero-division checks, whose branches cost a sixth of a step. The two
models differ only on a zero divisor (Python's raises, numpy's gives inf or nan), and the compiled
functions never divide by zero (``height``'s 3, ``ENERGY_GAP``, ``_bin``'s guarded spacing)."""
CACHE_SUBDIR = ("selfrescue_mj", "numba")
"""Where under the user's cache directory the compiled kernels live, one folder per cache key."""


# --- the kernel ------------------------------------------------------------------------------
def _reward_source(rewards) -> tuple[str, dict[str, Callable]]:
    """The source of ``_reward_total`` over ``rewards`` (name -> Reward) and the term functions it names.

    One branch per reward, by its position in ``rewards``; each adds the reward's terms in order
    to 0.0, as ``Reward.__call__`` does, so the sums agree to the bit (0.0 + -0.0 included).
    """
    lines = ["def _reward_total(reward_id, x, v, u, x_next, v_next):", "    total = 0.0"]
    terms = {}
    for reward_id, reward in enumerate(rewards.values()):
        lines.append(f"    {'if' if reward_id == 0 else 'elif'} reward_id == {reward_id}:  # {reward.name}")
        for position, (_, term) in enumerate(reward.terms):
            name = f"_term_{reward_id}_{position}"
            terms[name] = term
            lines.append(f"        total += {name}(x, v, u, x_next, v_next)")
    lines.append("    return total")
    return "\n".join(lines) + "\n", terms


def _make_reward_total(rewards) -> Callable[[int, float, float, int, float, float], float]:
    """``_reward_total(reward_id, x, v, u, x_next, v_next)``: the reward numbered ``reward_id`` in
    ``rewards`` on one transition, as a plain function of this module (so ``_compiled`` compiles it)."""
    source, terms = _reward_source(rewards)
    namespace = {"__name__": __name__, **terms}
    exec(compile(source, __file__, "exec"), namespace)  # named after this file: its source generates it
    function = namespace["_reward_total"]
    function.__doc__ = "The reward numbered ``reward_id`` in REWARDS on one transition (generated by _reward_source)."
    return function


_reward_total = _make_reward_total(REWARDS)
REWARD_IDS = {name: reward_id for reward_id, name in enumerate(REWARDS)}
"""The kernel's number of each reward: its position in REWARDS."""


def _bin(value, edges):
    """The number of ``edges`` (sorted float32) at or below float32(value): np.digitize's index.

    A guess from the edges' even spacing, then corrected by comparing with the edges themselves,
    so the answer is exact whatever the guess. Not a binary search (np.searchsorted): each of its
    branches is a coin toss, and the mispredictions cost a sixth of a step.
    """
    value = np.float32(value)
    m = edges.size
    i = 0
    if m > 1:
        i = min(max(int((value - edges[0]) * ((m - 1) / (edges[m - 1] - edges[0]))) + 1, 0), m)
    while i < m and edges[i] <= value:
        i += 1
    while i > 0 and edges[i - 1] > value:
        i -= 1
    return i


def _cell(x, v, x_edges, v_edges):
    """PaperGrid's cell of (x, v): ``ix * nv + iv`` from PaperGrid.edges."""
    return _bin(x, x_edges) * (v_edges.size + 1) + _bin(v, v_edges)


def _row_max(q, state):
    """max(row) as Python takes it: the first value no later one exceeds."""
    best = q[state, 0]
    for action in range(1, N_ACTIONS):
        if q[state, action] > best:
            best = q[state, action]
    return best


def _greedy(q, state, rng):
    """QLearner.greedy: the first best action if it is the only one, else ``ties[rng.integers(len(ties))]``.

    The common case (one best action) is found without branching on the values (the compiler
    makes conditional moves of it): the action is on every step's critical path, and a branch
    mispredicted there cost a sixth of a step.
    """
    best = _row_max(q, state)
    choice = 0
    ties = 0
    for action in range(N_ACTIONS - 1, -1, -1):
        is_best = q[state, action] == best
        choice = action if is_best else choice
        ties += is_best
    if ties > 1:  # only a real tie draws from the generator
        pick = rng.integers(0, ties)
        for action in range(N_ACTIONS):
            if q[state, action] == best:
                if pick == 0:
                    return action
                pick -= 1
    return choice


def _act(q, state, epsilon, rng):
    """QLearner.act: uniform over all actions with probability epsilon (drawn only if epsilon > 0), else greedy."""
    if epsilon > 0.0 and rng.random() < epsilon:
        return rng.integers(0, N_ACTIONS)
    return _greedy(q, state, rng)


def _train(reward_id, x_edges, v_edges, alpha, gamma, epsilon, q, max_steps, stop_at_first_escape, rng, steps, escaped, returns):
    """Trials of run_episode(learn=True) from the valley bottom at rest, updating ``q`` in place and
    filling ``steps``, ``escaped`` and ``returns``, one entry a trial, until they are full or (with
    ``stop_at_first_escape``) a trial escapes. Returns the number of trials run."""
    for trial in range(steps.size):
        x, v = X_BOTTOM, 0.0
        state = _cell(x, v, x_edges, v_edges)
        ret = 0.0
        taken = 0
        terminated = False
        while taken < max_steps:
            action = _act(q, state, epsilon, rng)
            u = THROTTLE[action]
            x_next, v_next = paper_step(x, v, u)
            reward = _reward_total(reward_id, x, v, u, x_next, v_next)
            terminated = x_next >= X_GOAL
            next_state = _cell(x_next, v_next, x_edges, v_edges)
            # QLearner.update: no bootstrap on termination, bootstrap on truncation.
            target = reward if terminated else reward + gamma * _row_max(q, next_state)
            q[state, action] = (1.0 - alpha) * q[state, action] + alpha * target
            taken += 1
            ret += reward
            x, v, state = x_next, v_next, next_state
            if terminated:
                break
        steps[trial] = taken
        escaped[trial] = terminated
        returns[trial] = ret
        if terminated and stop_at_first_escape:
            return trial + 1
    return steps.size


# --- compiling and caching -------------------------------------------------------------------
def _is_project_function(value) -> bool:
    return inspect.isfunction(value) and (value.__module__ or "").split(".")[0] == PROJECT_PACKAGE


def _referenced(func) -> dict[str, object]:
    """The globals ``func`` names (bare names of its code, its nested code included), by name."""
    names, codes = set(), [func.__code__]
    while codes:
        code = codes.pop()
        names.update(code.co_names)
        codes.extend(c for c in code.co_consts if isinstance(c, types.CodeType))
    return {name: func.__globals__[name] for name in sorted(names) if name in func.__globals__}


def dependencies(func) -> tuple[Callable, ...]:
    """``func`` and every project function it calls by a bare name, transitively, each once."""
    found, pending = {}, [func]
    while pending:
        f = pending.pop()
        if f not in found:
            found[f] = None
            pending.extend(value for value in _referenced(f).values() if _is_project_function(value))
    return tuple(found)


def cache_key(functions: Iterable[Callable]) -> str:
    """A hash of everything compiled code of ``functions`` depends on: numba's and numpy's versions,
    the bytes of each function's source file, and the repr of every non-function global each one
    names (numba freezes those values into the compiled code, wherever they were defined)."""
    import numba

    digest = hashlib.sha256(f"numba {numba.__version__} numpy {np.__version__}".encode())
    functions = sorted(functions, key=lambda f: (f.__module__, f.__qualname__))
    for path in sorted({f.__code__.co_filename for f in functions}):
        digest.update(f"\0file {Path(path).name}\0".encode() + Path(path).read_bytes())
    for f in functions:
        constants = {name: value for name, value in _referenced(f).items() if not callable(value) and not inspect.ismodule(value)}
        digest.update(f"\0{f.__module__}.{f.__qualname__} {constants!r}".encode())
    return digest.hexdigest()[:16]


def cache_dir(key: str) -> Path:
    """The folder of compiled code for ``key``: under NUMBA_CACHE_DIR if the user set it, else under
    $XDG_CACHE_HOME or ~/.cache, never inside the package (which may be installed read-only)."""
    root = os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(root).joinpath(*CACHE_SUBDIR, key)


@functools.cache
def _cache_class(path: Path, key: str):
    """A numba FunctionCache that stores in ``path`` and takes ``key`` as the source's stamp.

    Numba chooses a cache folder with its locator classes; this one always answers ``path`` (the
    folder is already keyed by every source involved, so the stamp need not look at any file).
    numba.core.caching is numba's internal API, stable within the pinned minor version.
    """
    from numba.core.caching import CompileResultCacheImpl, FunctionCache, _CacheLocator

    class Locator(_CacheLocator):
        def __init__(self, py_func):
            self._lineno = py_func.__code__.co_firstlineno

        def get_cache_path(self):
            return str(path)

        def get_source_stamp(self):
            return key

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            return cls(py_func)

    class Impl(CompileResultCacheImpl):
        _locator_classes = [Locator]

    class Cache(FunctionCache):
        _impl_class = Impl

    return Cache


@functools.cache
def _compiled(func, entry: bool = False):
    """The numba dispatcher of a copy of ``func`` whose project functions are compiled copies too.

    Memoised, so each function compiles once per process however many callers name it. Callees
    are inlined into their callers (numba's ``inline="always"``: LLVM alone left the policy's
    calls out of line, a fifth of a step). An ``entry`` point, the kernel, keeps its compiled
    code on disk in ``cache_dir(cache_key(...))``, which holds the code of everything it calls.
    """
    import numba

    namespace = dict(func.__globals__)
    for name, value in _referenced(func).items():
        if _is_project_function(value):
            namespace[name] = _compiled(value)
    copy = types.FunctionType(func.__code__, namespace, func.__name__, func.__defaults__, func.__closure__)
    copy.__qualname__, copy.__module__, copy.__doc__ = func.__qualname__, func.__module__, func.__doc__
    dispatcher = numba.njit(**JIT_OPTIONS, inline="never" if entry else "always")(copy)
    if entry:
        key = cache_key(dependencies(func))
        path = cache_dir(key)
        try:
            path.mkdir(parents=True, exist_ok=True)
            tempfile.TemporaryFile(dir=path).close()  # numba would raise at the first save, not here
            dispatcher._cache = _cache_class(path, key)(dispatcher.py_func)  # what enable_caching() does, in our folder
        except OSError as err:
            warnings.warn(f"compiling without a disk cache: {path} is not writable ({err})", RuntimeWarning, stacklevel=2)
    return dispatcher


@functools.cache
def available() -> bool:
    """Whether numba imports here (it is the optional extra ``fast``).

    Importing checks numba's numpy and llvmlite; compiling a probe would cost a quarter of a
    second of every process, and a failing compiler raises at the first run anyway.
    """
    try:
        import numba  # noqa: F401
    except Exception:  # ImportError, or numba refusing this numpy: use the plain path
        return False
    return True


# --- runs ------------------------------------------------------------------------------------
@dataclass
class FastResult:
    """One training run: what ``train()`` would write to metrics.csv and q_table.npz."""

    config: TrainConfig
    steps: np.ndarray
    """int64, decisions per trial actually run (shorter than config.episodes after an early stop)."""
    escaped: np.ndarray
    """bool per trial: whether it ended at the goal."""
    returns: np.ndarray
    """float64 per trial: the sum of its rewards in step order."""
    q: np.ndarray
    """The final Q-table, (grid.n, 3) float64."""
    rng_state: dict
    """The learner generator's ``bit_generator.state`` after the run."""

    @property
    def first_escape(self) -> int | None:
        """The 1-based trial of the first escape, or None."""
        hits = np.flatnonzero(self.escaped)
        return int(hits[0]) + 1 if hits.size else None

    def learner(self) -> QLearner:
        """A QLearner holding the table and the generator as the run left them, to evaluate or continue."""
        rng = np.random.default_rng()
        rng.bit_generator.state = self.rng_state
        learner = QLearner(self.q.shape[0], self.q.shape[1], self.config.learning(), rng)
        learner.q = self.q
        return learner


@functools.lru_cache(maxsize=64)
def _edges(bins: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """PaperGrid's float32 interior edges for ``bins``, built once per grid (made read-only: shared)."""
    edges = tuple(np.ascontiguousarray(e, dtype=np.float32) for e in PaperGrid(bins).edges)
    for e in edges:
        e.flags.writeable = False
    return edges


def _run_compiled(config: TrainConfig, stop_at_first_escape: bool) -> FastResult:
    kernel = _compiled(_train, entry=True)
    x_edges, v_edges = _edges(config.bins)
    q = np.full(((x_edges.size + 1) * (v_edges.size + 1), N_ACTIONS), float(config.q_init))
    steps = np.zeros(config.episodes, dtype=np.int64)
    escaped = np.zeros(config.episodes, dtype=np.bool_)
    returns = np.zeros(config.episodes, dtype=np.float64)
    rng = np.random.default_rng(config.seed)
    done = kernel(REWARD_IDS[config.reward], x_edges, v_edges, float(config.alpha), float(config.gamma), float(config.epsilon),
                  q, config.max_steps, stop_at_first_escape, rng, steps, escaped, returns)
    return FastResult(config, steps[:done].copy(), escaped[:done].copy(), returns[:done].copy(), q, rng.bit_generator.state)


def _run_python(config: TrainConfig, stop_at_first_escape: bool) -> FastResult:
    """``training.learn``: train()'s own loop without its files, the reference the kernel must match."""
    learner, rows, _ = learn(config, until_first_escape=stop_at_first_escape)
    return FastResult(
        config,
        np.array([row["steps"] for row in rows], dtype=np.int64),
        np.array([row["escaped"] for row in rows], dtype=np.bool_),
        np.array([row["return"] for row in rows], dtype=np.float64),
        learner.q,
        learner.rng.bit_generator.state,
    )


def train_runs(configs: Sequence[TrainConfig], *, stop_at_first_escape: bool = False, compiled: bool | None = None) -> list[FastResult]:
    """Train each config on its own, exactly as ``training.train(config, ...)`` would, without files.

    Only the paper's env (PAPER_ENV_ID) is accepted: the kernel is equation (1). With
    ``stop_at_first_escape`` a run ends after the trial of its first escape. ``compiled``: None
    uses numba when ``available()``, True requires it, False runs the plain-Python loop.
    """
    configs = list(configs)
    for config in configs:
        if config.env_id != PAPER_ENV_ID:
            raise ValueError(f"fast.train_runs runs only {PAPER_ENV_ID}, not {config.env_id}")
        if config.learner != "q_learning":
            raise ValueError(f"fast.train_runs runs only tabular Q-learning, not {config.learner}")
        if config.env_kwargs:
            raise ValueError(f"fast.train_runs runs equation (1) with the paper's constants, not {config.env_kwargs}")
        if config.select_every:
            raise ValueError("fast.train_runs keeps the last table; a select_every run trains in training.learn")
    if compiled is None:
        compiled = available()
    elif compiled and not available():
        raise RuntimeError("compiled=True needs numba (pip install 'selfrescue_mj[fast]')")
    run = _run_compiled if compiled else _run_python
    return [run(config, stop_at_first_escape) for config in configs]
