"""A sweep: grids over training options, times seeds, read from TOML or JSON (unknown keys named) or from the command line."""

from __future__ import annotations

import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from selfrescue_mj.training.config import ConfigError, TrainConfig, env_options
from selfrescue_mj.training.evaluation import MAX_STARTS

MAX_TASKS = 1_000_000
"""The most runs one sweep may hold: beyond it a typo, not an experiment."""
SPEC_KEYS = ("description", "base", "grid", "seeds", "first_seed", "stop_at_first_escape", "starts", "save_runs", "keep_trials", "probe",
             "view")
"""The keys a spec file may hold."""
FLAGS = ("stop_at_first_escape", "save_runs", "keep_trials", "probe")
"""The spec's true-or-false keys: a string such as "no" is true to Python, so only a bool will do."""
VIEW_KEYS = ("rows", "columns")
"""The keys of a spec's ``[view]``: the axes of the printed table (e.g. rows = "bins", columns = "epsilon")."""


def option_names() -> set[str]:
    """What a grid axis or a base entry may name: a TrainConfig field or an env option."""
    return {f.name for f in fields(TrainConfig)} - {"env_kwargs", "seed"} | set(env_options())


def _config(options: dict[str, Any]) -> TrainConfig:
    """A TrainConfig from flat options: env options go into env_kwargs, ``bins = n`` is n x n."""
    env_names = set(env_options())
    values = {key: value for key, value in options.items() if key not in env_names}
    env_kwargs = {key: value for key, value in options.items() if key in env_names}
    if env_kwargs:
        values["env_kwargs"] = env_kwargs
    if "bins" in values and isinstance(values["bins"], int):
        values["bins"] = (values["bins"], values["bins"])
    try:
        return TrainConfig(**values)
    except (OverflowError, TypeError) as err:  # bins = inf, a list where a number goes: one line, not a traceback
        raise ConfigError(f"the sweep's options {options} do not make a run: {err}") from None


