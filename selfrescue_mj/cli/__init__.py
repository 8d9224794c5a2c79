"""The ``selfrescue-mj`` command: one subcommand per job, each a module of this package with ``add_arguments`` and ``run``.

``scripts/*.py`` call ``script_main`` with their subcommand, so ``python scripts/train.py ...`` and
``selfrescue-mj train ...`` are the same command. A module may also have ``prepare(argv)``, run
before any command's flags are built (building train's imports MuJoCo, so a command that renders
chooses MuJoCo's OpenGL platform there).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Sequence

from selfrescue_mj.cli.extras import missing_extra
from selfrescue_mj.core.errors import SetupError

COMMANDS = {
    "train": "selfrescue_mj.cli.train",
    "evaluate": "selfrescue_mj.cli.evaluate",
    "replay": "selfrescue_mj.cli.replay",
    "compare": "selfrescue_mj.cli.compare",
    "sweep": "selfrescue_mj.cli.sweep",
    "bench": "selfrescue_mj.cli.bench",
    "min-time": "selfrescue_mj.cli.min_time",
    "reproduce": "selfrescue_mj.cli.reproduce",
    "learners": "selfrescue_mj.cli.learners",
    "capability": "selfrescue_mj.cli.capability",
    "near-optimal": "selfrescue_mj.cli.near_optimal",
    "animate": "selfrescue_mj.cli.animate",
    "fidelity": "selfrescue_mj.cli.fidelity",
    "soak": "selfrescue_mj.cli.soak",
    "view": "selfrescue_mj.cli.view",
    "export": "selfrescue_mj.cli.export",
    "mission": "selfrescue_mj.cli.mission",
    "validate": "selfrescue_mj.cli.validate",
}
"""Subcommand name -> the module that implements it."""
INTERRUPTED = 130
"""Exit status after Ctrl-C, the shell's convention (128 + SIGINT)."""
USAGE_ERROR = 2
"""Exit status for a user's mistake, argparse's convention."""


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions as written, and every flag's default at the end of its help line."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if "(default" in text or default is None or default is False or default is argparse.SUPPRESS:  # identity: 0 == False
            return text
        return f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """argparse with every default in the help, a bad argument as one line (no usage block), status
    2, and no abbreviated flags (``--episode`` is not taken for ``--episodes``). Subcommands' parsers
    are of the same class."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(USAGE_ERROR, f"{self.prog}: error: {message}\n")


def _command(name: str):
    return importlib.import_module(COMMANDS[name])


def _prepare(module, argv: Sequence[str]) -> None:
    prepare = getattr(module, "prepare", None)
    if prepare is not None:
        prepare(list(argv))


def _add_command(parser: argparse.ArgumentParser, module) -> None:
    module.add_arguments(parser)
    parser.set_defaults(run=module.run)


def _execute(parser: argparse.ArgumentParser, argv: Sequence[str], whole_process: bool) -> None:
    """Parse, run, and exit with the command's status; ``whole_process``: the command is this
    process (called with no argv), not a call from other Python code."""
    args = parser.parse_args(argv)
    try:
        status = args.run(args)
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted", file=sys.stderr)
        status = INTERRUPTED
    except BrokenPipeError:
        # Output piped into a reader that stopped (``| head``): nothing more to say to it.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        status = 1
    except ModuleNotFoundError as err:
        line = missing_extra(err)  # an optional extra that is not installed: one line naming it
        if line is None:
            raise
        print(f"{parser.prog}: error: {line}", file=sys.stderr)
        status = USAGE_ERROR
    except (ValueError, OSError, SetupError) as err:
        # A user's mistake (a bad value, a run folder that does not fit, a path that cannot be
        # written) or a machine that lacks what the command needs: one line naming it, no traceback.
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        status = USAGE_ERROR
    if whole_process:  # the command is over: a late Ctrl-C cannot cut the exit short
        # (never in a caller's process: an ignored SIGINT is inherited by every child it starts)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(status)


def main(argv: Sequence[str] | None = None) -> None:
    """``selfrescue-mj COMMAND ...``: the console command installed by pyproject.toml."""
    parser = Parser(prog="selfrescue-mj", description="A robot stuck in a pit learns to rock itself out (Wang et al. 2009), "
                    "on the paper's mountain car and on a MuJoCo rover.")
    whole_process = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in COMMANDS:
        _prepare(_command(argv[0]), argv[1:])
    commands = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    for name in COMMANDS:
        module = _command(name)
        _add_command(commands.add_parser(name, help=module.SUMMARY, description=module.__doc__), module)
    _execute(parser, argv, whole_process)


def script_main(command, prog: str, argv: Sequence[str] | None = None) -> None:
    """One subcommand (its name, or a module with ``add_arguments`` and ``run``) as a script of
    its own (``scripts/<prog>``)."""
    module = _command(command) if isinstance(command, str) else command
    whole_process = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    _prepare(module, argv)
    parser = Parser(prog=prog, description=module.__doc__)
    _add_command(parser, module)
    _execute(parser, argv, whole_process)
