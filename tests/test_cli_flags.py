"""The command line's flags: no abbreviations, the experiment commands' shared flags defined once, --force for files and --motor-force for the paper model."""

from __future__ import annotations

import argparse

import pytest

from selfrescue_mj import cli
from selfrescue_mj.cli.options import config_from_args
from selfrescue_mj.training.config import ConfigError

EXPERIMENTS = ("capability", "near-optimal", "learners", "reproduce", "sweep", "compare")
SHARED = ("--quick", "--out", "--docs", "--jobs", "--backend", "--address", "--quiet")


def parser_of(name: str) -> argparse.ArgumentParser:
    """The parser of one subcommand, as ``selfrescue-mj`` builds it."""
    parser = cli.Parser(prog=name)
    cli._add_command(parser, cli._command(name))
    return parser


def actions(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {option: action for action in parser._actions for option in action.option_strings}


@pytest.mark.parametrize("argv, abbreviation", [
    (["train", "--episode", "20"], "--episode"),
    (["sweep", "--seed", "3"], "--seed"),
    (["evaluate", "run", "--start", "5"], "--start"),
    (["replay", "run", "--sta", "5"], "--sta"),
])
@pytest.mark.slow
def test_an_abbreviated_flag_is_refused_not_taken_for_the_whole(argv, abbreviation, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    assert exit_.value.code == cli.USAGE_ERROR
    assert f"unrecognized arguments: {abbreviation}" in capsys.readouterr().err


def test_the_scripts_refuse_abbreviations_too(capsys):
    with pytest.raises(SystemExit):
        cli.script_main("train", "train.py", ["--episode", "20"])
    assert "unrecognized arguments: --episode" in capsys.readouterr().err


def test_every_experiment_command_shares_one_definition_of_its_common_flags():
    seen: dict[str, dict[str, tuple]] = {}
    for name in EXPERIMENTS:
        for option, action in actions(parser_of(name)).items():
            if option in SHARED and option not in ("--out", "--quick", "--docs"):  # those three say the command's own default
                seen.setdefault(option, {})[name] = (action.help, action.default, action.choices, action.type)
    assert set(seen) == {"--jobs", "--backend", "--address", "--quiet"}
    for option, by_command in seen.items():
        # --jobs says where Ray's CPUs come from only where there is a --backend
        assert len(set(by_command.values())) <= (2 if option == "--jobs" else 1), (option, by_command)
    assert set(seen["--backend"]) == {"learners", "reproduce", "sweep", "compare"}


@pytest.mark.parametrize("name, default", [("reproduce", "docs"), ("capability", None), ("near-optimal", None)])
def test_each_command_keeps_its_own_docs_default(name, default):
    action = actions(parser_of(name))["--docs"]
    assert (None if action.default is None else str(action.default)) == default


def test_force_lets_a_file_be_overwritten_and_motor_force_is_the_paper_models_option():
    args = parser_of("compare").parse_args(["--env", "selfrescue_mj/PaperMountainCar-v0", "--force", "--motor-force", "0.002"])
    assert args.overwrite is True
    assert config_from_args(args).env_kwargs == {"force": 0.002}
    assert parser_of("train").parse_args(["--motor-force", "0"]).force == 0.0


def test_env_takes_the_short_names_the_experiment_commands_use():
    from selfrescue_mj.cli.options import given_options
    from selfrescue_mj.envs import PAPER_ENV_ID, ROVER_ENV_ID

    assert config_from_args(parser_of("train").parse_args(["--env", "paper"])).env_id == PAPER_ENV_ID
    assert given_options(parser_of("sweep").parse_args(["--env", "paper", "rover"]))["env_id"] == [PAPER_ENV_ID, ROVER_ENV_ID]
    with pytest.raises(ConfigError, match="unknown env 'papr'"):
        config_from_args(parser_of("train").parse_args(["--env", "papr"]))


def test_a_command_run_from_python_leaves_the_callers_ctrl_c_alone():
    # The command ignores a late Ctrl-C while it exits; called in-process (as here) it must not leave
    # SIGINT ignored, since every child the caller starts afterwards inherits that (a served replay
    # stopped by Ctrl-C in a later test then never stopped).
    import signal
    import types

    done = types.SimpleNamespace(__doc__="a command that does nothing", add_arguments=lambda p: None, run=lambda args: 0)
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(SystemExit) as exit_:
        cli.script_main(done, "done.py", [])
    assert exit_.value.code == 0
    assert signal.getsignal(signal.SIGINT) is before
