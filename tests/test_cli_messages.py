"""What the commands say and refuse: the project's own files never overwritten, missing extras in one line, the printed next: commands, compare's table, small messages."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
import types

import pytest
from conftest import PAPER, ROOT, assert_one_line_error, run_script

from selfrescue_mj import cli

pytestmark = pytest.mark.subprocess


def paper_run(out, *extra):
    return run_script("train.py", "--env", PAPER, "--episodes", 3, "--seed", 0, "--out", out, "--quiet", *extra)


def tiny_sweep(out, *extra, check=True):
    return run_script("sweep.py", "--env", PAPER, "--reward", "heuristic", "--episodes", 2, "--seeds", 1, "--jobs", 1, "--out", out,
                      "--quiet", *extra, check=check)


def snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    paper_run(out)
    return out


# --- 3: --json and --save never replace the project's own files ------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("name", ["q_table.npz", "config.json", "metrics.csv"])
def test_evaluate_json_refuses_a_runs_own_file_even_with_force(run_dir, name):
    before = snapshot(run_dir)
    for force in ((), ("--force",)):
        proc = run_script("evaluate.py", run_dir, "--starts", 2, "--json", run_dir / name, *force, check=False)
        assert_one_line_error(proc, "own files")
    assert snapshot(run_dir) == before


@pytest.mark.slow
def test_evaluate_json_refuses_an_existing_file_unless_forced(run_dir, tmp_path):
    target = tmp_path / "report.json"
    target.write_text("mine")
    proc = run_script("evaluate.py", run_dir, "--starts", 2, "--json", target, check=False)
    assert_one_line_error(proc, "pass --force to overwrite it")
    assert target.read_text() == "mine"
    run_script("evaluate.py", run_dir, "--starts", 2, "--json", target, "--force")
    assert len(json.loads(target.read_text())["episodes"]) == 2


@pytest.mark.slow
def test_sweep_json_refuses_the_sweeps_own_files(tmp_path):
    sweep = tmp_path / "sweep"
    tiny_sweep(sweep)
    before = snapshot(sweep)
    for name in ("results.csv", "sweep.json"):
        assert_one_line_error(tiny_sweep(sweep, "--json", sweep / name, "--force", check=False), "own files")
    assert snapshot(sweep) == before
    fresh = tmp_path / "fresh"  # a sweep still to be made: its results.csv would be written over after the runs
    assert_one_line_error(tiny_sweep(fresh, "--json", fresh / "results.csv", check=False), "own files")
    assert not fresh.exists()


@pytest.mark.slow
def test_replay_save_refuses_a_runs_own_file_even_with_force(run_dir):
    before = snapshot(run_dir)
    proc = run_script("replay.py", run_dir, "--save", run_dir / "q_table.npz", "--force", check=False)
    assert_one_line_error(proc, "own files")
    assert snapshot(run_dir) == before


# --- 10: bounds and Ray's dashboard ------------------------------------------------------------------
@pytest.mark.slow
def test_evaluate_bounds_its_starts_in_one_line(run_dir):
    proc = run_script("evaluate.py", run_dir, "--starts", 100_000_000_000, check=False)
    assert_one_line_error(proc, "--starts must be a whole number in [1, 100,000]")


@pytest.mark.slow
def test_ray_dashboard_without_its_packages_is_one_line(tmp_path):
    pytest.importorskip("ray")
    try:
        import ray.dashboard.optional_deps  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("Ray's dashboard packages are installed here: the dashboard starts")
    proc = tiny_sweep(tmp_path / "s", "--backend", "ray", "--dashboard", check=False)
    assert_one_line_error(proc, "pip install 'ray[default]")
    assert not (tmp_path / "s").exists()


# --- 12: the next: commands (train --out into a folder that is not a run's: test_run_folder_integrity) --
@pytest.mark.slow
def test_the_printed_next_commands_quote_their_paths(tmp_path):
    out = tmp_path / "a run; rm -rf x" / "run"
    proc = paper_run(out)
    quoted = shlex.quote(str(out))
    lines = [line for line in proc.stdout.splitlines() if "selfrescue-mj" in line]
    assert len(lines) == 3 and all(quoted in line for line in lines), proc.stdout
    assert shlex.split(lines[0].split("#")[0])[-1] == str(out)  # pasted into a shell, the path is one word


# --- 17: a missing extra is one line naming it -------------------------------------------------------
def without(module: str, *argv) -> subprocess.CompletedProcess:
    """``selfrescue-mj ARGV`` in a process where ``module`` cannot be imported."""
    code = f"import sys; sys.modules[{module!r}] = None; from selfrescue_mj.cli import main; main({list(map(str, argv))!r})"
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("module, extra, argv", [
    ("matplotlib", "figures", ("reproduce", "--quick", "--out", "{tmp}/out", "--docs", "{tmp}/docs")),
    ("torch", "baselines", ("learners", "--quick", "--out", "{tmp}/out")),
    ("stable_baselines3", "baselines", ("train", "--env", PAPER, "--learner", "dqn", "--out", "{tmp}/out")),
    ("ray", "ray", ("sweep", "--env", PAPER, "--episodes", 2, "--seeds", 1, "--backend", "ray", "--out", "{tmp}/out")),
    ("matplotlib", "figures", ("capability", "--quick", "--figures", "{tmp}/figures", "--out", "{tmp}/out")),
])
@pytest.mark.slow
def test_a_missing_extra_is_one_line_naming_it(tmp_path, module, extra, argv):
    proc = without(module, *(str(a).format(tmp=tmp_path) for a in argv))
    assert_one_line_error(proc, f"pip install 'selfrescue_mj[{extra}]'")
    assert not (tmp_path / "out").exists()


def test_a_missing_extras_module_met_inside_a_command_is_one_line(capsys):
    def run(args):
        raise ModuleNotFoundError("No module named 'scipy'", name="scipy")

    command = types.SimpleNamespace(__doc__="a command", add_arguments=lambda parser: None, run=run)
    with pytest.raises(SystemExit) as exit_:
        cli.script_main(command, "x.py", [])
    assert exit_.value.code == cli.USAGE_ERROR
    assert capsys.readouterr().err.strip() == "x.py: error: scipy is not installed; it comes with the validation extra: pip install 'selfrescue_mj[validation]'"


# --- 18: compare's table -----------------------------------------------------------------------------
@pytest.mark.slow
def test_compare_prints_the_rewards_table_and_json_only_when_asked(tmp_path):
    proc = run_script("compare_rewards.py", "--env", PAPER, "--seeds", 2, "--episodes", 3, "--starts", 3, "--jobs", 1,
                      "--out", tmp_path / "c", "--quiet")
    lines = proc.stdout.splitlines()
    header = lines.index(next(line for line in lines if line.startswith("| reward |")))
    assert lines[header + 1] == "|---|---|---|---|---|"
    assert lines[header + 2].startswith("| heuristic (eq. 4) | ") and lines[header + 3].startswith("| standard (eq. 3) | ")
    assert " of 2 | " in lines[header + 2] and "over minimum time" in lines[header + 2]
    assert any(line.startswith("p = ") and "heuristic needs fewer trials" in line for line in lines)
    assert not any(line.lstrip().startswith(("{", "}", '"')) for line in lines), proc.stdout


# --- 19: small messages --------------------------------------------------------------------------------
@pytest.mark.slow
def test_evaluate_says_a_folder_does_not_exist(tmp_path):
    assert_one_line_error(run_script("evaluate.py", tmp_path / "nothing", check=False), "does not exist")


@pytest.mark.slow
def test_soak_counts_every_episode_in_exactly_one_outcome():
    from selfrescue_mj.envs.soak import soak

    report = soak(500, seed=0, max_steps=60)  # the budget ends mid-episode
    outcomes = report.rescues + report.truncations + sum(report.failures.values()) + report.cut_short
    assert report.cut_short == 1 and outcomes == report.episodes
    assert f"cut short by the decision budget {report.cut_short}" in report.lines()[1]


@pytest.mark.slow
@pytest.mark.parametrize("command", ["evaluate.py", "replay.py", "animate.py"])
def test_a_run_folder_that_does_not_exist_is_named_as_such(tmp_path, command):
    assert_one_line_error(run_script(command, tmp_path / "missing", check=False), "does not exist")


@pytest.mark.slow
def test_export_and_mission_never_overwrite_another_runs_own_files(tmp_path):
    run, other = tmp_path / "run", tmp_path / "other"
    for folder in (run, other):
        run_script("train.py", "--env", PAPER, "--episodes", 5, "--out", folder, "--quiet")
    before = (other / "config.json").read_bytes()
    assert_one_line_error(run_script("export.py", run, "--format", "json", "--out", other / "config.json", "--force", check=False),
                          "own files")
    assert_one_line_error(run_script("mission.py", "--rrd", other / "metrics.csv", "--force", check=False), "own files")
    assert (other / "config.json").read_bytes() == before