@dataclass(frozen=True)
class Task:
    """One training run of a sweep and what to measure of it."""

    config: TrainConfig
    stop_at_first_escape: bool = False
    """End the run right after its first escape (Fig. 4 needs nothing more)."""
    starts: int = 0
    """Greedy evaluation from the bottom and this many spread starts after training (0: none)."""
    save_run: bool = False
    """Keep a run folder (config, metrics, table) under the sweep's runs/."""
    keep_trials: bool = False
    """Keep every trial's steps, escape and return in the sweep's trials.jsonl."""
    probe: bool = False
    """After every trial (the deep learners: at trial ends, every ``baselines.PROBE_EVERY`` steps at
    most) try the greedy policy from the bottom, until it escapes: the decisions trained until then."""
    key: str = field(init=False, compare=False)
    """A name for the task that only its content decides: the same task, the same key."""

    def __post_init__(self):
        content = {"config": self.config.to_json(), "stop_at_first_escape": self.stop_at_first_escape, "starts": self.starts}
        if self.probe:  # written only when set, so the tasks of earlier sweeps keep their keys
            content["probe"] = True
        object.__setattr__(self, "key", hashlib.sha1(json.dumps(content, sort_keys=True).encode()).hexdigest()[:16])


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the union of ``grid`` (each a product of option values) over ``base``, times seeds."""

    base: dict[str, Any] = field(default_factory=dict)
    """Options every run shares (TrainConfig fields or env options); the rest are TrainConfig's defaults."""
    grid: tuple[dict[str, tuple], ...] = ({},)
    """Each grid maps option names to the values to sweep; the sweep is the union of their products
    (a run that two grids share is run once)."""
    seeds: int = 20
    """Seeds per grid point."""
    first_seed: int = 0
    """Seeds run from this one (e.g. 100 for seeds held out from tuning)."""
    stop_at_first_escape: bool = False
    """Stop each run at its first escape (no evaluation then)."""
    starts: int = 0
    """Greedy evaluation starts per run, in the start range (0: no evaluation)."""
    save_runs: bool = False
    """Keep every run's folder (to evaluate or replay it later)."""
    keep_trials: bool = False
    """Keep every run's per-trial steps, escapes and returns (learning curves)."""
    probe: bool = False
    """Measure the decisions of training until each run's greedy policy first escapes from the bottom (``Task.probe``)."""
    description: str = ""
    view: dict[str, str] = field(default_factory=dict)
    """How to print the table: ``rows`` and ``columns`` name axes of the grid."""

    def __post_init__(self):
        names = option_names()
        for where, options in (("base", self.base), *((f"grid {i + 1}", g) for i, g in enumerate(self.grid))):
            unknown = set(options) - names
            if unknown:
                raise ConfigError(f"the sweep's {where} names unknown option(s) {sorted(unknown)}; options: {', '.join(sorted(names))}")
        grid = []
        for options in self.grid:
            axes = {}
            for name, values in options.items():
                values = tuple(values) if isinstance(values, (list, tuple)) else (values,)
                if not values:
                    raise ConfigError(f"the sweep's grid gives {name} no values")
                axes[name] = values
            grid.append(axes)
        object.__setattr__(self, "grid", tuple(grid) or ({},))
        for name in FLAGS:
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be true or false, got {getattr(self, name)!r}")
        for name in ("seeds", "first_seed", "starts"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < (1 if name == "seeds" else 0):
                raise ConfigError(f"{name} must be a whole number of at least {1 if name == 'seeds' else 0}, got {value!r}")
        if self.starts > MAX_STARTS:
            raise ConfigError(f"starts must be at most {MAX_STARTS:,}, got {self.starts:,}")
        if not isinstance(self.description, str):
            raise ConfigError(f"description must be a text, got {self.description!r}")
        if self.stop_at_first_escape and self.starts:
            raise ConfigError("a run stopped at its first escape has no trained policy to evaluate: drop starts or stop_at_first_escape")
        self._check_view()
        count = self.count()
        if count > MAX_TASKS:
            raise ConfigError(f"the sweep holds {count:,} runs, more than {MAX_TASKS:,}")
        self.tasks()  # every run's config checked now, before any runs

    def _check_view(self) -> None:
        """``view`` names axes of this sweep, each by its name (a text)."""
        unknown = set(self.view) - set(VIEW_KEYS)
        if unknown:
            raise ConfigError(f"the sweep's view names unknown key(s) {sorted(unknown)}; keys: {', '.join(VIEW_KEYS)}")
        axes = self.axes()
        for key, name in self.view.items():
            if not isinstance(name, str) or name not in axes:
                raise ConfigError(f"the sweep's view gives {key} = {name!r}, not an axis of the sweep; axes: {', '.join(axes) or 'none'}")

    def axes(self) -> list[str]:
        """The swept options, in the order they first appear (seeds not counted)."""
        seen: dict[str, None] = {}
        for options in self.grid:
            for name, values in options.items():
                if len(values) > 1 or name not in self.base:
                    seen[name] = None
        return list(seen)

    def count(self) -> int:
        """Runs in the sweep before duplicates are merged."""
        total = 0
        for options in self.grid:
            size = self.seeds
            for values in options.values():
                size *= len(values)
            total += size
        return total

    def tasks(self) -> list[Task]:
        """Every run, each once, grid by grid, point by point, seed by seed."""
        out: dict[str, Task] = {}
        for options in self.grid:
            names = list(options)
            for values in itertools.product(*(options[n] for n in names)):
                point = {**self.base, **dict(zip(names, values, strict=True))}
                for seed in range(self.first_seed, self.first_seed + self.seeds):
                    task = Task(_config({**point, "seed": seed}), self.stop_at_first_escape, self.starts, self.save_runs, self.keep_trials,
                                self.probe)
                    out.setdefault(task.key, task)
        return list(out.values())

    def to_json(self) -> dict[str, Any]:
        return {
            "description": self.description,
            "base": self.base,
            "grid": [{name: list(values) for name, values in options.items()} for options in self.grid],
            "seeds": self.seeds,
            "first_seed": self.first_seed,
            "stop_at_first_escape": self.stop_at_first_escape,
            "starts": self.starts,
            "save_runs": self.save_runs,
            "keep_trials": self.keep_trials,
            **({"probe": True} if self.probe else {}),  # only when set: earlier sweeps keep their digests
            "view": self.view,
        }

    def _runs_json(self) -> dict[str, Any]:
        """What decides the runs and what is measured of them: the spec less its description and view."""
        data = self.to_json()
        for key in ("description", "view"):
            data.pop(key)
        return json.loads(json.dumps(data))

    def same_runs(self, other: SweepSpec) -> bool:
        """Whether two specs make the same runs and measure the same."""
        return self._runs_json() == other._runs_json()

    def digest(self) -> str:
        """A short name for the runs this spec makes: the same runs, the same name."""
        return hashlib.sha1(json.dumps(self._runs_json(), sort_keys=True).encode()).hexdigest()[:10]

    @classmethod
    def from_dict(cls, data: Any, where: str = "the spec") -> SweepSpec:
        """A spec from parsed TOML or JSON; ConfigError names unknown keys and bad values."""
        if not isinstance(data, dict):
            raise ConfigError(f"{where} must be a table of keys, got {type(data).__name__}")
        unknown = set(data) - set(SPEC_KEYS)
        if unknown:
            raise ConfigError(f"{where} has unknown key(s) {sorted(unknown)}; keys: {', '.join(SPEC_KEYS)}")
        data = dict(data)
        grid = data.pop("grid", [{}])
        if isinstance(grid, dict):
            grid = [grid]
        if not isinstance(grid, list) or not all(isinstance(g, dict) for g in grid):
            raise ConfigError(f"{where}: grid must be a table or an array of tables of option values")
        for key in ("base", "view"):
            if key in data and not isinstance(data[key], dict):
                raise ConfigError(f"{where}: {key} must be a table")
        try:
            return cls(grid=tuple(grid), **data)
        except TypeError as err:
            raise ConfigError(f"{where}: {err}") from None


PACKAGED = "selfrescue_mj.experiments.sweeps"
"""The package whose *.toml files are the named specs (fig4_paper, fig4_rover, ...)."""


def packaged_specs() -> list[str]:
    """The names of the specs shipped with the package."""
    return sorted(p.name[:-5] for p in resources.files(PACKAGED).iterdir() if p.name.endswith(".toml"))


def load_spec(name_or_path: str) -> SweepSpec:
    """A packaged spec by name (``fig4_paper``), or a .toml / .json file."""
    path = Path(name_or_path)
    if path.suffix in (".toml", ".json") or path.exists():
        if not path.is_file():
            raise FileNotFoundError(f"no sweep spec file {path}")
        text, where = path.read_text(), str(path)
    else:
        if name_or_path not in packaged_specs():
            raise ConfigError(f"no packaged sweep spec {name_or_path!r}; packaged: {', '.join(packaged_specs())} (or give a .toml/.json path)")
        text, where = (resources.files(PACKAGED) / f"{name_or_path}.toml").read_text(), f"spec {name_or_path}"
        path = Path(f"{name_or_path}.toml")
    try:
        data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        raise ConfigError(f"{where} is not valid {path.suffix[1:].upper()}: {err}") from None
    return SweepSpec.from_dict(data, where)


def with_seeds(spec: SweepSpec, seeds: int | None = None, first_seed: int | None = None) -> SweepSpec:
    """``spec`` with other seeds (as a command line's --seeds / --first-seed ask)."""
    changes = {key: value for key, value in (("seeds", seeds), ("first_seed", first_seed)) if value is not None}
    return replace(spec, **changes) if changes else spec

