"""Command-line flags: those made from TrainConfig's fields (their names, types, defaults and help the dataclass's own), and those every experiment command shares."""

from __future__ import annotations

import argparse
import ast
import contextlib
import dataclasses
import inspect
import itertools
import textwrap
import types
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from selfrescue_mj.core.errors import SetupError
from selfrescue_mj.core.rewards import REWARDS
from selfrescue_mj.envs import SHORT_NAMES
from selfrescue_mj.training.config import (
    HYPERPARAMETERS,
    LEARNER_CONFIGS,
    LEARNERS,
    TRAINABLE_ENV_IDS,
    TrainConfig,
    env_options,
    learner_defaults,
    refuse_unused,
    unused_options,
)

FLAG_NAMES = {"env_id": "env", "force": "motor_force"}
"""Fields whose flag is not their own name: ``--env`` reads better than ``--env-id``, and the
paper model's ``force`` is ``--motor-force`` because ``--force`` lets a command overwrite a file."""
CHOICES = {"env_id": TRAINABLE_ENV_IDS, "reward": tuple(REWARDS), "learner": LEARNERS}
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
        kind = _unless_unset(hints[f.name])
        element = int if typing.get_origin(kind) is tuple else kind
        text = docs[f.name]
        if f.name in CHOICES:
            text += f" One of: {', '.join(CHOICES[f.name])}."
        if f.name == "env_id":
            text += f" ({' and '.join(SHORT_NAMES)} name {' and '.join(SHORT_NAMES.values())}.)"
        specs.append((f.name, element, getattr(defaults, f.name), text))
    return specs


def _unless_unset(kind):
    """The type of a field that may be left unset (``float | None``: the learner's default): a
    flag always gives a value."""
    if isinstance(kind, types.UnionType) or typing.get_origin(kind) is typing.Union:
        (kind,) = (arg for arg in typing.get_args(kind) if arg is not type(None))
    return kind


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
        if name in HYPERPARAMETERS:  # unset, each learner takes its own
            shown = ", ".join(f"{learner} {learner_defaults(learner)[name]}" for learner, cls in LEARNER_CONFIGS.items()
                              if name in {f.name for f in dataclasses.fields(cls)})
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
        if name == "env_id":  # --env paper or rover, as the experiment commands take it, names the env's id
            value = [SHORT_NAMES.get(v, v) for v in value] if isinstance(value, list) else SHORT_NAMES.get(value, value)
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
    defaults (``--bins`` n or nx nv). A flag the chosen learner has no use for is refused even at
    its default value, where the config alone could not tell it was typed."""
    from selfrescue_mj.training.config import PRESETS

    typed = given_options(args)
    preset = getattr(args, "preset", None)
    refuse_typed({**PRESETS.get(preset or "", {}), **typed}.get("learner", TrainConfig.learner), typed)
    return config_from_options(typed, preset)


def refuse_typed(learner: str, typed: dict[str, Any]) -> None:
    """ConfigError if ``typed`` (the options given on the command line) holds one ``learner`` does not use."""
    refuse_unused(learner, [name for name in unused_options(learner) if name in typed])


def config_from_options(given: dict[str, Any], preset: str | None = None) -> TrainConfig:
    """The TrainConfig of options by field name (``bins`` as one or two numbers) over a preset's."""
    from selfrescue_mj.training.config import PRESETS

    given = {**PRESETS.get(preset or "", {}), **given}
    if "bins" in given and not isinstance(given["bins"], tuple):
        bins = given["bins"]
        if len(bins) not in (1, 2):
            raise ValueError(f"--bins takes one or two numbers, got {len(bins)}")
        given["bins"] = tuple(bins * 2 if len(bins) == 1 else bins)
    return TrainConfig(**given)


