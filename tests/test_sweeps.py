"""The sweep engine: specs read strictly, results appended whole, resumed after SIGKILL to the same table, one process per folder, the same rows on Ray, and the commands over it."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import time

import pytest
from conftest import PAPER, ROVER, assert_one_line_error, descendants, listening, run_script, start_script

from selfrescue_mj.experiments.sweeps import engine
from selfrescue_mj.experiments.sweeps.backends import LocalBackend
from selfrescue_mj.experiments.sweeps.spec import SweepSpec, load_spec, packaged_specs
from selfrescue_mj.experiments.sweeps.tables import typed
from selfrescue_mj.training.config import ConfigError, TrainConfig
from selfrescue_mj.training.run import train

TIMING = ("wall_seconds", "cpu_seconds")


def without_timing(rows):
    """Rows by task, the columns that timing and scheduling do not change."""
    return {r["task"]: {k: v for k, v in r.items() if k not in TIMING} for r in rows}


# --- specs -----------------------------------------------------------------------------------------
@pytest.mark.slow
def test_the_papers_fig4_ships_with_the_package_and_holds_its_runs():
    assert {"fig4_paper", "fig4_rover"} <= set(packaged_specs())
    spec = load_spec("fig4_paper")
    # 2 rewards x 2 swept parameters x 4 values x 5 grids x 20 seeds; alpha 0.5 / epsilon 0.1 is in both grids.
    assert spec.count() == 1600 and len(spec.tasks()) == 1400
    assert {t.config.env_id for t in spec.tasks()} == {PAPER} and all(t.stop_at_first_escape for t in spec.tasks())
    assert {t.config.env_id for t in load_spec("fig4_rover").tasks()} == {ROVER}


@pytest.mark.parametrize("text, message", [
    ("seeds = 2\nseed_count = 3\n", "unknown key(s) ['seed_count']"),
    ("[grid]\nlearning_rate = [0.1]\n", "unknown option(s) ['learning_rate']"),
    ("[base]\nbins = 1\n", "bins must be an int >= 2"),
    ("[grid]\nalpha = []\n", "gives alpha no values"),
    ("seeds = 0\n", "seeds must be a whole number of at least 1"),
    ("stop_at_first_escape = true\nstarts = 10\n", "no trained policy to evaluate"),
    ("[view]\nrow = 'bins'\n", "unknown key(s) ['row']"),
    ("seeds = [\n", "is not valid TOML"),
])
def test_a_bad_spec_is_refused_naming_what_is_wrong(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]").replace("(", r"\(").replace(")", r"\)")):
        load_spec(str(path))


def test_a_tasks_key_is_its_content_and_only_that():
    from selfrescue_mj.experiments.sweeps.spec import Task

    config = TrainConfig(env_id=PAPER, seed=3)
    assert Task(config).key == Task(TrainConfig(env_id=PAPER, seed=3)).key
    others = [Task(TrainConfig(env_id=PAPER, seed=4)), Task(config, starts=5), Task(config, stop_at_first_escape=True),
              Task(TrainConfig(env_id=PAPER, seed=3, epsilon=0.3))]
    assert len({Task(config).key, *(t.key for t in others)}) == 5
    assert Task(config, save_run=True).key == Task(config).key  # keeping a folder changes no result


def test_a_spec_reads_the_same_from_toml_and_json(tmp_path):
    (tmp_path / "s.toml").write_text('seeds = 3\n[base]\nenv_id = "selfrescue_mj/PaperMountainCar-v0"\n[grid]\nbins = [10, 20]\n')
    (tmp_path / "s.json").write_text(json.dumps({"seeds": 3, "base": {"env_id": PAPER}, "grid": {"bins": [10, 20]}}))
    a, b = load_spec(str(tmp_path / "s.toml")), load_spec(str(tmp_path / "s.json"))
    assert [t.key for t in a.tasks()] == [t.key for t in b.tasks()] and len(a.tasks()) == 6
    assert a.tasks()[0].config == TrainConfig(env_id=PAPER, bins=(10, 10), seed=0)


# --- the engine ------------------------------------------------------------------------------------
def tiny_spec(**changes) -> SweepSpec:
    options = {"base": {"env_id": PAPER, "episodes": 25}, "grid": ({"reward": ("standard", "heuristic"), "bins": (10, 20)},),
               "seeds": 3, **changes}
    return SweepSpec(**options)


@pytest.mark.slow
def test_each_row_is_the_run_train_makes(tmp_path):
    spec = tiny_spec(starts=5)
    rows = typed(engine.run_sweep(spec, tmp_path / "sweep", LocalBackend(1), progress=False))
    assert len(rows) == 12 and {r["engine"] for r in rows} <= {"compiled", "python"} and {r["learner"] for r in rows} == {"q_learning"}
    task = next(t for t in spec.tasks() if t.config.reward == "standard" and t.config.seed == 2)
    result = train(task.config, tmp_path / "reference", progress=False)
    row = next(r for r in rows if r["task"] == task.key)
    assert row["first_escape"] == result.first_escape and row["trials"] == 25
    assert row["steps"] == sum(r["steps"] for r in result.rows) and row["escapes"] == sum(r["escaped"] for r in result.rows)
    assert row["bottom_steps"] >= 1 and 0.0 <= row["success_rate"] <= 1.0


def test_a_torn_last_row_is_cut_and_its_run_done_again(tmp_path):
    spec = tiny_spec(seeds=1)
    out = tmp_path / "sweep"
    whole = engine.run_sweep(spec, out, LocalBackend(1), progress=False)
    data = (out / engine.RESULTS_FILE).read_bytes()
    (out / engine.RESULTS_FILE).write_bytes(data[: len(data) - 20])  # a crash in the middle of the last line
    assert len(engine.read_results(out)) == len(whole) - 1
    again = engine.run_sweep(spec, out, LocalBackend(1), progress=False)
    assert without_timing(again) == without_timing(whole) and len(again) == len(whole)
    assert (out / engine.RESULTS_FILE).read_bytes().count(b"\n") == len(whole) + 1  # header + one whole line per run


def test_a_folder_holding_another_sweep_or_other_files_is_refused(tmp_path):
    out = tmp_path / "sweep"
    engine.run_sweep(tiny_spec(seeds=1), out, LocalBackend(1), progress=False)
    with pytest.raises(engine.SweepError, match="holds another sweep"):
        engine.run_sweep(tiny_spec(seeds=2), out, LocalBackend(1), progress=False)
    stray = tmp_path / "stray"
    stray.mkdir()
    (stray / "results.csv").write_text("mine\n")
    with pytest.raises(engine.SweepError, match="not a sweep folder"):
        engine.run_sweep(tiny_spec(), stray, LocalBackend(1), progress=False)
    assert (stray / "results.csv").read_text() == "mine\n"


ROVER_SWEEP = ("sweep.py", "--env", ROVER, "--reward", "heuristic", "standard", "--episodes", 2, "--max-steps", 150, "--seeds", 4, "--jobs", 1)


@pytest.mark.slow
@pytest.mark.subprocess
def test_a_sigkilled_sweep_resumes_without_redoing_runs_to_the_uninterrupted_table(tmp_path):
    killed, whole = tmp_path / "killed", tmp_path / "whole"
    proc = start_script(*ROVER_SWEEP, "--out", killed, "--quiet", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while len(engine.read_results(killed)) < 3:
        assert proc.poll() is None and time.monotonic() < deadline, "the sweep ended before it could be killed"
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = {r["task"]: r for r in engine.read_results(killed)}
    assert 3 <= len(done) < 8
    run_script(*ROVER_SWEEP, "--out", killed, "--quiet", timeout=300)
    run_script(*ROVER_SWEEP, "--out", whole, "--quiet", timeout=300)
    resumed = engine.read_results(killed)
    assert len(resumed) == 8 and len({r["task"] for r in resumed}) == 8  # no run done twice
    assert all(r in resumed for r in done.values())  # the finished rows were kept, not redone
    assert without_timing(resumed) == without_timing(engine.read_results(whole))


@pytest.mark.slow
@pytest.mark.subprocess
def test_two_sweeps_on_one_folder_one_runs_the_other_is_refused(tmp_path):
    out = tmp_path / "sweep"
    first = start_script(*ROVER_SWEEP, "--out", out, "--quiet", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not (out / engine.LOCK_FILE).exists() or not (out / engine.LOCK_FILE).read_text().strip():
        assert time.monotonic() < deadline
        time.sleep(0.02)
    second = run_script(*ROVER_SWEEP, "--out", out, "--quiet", check=False)
    assert_one_line_error(second, f"is in use by another sweep (pid {first.pid})")
    assert first.wait(timeout=300) == 0
    assert len(engine.read_results(out)) == 8


@pytest.mark.slow
def test_a_tiny_sweep_gives_the_same_rows_on_ray_as_on_local_processes_and_the_same_one_line_refusal(tmp_path):
    from selfrescue_mj.experiments.sweeps.backends import RayBackend

    spec = tiny_spec(grid=({"reward": ("standard", "heuristic"), "bins": (10,)},), seeds=2, starts=3,
                     base={"env_id": PAPER, "episodes": 15})
    rover = SweepSpec(base={"env_id": ROVER, "episodes": 1, "max_steps": 120}, seeds=2)
    with LocalBackend(2) as backend:
        local = engine.run_sweep(spec, tmp_path / "local", backend, progress=False)
        local_rover = engine.run_sweep(rover, tmp_path / "local_rover", backend, progress=False)
    # A run folder planted as a symbolic link to another run: refused, the other run untouched.
    refused = tiny_spec(seeds=1, save_runs=True)
    victim, planted = tmp_path / "victim", tmp_path / "planted"
    train(refused.tasks()[0].config, victim, progress=False)
    before = {p.name: p.read_bytes() for p in victim.iterdir()}
    engine.SweepFolder(planted, refused).close()
    (planted / engine.RUNS_DIR).mkdir()
    (planted / engine.RUNS_DIR / refused.tasks()[0].key).symlink_to(victim)
    backend = RayBackend(jobs=2)  # one Ray instance for the three sweeps: starting one takes seconds
    try:
        on_ray = engine.run_sweep(spec, tmp_path / "ray", backend, progress=False)
        on_ray_rover = engine.run_sweep(rover, tmp_path / "ray_rover", backend, progress=False)
        # The local Ray instance listens on loopback only (IPv4, or IPv4-mapped in tcp6).
        sockets = listening(descendants(os.getpid()))
        assert len(sockets) >= 4
        assert all(address in ("127.0.0.1", "0000000000000000FFFF00000100007F") for _, address, _ in sockets), sockets
        with pytest.raises(ValueError) as err:
            engine.run_sweep(refused, planted, backend, progress=False)
    finally:
        backend.close()
    assert without_timing(on_ray) == without_timing(local) and len(local) == 4
    assert without_timing(on_ray_rover) == without_timing(local_rover) and len(local_rover) == 2
    assert "is a symbolic link; refusing to follow it" in str(err.value) and len(str(err.value).splitlines()) == 1
    assert {p.name: p.read_bytes() for p in victim.iterdir()} == before  # the lock file included: the sweep never took it


# --- the commands ----------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.subprocess
def test_sweep_command_prints_a_table_per_grid_and_resumes_to_print_it_again(script, tmp_path):
    args = ("sweep.py", "--env", PAPER, "--reward", "standard", "--bins", 10, 20, "--epsilon", 0.1, 0.3, "--episodes", 30,
            "--seeds", 3, "--stop-at-first-escape", "--rows", "bins", "--jobs", 1, "--out", tmp_path / "s", "--quiet")
    first = script(*args, "--json", tmp_path / "s.json")
    assert "epsilon 0.1" in first.stdout and "epsilon 0.3" in first.stdout
    cells = json.loads((tmp_path / "s.json").read_text())["cells"]
    assert sorted((c["bins"], c["epsilon"]) for c in cells) == [(10, 0.1), (10, 0.3), (20, 0.1), (20, 0.3)]
    assert all(c["runs"] == 3 and len(c["trials"]) == 3 for c in cells)
    again = script(*args)
    assert "12 runs, 12 done before" in again.stdout
    assert again.stdout.splitlines()[1:] == first.stdout.splitlines()[1:]  # the same table, from the results file


@pytest.mark.subprocess
@pytest.mark.slow
def test_compare_command_reports_both_rewards_and_keeps_run_folders(script, tmp_path):
    out = tmp_path / "cmp.json"
    script("compare_rewards.py", "--env", PAPER, "--seeds", 3, "--episodes", 8, "--starts", 5, "--jobs", 1,
           "--out", tmp_path / "runs", "--json", out)
    report = json.loads(out.read_text())
    assert {r["reward"] for r in report["runs"]} == {"heuristic", "standard"} and len(report["runs"]) == 6
    summary = report["summary"]
    assert summary["heuristic"]["median_trials_to_first_escape"] == 1.0  # the heuristic escapes in its first trial
    assert 0.0 < summary["p_heuristic_escapes_in_fewer_trials"] <= 1.0
    assert summary["minimum_time_bottom_steps"] == 103
    folders = sorted((tmp_path / "runs" / engine.RUNS_DIR).iterdir())
    assert len(folders) == 6
    proc = script("evaluate.py", folders[0], "--starts", 2, "--json", "-")
    assert json.loads(proc.stdout)["episodes_trained"] == 8


@pytest.mark.subprocess
@pytest.mark.slow
def test_compare_runs_held_out_seeds_from_first_seed(script, tmp_path):
    out = tmp_path / "cmp.json"
    script("compare_rewards.py", "--env", PAPER, "--rewards", "heuristic", "energy_progress", "--seeds", 2, "--first-seed", 100,
           "--episodes", 3, "--starts", 3, "--jobs", 1, "--out", tmp_path / "runs", "--json", out)
    report = json.loads(out.read_text())
    assert sorted(r["seed"] for r in report["runs"] if r["reward"] == "energy_progress") == [100, 101]
    assert 0.0 < report["summary"]["p_energy_progress_policy_faster_than_heuristic"] <= 1.0


@pytest.mark.subprocess
@pytest.mark.parametrize("args, message", [
    (["--first-seed", -3], "first_seed must be a whole number of at least 0"),
    (["--rewards", "heuristic", "bogus"], "unknown reward 'bogus'"),
    (["--rewards", "heuristic", "heuristic"], "names a reward twice"),
    (["--starts", 0], "starts"),
    (["--seeds", 0], "seeds must be a whole number of at least 1"),
])
@pytest.mark.slow
def test_compare_refuses_bad_input_before_writing_anything(script, tmp_path, args, message):
    proc = script("compare_rewards.py", "--env", PAPER, "--episodes", 2, "--jobs", 1, "--out", tmp_path / "runs", *args, check=False)
    assert_one_line_error(proc, message)
    assert not (tmp_path / "runs").exists()


def test_results_rows_have_every_column_in_order(tmp_path):
    engine.run_sweep(tiny_spec(seeds=1), tmp_path / "sweep", LocalBackend(1), progress=False)
    with open(tmp_path / "sweep" / engine.RESULTS_FILE, newline="") as f:
        assert tuple(next(csv.reader(f))) == engine.COLUMNS
