"""Command-line flags made from TrainConfig's fields: their names, types, defaults and help are the dataclass's own."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import textwrap
import typing
from typing import Any

from selfrescue_mj.core.rewards import REWARDS
from selfrescue_mj.envs import ENV_IDS
from selfrescue_mj.training.config import LEARNERS, TrainConfig, env_options

FLAG_NAMES = {"env_id": "env"}
"""Fields whose flag is not their own name: ``--env`` reads better than ``--env-id``."""
CHOICES = {"env_id": ENV_IDS, "reward": tuple(REWARDS), "learner": LEARNERS}
"""Fields whose help lists the valid values (the config itself checks them)."""
ENV_KWARGS = "env_kwargs"
"""The field whose entries are flags of their own: one per env option (``--scale``)."""


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass (the string literal after its annotation)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    docs = {}
    for node, following in itertools.pairwise(body):
        documented = isinstance(following, ast.Expr) and isinstance(following.value, ast.Constant) and isinstance(following.value.value, str)
        if documented and isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            docs[node.target.id] = " ".join(following.value.value.split())
    return docs


def flag(name: str) -> str:
    """The flag of a TrainConfig field or env option: ``max_steps`` -> ``--max-steps``."""
    return "--" + FLAG_NAMES.get(name, name).replace("_", "-")


def option_specs() -> list[tuple[str, type, Any, str]]:
    """(name, element type, default, help) of every training option: TrainConfig's fields, then
    the envs' physical options in place of ``env_kwargs``."""
    hints = typing.get_type_hints(TrainConfig)
    docs = field_docs(TrainConfig)
    defaults = TrainConfig()
    specs = []
    for f in dataclasses.fields(TrainConfig):
        if f.name == ENV_KWARGS:
            for name, (kind, default, text) in env_options().items():
                specs.append((name, kind, default, text))
            continue
        kind = hints[f.name]
        element = int if typing.get_origin(kind) is tuple else kind
        text = docs[f.name]
        if f.name in CHOICES:
            text += f" One of: {', '.join(CHOICES[f.name])}."
        specs.append((f.name, element, getattr(defaults, f.name), text))
    return specs


def add_config_arguments(parser: argparse.ArgumentParser, *, many: bool = False, skip: tuple[str, ...] = ()) -> None:
    """A flag per training option, its default shown. Unset flags stay out of the namespace
    (``argparse.SUPPRESS``), so ``given_options`` knows what the user asked for.

    ``many`` takes one or more values per flag (a sweep's grid: ``--bins 10 20 40`` is three
    square grids); else one value (``--bins`` one or two: n, or nx nv).
    """
    group = parser.add_argument_group("training options (TrainConfig)")
    for name, kind, default, text in option_specs():
        if name in skip:
            continue
        shown = "x".join(map(str, default)) if isinstance(default, tuple) else default
        kwargs: dict[str, Any] = {"default": argparse.SUPPRESS, "help": f"{text} (default: {shown})", "dest": name}
        if name == "bins" and not many:
            kwargs["help"] = f"{text} Give n, or nx nv. (default: {shown})"
        if name == "bins":
            kwargs.update(type=int, nargs="+", metavar="N")
        elif many:
            kwargs.update(type=_flag_type(kind), nargs="+", metavar=name.upper())
        else:
            kwargs.update(type=_flag_type(kind), metavar=name.upper())
        group.add_argument(flag(name), **kwargs)


def _flag_type(kind):
    """argparse's type for a flag: a parser of the option's own (such as randomize's ranges)
    reports its ValueError as the flag's error, where argparse would only say "invalid value"."""
    if kind in (int, float, str):
        return kind

    def parse(text: str):
        try:
            return kind(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None

    parse.__name__ = kind.__name__
    return parse


def given_options(args: argparse.Namespace) -> dict[str, Any]:
    """The training options the user gave, by TrainConfig field name (env options gathered into
    ``env_kwargs``); single values as given, lists under ``many``."""
    env_names = set(env_options())
    given: dict[str, Any] = {}
    for name, _, _, _ in option_specs():
        if name not in vars(args):
            continue
        value = getattr(args, name)
        if name in env_names:
            given.setdefault(ENV_KWARGS, {})[name] = value
        else:
            given[name] = value
    return given


def add_preset_argument(parser: argparse.ArgumentParser) -> None:
    """``--preset NAME``: a named set of training options, under any flag given with it."""
    from selfrescue_mj.training.config import PRESETS

    listing = "; ".join(f"{name}: " + " ".join(f"{flag(k)} {'x'.join(map(str, v)) if isinstance(v, tuple) else v}" for k, v in options.items())
                        for name, options in PRESETS.items())
    parser.add_argument("--preset", choices=tuple(PRESETS), default=None, help=f"start from a named set of options ({listing})")


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The TrainConfig of one run: the given options over the preset's (``--preset``) over the
    defaults (``--bins`` n or nx nv)."""
    from selfrescue_mj.training.config import PRESETS

    given = {**PRESETS.get(getattr(args, "preset", None) or "", {}), **given_options(args)}
    if "bins" in given and not isinstance(given["bins"], tuple):
        bins = given["bins"]
        if len(bins) not in (1, 2):
            raise ValueError(f"--bins takes one or two numbers, got {len(bins)}")
        given["bins"] = tuple(bins * 2 if len(bins) == 1 else bins)
    return TrainConfig(**given)