def add_experiment_arguments(p: argparse.ArgumentParser, *, out: str, quick: str | None = None, docs: str | None = None,
                             docs_default: Path | None = None, backend: bool = True) -> None:
    """The flags the experiment commands share, each defined here once: --quick (``quick``: what it
    shrinks, in the command's words), --out (``out``: its help, naming the command's default),
    --docs (``docs``: its help), --backend, --address and --dashboard (where the runs go, with
    ``backend``), --jobs and --quiet."""
    from selfrescue_mj.experiments.sweeps.backends import BACKENDS

    if quick is not None:
        p.add_argument("--quick", action="store_true", help=quick)
    p.add_argument("--out", type=Path, default=None, help=out)
    if docs is not None:
        p.add_argument("--docs", type=Path, default=docs_default, metavar="DIR", help=docs)
    if backend:
        p.add_argument("--backend", choices=BACKENDS, default="local", help="local processes, or Ray (pip install 'selfrescue_mj[ray]')")
        p.add_argument("--address", default=None, help="with --backend ray: the cluster to join (auto, or ray://host:10001); none starts one on 127.0.0.1")
        p.add_argument("--dashboard", action="store_true", help="with --backend ray and no --address: start Ray's dashboard too (on 127.0.0.1)")
    cores = "every core here; with Ray, the cluster's CPUs" if backend else "every core here"
    p.add_argument("--jobs", type=int, default=None, help=f"parallel runs (default: {cores})")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def add_json_argument(p: argparse.ArgumentParser, text: str) -> None:
    """``--json PATH`` (``text``: what is written there) and the ``--force`` that lets it overwrite a file."""
    p.add_argument("--json", type=Path, default=None, metavar="PATH", help=text)
    # dest: not "force", the paper model's option of that name (--motor-force) on the training commands
    p.add_argument("--force", dest="overwrite", action="store_true", help="let --json overwrite an existing file (never a run's or a sweep's own)")


@contextlib.contextmanager
def experiment_backend(args: argparse.Namespace) -> Iterator[Any]:
    """The backend the flags of ``add_experiment_arguments`` name (local processes where the
    command has no --backend), closed (a Ray instance it started, shut down) however the command ends."""
    from selfrescue_mj.experiments.sweeps.backends import make_backend

    name, dashboard = getattr(args, "backend", "local"), getattr(args, "dashboard", False)
    if name == "ray":
        check_ray(dashboard)
    backend = make_backend(name, jobs=args.jobs, address=getattr(args, "address", None), dashboard=dashboard)
    try:
        yield backend
    finally:
        close = getattr(backend, "close", None)
        if close is not None:
            close()


def check_ray(dashboard: bool) -> None:
    """SetupError, one line, before Ray starts: Ray missing, or --dashboard without the packages
    Ray's dashboard needs, which the ray extra (Ray alone) does not install."""
    from selfrescue_mj.cli.extras import need

    need("ray", "--backend ray")
    if not dashboard:
        return
    import ray

    try:
        import ray.dashboard.optional_deps  # Ray's own test of a dashboard install
    except ImportError as err:
        raise SetupError(f"--dashboard needs Ray's dashboard packages ({err.name} is missing), which the ray extra leaves out: "
                         f"pip install 'ray[default]=={ray.__version__}', or drop --dashboard") from None


def experiment_out(args: argparse.Namespace, name: str) -> Path:
    """--out, or by default logs/NAME (logs/NAME_quick with --quick, so a smoke test never mixes
    its runs into the full experiment's)."""
    return args.out or Path("logs") / (f"{name}_quick" if args.quick else name)


def check_docs_page(args: argparse.Namespace, page: str, *, whole: bool, needs: str) -> None:
    """Before any run, with --docs: the command runs the whole experiment its page is of (``whole``;
    else ``needs`` says what the page needs), the figures extra that draws the page's figures is
    installed, and the page can be written (``files.check_page``)."""
    if args.docs is None:
        return
    if not whole:
        raise ValueError(f"--docs writes {needs}")
    from selfrescue_mj.cli.extras import need
    from selfrescue_mj.core.files import check_page

    need("figures", "--docs")
    check_page(args.docs, page)
