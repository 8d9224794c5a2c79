"""Bad input and hostile conditions, as a user or an adversary meets them: one line, a non-zero status, nothing written, nothing lost."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from conftest import PAPER, ROVER, assert_one_line_error, run_script, start_script
from hypothesis import given, settings
from hypothesis import strategies as st

from selfrescue_mj.core.files import write_atomic, write_text_atomic
from selfrescue_mj.core.terrain import GRAVITY, V_MAX, X_GOAL, X_MIN
from selfrescue_mj.learners.q_learning import QLearner, QLearningConfig
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.evaluation import evaluate_run

pytestmark = pytest.mark.subprocess


def paper_run(out, *extra, episodes=12):
    return run_script("train.py", "--env", PAPER, "--reward", "standard", "--seed", 0, "--episodes", episodes, "--out", out, "--quiet", *extra)


def snapshot(folder) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file() and p.name != runs.LOCK_FILE}


def tables(path):
    with np.load(path, allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


# --- a run folder has one writer -------------------------------------------------------------------
@pytest.mark.slow
def test_two_trainings_on_one_folder_one_runs_and_the_other_is_refused_ten_times_over(tmp_path):
    for attempt in range(10):
        out = tmp_path / f"race{attempt}"
        procs = [start_script("train.py", "--env", PAPER, "--reward", "standard", "--episodes", 60 - 10 * s, "--seed", s, "--out", out,
                              "--quiet", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for s in (0, 1)]
        results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
        statuses = sorted(status for status, _ in results)
        assert statuses == [0, 2], results
        loser = next(err for status, err in results if status == 2)
        assert "is in use by another process (pid" in loser or "already holds a run" in loser, loser
        # The folder is the winner's, whole: its config, its table and its metrics agree.
        config = runs.load_config(out)
        _, meta = runs.load_table(out, config)
        assert meta["seed"] == config.seed and meta["episodes_done"] == config.episodes == len(runs.read_metrics(out))


@pytest.mark.slow
def test_a_folder_held_by_one_process_is_refused_to_another_naming_the_holder(tmp_path):
    out = tmp_path / "run"
    paper_run(out)
    before = snapshot(out)
    with runs.RunLock(out):
        proc = run_script("train.py", "--resume", out, "--episodes", 20, "--quiet", check=False)
    assert_one_line_error(proc, f"is in use by another process (pid {os.getpid()})")
    assert snapshot(out) == before
    assert "done: 20 episodes" in run_script("train.py", "--resume", out, "--episodes", 20, "--quiet").stdout  # free again


@pytest.mark.slow
def test_two_resumes_of_one_run_one_goes_on_the_other_is_refused(tmp_path):
    out = tmp_path / "run"
    paper_run(out, episodes=10)
    procs = [start_script("train.py", "--resume", out, "--episodes", 150, "--quiet", stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True) for _ in range(2)]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    assert sorted(status for status, _ in results) == [0, 2], results
    assert any("is in use by another process" in err or "already has its 150 episodes" in err for _, err in results) or \
        sum(status == 0 for status, _ in results) == 1
    whole = tmp_path / "whole"
    paper_run(whole, episodes=150)
    np.testing.assert_array_equal(tables(out / runs.TABLE_FILE)["q"], tables(whole / runs.TABLE_FILE)["q"])


@pytest.mark.slow
def test_a_symlink_where_a_run_file_belongs_is_refused_and_its_target_untouched(tmp_path):
    out = tmp_path / "run"
    paper_run(out)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    # A planted temporary name: the writer's own temporary names are random and made with O_EXCL.
    (out / "metrics.csv.tmp").symlink_to(victim)
    proc = run_script("train.py", "--resume", out, "--episodes", 20, "--quiet")
    assert "done: 20 episodes" in proc.stdout and victim.read_text() == "precious\n"
    os.unlink(out / runs.METRICS_FILE)
    (out / runs.METRICS_FILE).symlink_to(victim)
    proc = run_script("train.py", "--resume", out, "--episodes", 30, "--quiet", check=False)
    assert_one_line_error(proc, "metrics.csv is a symbolic link; refusing to follow it")
    assert victim.read_text() == "precious\n"


# --- damaged files -------------------------------------------------------------------------------------
def _damage(path, how):
    data = bytearray(path.read_bytes())
    if how == "truncated":
        path.write_bytes(bytes(data[: len(data) // 2]))
    else:  # a bit flipped inside the table's compressed member
        info = zipfile.ZipFile(path).getinfo("q.npy")
        data[info.header_offset + 30 + len(info.filename) + 40] ^= 0x10
        path.write_bytes(bytes(data))


@pytest.mark.slow
@pytest.mark.parametrize("how", ["truncated", "bit flipped"])
def test_a_damaged_table_is_one_line_for_evaluate_and_replay_and_resume_falls_back_to_the_last_good(tmp_path, how):
    out = tmp_path / "run"
    paper_run(out, "--checkpoint-every", 5, episodes=20)
    _damage(out / runs.TABLE_FILE, how)
    for command in (("evaluate.py", out), ("replay.py", out)):
        proc = run_script(*command, check=False)
        assert_one_line_error(proc, "q_table.npz")
        assert "q_table.prev.npz holds the checkpoint before it" in proc.stderr
    proc = run_script("train.py", "--resume", out, "--episodes", 30, "--quiet")
    assert "falling back to the checkpoint before it" in proc.stderr and "done: 30 episodes" in proc.stdout
    whole = tmp_path / "whole"
    paper_run(whole, "--checkpoint-every", 5, episodes=30)
    np.testing.assert_array_equal(tables(out / runs.TABLE_FILE)["q"], tables(whole / runs.TABLE_FILE)["q"])
    assert runs.read_metrics(out)[-1]["episode"] == 29


@pytest.mark.parametrize("field, value, message", [
    ("episodes", 30.5, "episodes must be a whole number"),
    ("max_steps", 50.5, "max_steps must be a whole number"),
    ("env_kwargs", [], "env_kwargs must be a mapping"),
    ("alpha", "fast", "alpha must be"),
])
@pytest.mark.slow
def test_a_hand_edited_config_is_one_line_naming_the_field(tmp_path, field, value, message):
    out = tmp_path / "run"
    paper_run(out)
    record = json.loads((out / runs.CONFIG_FILE).read_text())
    record["config"][field] = value
    (out / runs.CONFIG_FILE).write_text(json.dumps(record))
    before = snapshot(out)
    for command in (("evaluate.py", out), ("train.py", "--resume", out, "--episodes", 20)):
        assert_one_line_error(run_script(*command, check=False), message)
    assert snapshot(out) == before


# --- limits ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["--bins", "100000"], "cells, more than the"),
    (["--bins", "6000"], "cells, more than the"),
    (["--env", ROVER, "--scale", "inf"], "scale must be in [2, 8]"),
    (["--env", ROVER, "--scale", "1e300"], "scale must be in [2, 8]"),
    (["--env", ROVER, "--scale", "1e-6"], "scale must be in [2, 8]"),
    (["--env", ROVER, "--scale", "nan"], "scale must be in [2, 8]"),
    (["--episodes", "100000000000"], "episodes must be a whole number in [1, 10,000,000]"),
    (["--max-steps", "0"], "max_steps must be a whole number"),
    (["--q-init", "inf"], "q_init must be a finite number, got inf"),
])
@pytest.mark.slow
def test_values_past_what_the_model_or_memory_allows_are_refused_before_anything_is_written(tmp_path, args, message):
    proc = run_script("train.py", "--env", PAPER, "--out", tmp_path / "run", *args, check=False)
    assert_one_line_error(proc, message)
    assert not (tmp_path / "run").exists()


# --- paths that cannot be written ------------------------------------------------------------------
@pytest.mark.slow
def test_paths_that_are_files_folders_or_under_files_are_one_line(tmp_path):
    out = tmp_path / "run"
    paper_run(out)
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    cases = [
        (("train.py", "--env", PAPER, "--out", a_file), "is a file, not a run folder"),
        (("train.py", "--env", PAPER, "--out", a_file / "run"), "Not a directory"),
        (("evaluate.py", out, "--json", tmp_path), "is a folder"),
        (("evaluate.py", out, "--json", a_file / "x.json"), "no folder"),
        (("replay.py", out, "--save", tmp_path), "is a folder"),
        (("replay.py", out, "--save", a_file / "x.rrd"), "File exists"),
        (("replay.py", out, "--serve", "--web-port", -1), "--web-port must be a port number"),
        (("replay.py", out, "--serve", "--grpc-port", 70000), "--grpc-port must be a port number"),
        (("compare_rewards.py", "--env", PAPER, "--out", a_file), "is a file, not a sweep folder"),
        (("compare_rewards.py", "--env", PAPER, "--episodes", 2, "--seeds", 1, "--out", tmp_path / "c", "--json", tmp_path), "is a folder"),
    ]
    for args, message in cases:
        assert_one_line_error(run_script(*args, check=False), message)
    assert a_file.read_text() == "x" and not (tmp_path / "c").exists()


@pytest.fixture
def read_only(tmp_path):
    """A folder on a read-only file system (a tmpfs remounted read-only): needs root to mount."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a read-only file system needs root")
    folder = tmp_path / "ro"
    folder.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "none", str(folder)], capture_output=True).returncode != 0:
        pytest.skip("this machine does not let root mount a tmpfs")
    yield folder
    subprocess.run(["umount", "-l", str(folder)], capture_output=True)


@pytest.mark.slow
def test_a_read_only_run_is_one_line_for_every_command_that_writes(tmp_path, read_only):
    out = read_only / "run"
    paper_run(out)
    subprocess.run(["mount", "-o", "remount,ro", str(read_only)], check=True)
    before = snapshot(out)
    for args, message in [
        (("train.py", "--resume", out, "--episodes", 20), "Read-only file system"),
        (("train.py", "--env", PAPER, "--out", read_only / "new"), "Read-only file system"),
        (("replay.py", out), "cannot write in"),
        (("evaluate.py", out, "--json", out / "report.json"), "cannot write in"),
    ]:
        assert_one_line_error(run_script(*args, check=False), message)
    assert snapshot(out) == before
    proc = run_script("evaluate.py", out, "--starts", 3)  # reading needs no writing
    assert "greedy policy from the bottom" in proc.stdout


# --- replays -------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_replay_never_overwrites_and_refuses_an_episode_of_another_env(tmp_path):
    out = tmp_path / "run"
    paper_run(out, "--rerun")
    run_script("replay.py", out)
    run_script("replay.py", out)
    assert (out / "replay.rrd").is_file() and (out / "replay.1.rrd").is_file()
    first = (out / "replay.rrd").read_bytes()
    assert_one_line_error(run_script("replay.py", out, "--save", out / "replay.rrd", check=False), "exists; choose another --save")
    assert (out / "replay.rrd").read_bytes() == first
    run_script("replay.py", out, "--save", out / "replay.rrd", "--force")
    rover = tmp_path / "rover"
    run_script("train.py", "--episodes", 1, "--max-steps", 60, "--out", rover, "--quiet", "--rerun")
    episode = next((rover / "episodes").glob("*.npz"))
    assert_one_line_error(run_script("replay.py", out, "--from-npz", episode, check=False), "is an episode of selfrescue_mj/PitEscape-v1")


@pytest.mark.slow
def test_episodes_saved_across_a_rerun_resume_keep_their_place_and_one_first_escape(tmp_path):
    from selfrescue_mj.core.trajectory import load_trajectory

    out = tmp_path / "run"
    paper_run(out, "--rerun", "--rerun-every", 5, episodes=30)
    run_script("train.py", "--resume", out, "--episodes", 60, "--rerun", "--rerun-every", 5, "--quiet")
    metas = [load_trajectory(p)[1] for p in sorted((out / "episodes").glob("*.npz"))]
    assert sum(m["first_escape"] for m in metas) == 1
    rows = runs.read_metrics(out)
    starts = np.cumsum([0] + [r["steps"] + 1 for r in rows])
    for meta in metas:  # the step each episode starts at on the timeline is the same as without the resume
        assert meta["step0"] == starts[meta["episode"]]
    proc = run_script("replay.py", out, "--from-npz", "--save", tmp_path / "all.rrd")
    assert proc.returncode == 0


# --- sweeps --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["--seeds", 0], "seeds must be a whole number of at least 1"),
    (["--epsilon", 0.1, 2], "epsilon must be in [0, 1], got 2.0"),
    (["--reward", "standard", "bogus"], "unknown reward 'bogus'"),
    (["--spec", "fig5"], "no packaged sweep spec 'fig5'"),
])
@pytest.mark.slow
def test_a_sweep_checks_every_run_before_the_first(tmp_path, args, message):
    options = () if args[0] == "--spec" else ("--env", PAPER, "--episodes", 2)
    proc = run_script("sweep.py", *options, "--jobs", 1, "--out", tmp_path / "s", *args, check=False)
    assert_one_line_error(proc, message)
    assert not (tmp_path / "s").exists()


# --- the rover's starts --------------------------------------------------------------------------------
def test_a_start_too_fast_for_the_ground_is_refused(rover_env):
    with pytest.raises(ValueError, match="leave the ground at once"):
        rover_env.reset(options={"x": 0.352, "v": -0.057})  # the start a soak found flipping
    limit = (GRAVITY / (3 * np.sin(3 * 0.45))) ** 0.5
    rover_env.reset(options={"x": 0.45, "v": -0.99 * limit})
    with pytest.raises(ValueError, match="leave the ground"):
        rover_env.reset(options={"x": 0.45, "v": -1.01 * limit})
    rover_env.reset(options={"x": -0.5, "v": V_MAX})  # the concave valley holds any speed


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(x0=st.floats(X_MIN, X_GOAL, exclude_max=True), v0=st.floats(-V_MAX, V_MAX), seed=st.integers(0, 2**16))
def test_from_any_accepted_start_random_throttle_gives_no_nan_no_warning_and_no_failure(rover_env, x0, v0, seed):
    try:
        rover_env.reset(options={"x": x0, "v": v0})
    except ValueError as err:
        assert "leave the ground" in str(err)
        return
    warnings = [w.number for w in rover_env.data.warning]
    for action in np.random.default_rng(seed).integers(0, 3, size=60):
        obs, _, terminated, _, info = rover_env.step(int(action))
        assert np.isfinite(obs).all() and np.isfinite(rover_env.data.qpos).all()
        assert info["failure"] is None, (x0, v0, info)
        if terminated:
            break
    assert [w.number for w in rover_env.data.warning] == warnings


@pytest.mark.slow
def test_a_soak_of_ten_thousand_decisions_sees_no_warning_nan_failure_or_turn():
    from selfrescue_mj.envs.soak import soak

    report = soak(10_000, seed=0)
    assert report.decisions == 10_000 and report.episodes >= 5
    assert report.nan_states == 0 and not report.mujoco_warnings and not report.failures, report.lines()
    assert report.turned == 0 and 0.0 < report.largest_heading < 10.0, report.lines()


# --- writes that fail part-way leave the old file ------------------------------------------------------
def test_a_writer_raising_part_way_leaves_the_old_file_and_no_other(tmp_path):
    target = tmp_path / "file.txt"
    write_text_atomic(target, "old\n")

    def half(f):
        f.write(b"new, but")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError):
        write_atomic(target, half)
    assert target.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["file.txt"]


def test_a_table_save_that_fails_part_way_leaves_the_last_table_loadable(tmp_path, monkeypatch):
    path = tmp_path / "q.npz"
    agent = QLearner(4, 3, QLearningConfig(), np.random.default_rng(0))
    agent.save(path, {"episodes_done": 1})
    good = path.read_bytes()

    def broken_savez(f, **arrays):
        f.write(b"PK\x03\x04 half a zip")
        raise OSError("no space left on device")

    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(OSError):
        agent.save(path, {"episodes_done": 2})
    assert path.read_bytes() == good and [p.name for p in tmp_path.iterdir()] == ["q.npz"]
    assert QLearner.load(path)[1] == {"episodes_done": 1}


@pytest.mark.slow
def test_metrics_and_config_writes_that_fail_part_way_leave_the_run_as_it_was(tmp_path, monkeypatch):
    out = tmp_path / "run"
    paper_run(out)
    before = snapshot(out)
    config, rows = runs.load_config(out), runs.read_metrics(out)

    def broken_writer(*args, **kwargs):
        raise OSError("no space left on device")

    monkeypatch.setattr(csv, "DictWriter", broken_writer)
    with pytest.raises(OSError):
        runs.write_metrics(out, rows + rows)
    monkeypatch.setattr(json, "dumps", broken_writer)
    with pytest.raises(OSError):
        runs.write_config(out, config)
    assert snapshot(out) == before


@pytest.mark.slow
def test_success_rate_is_the_mean_of_the_starts_outcomes(tmp_path):
    out = tmp_path / "run"
    # A table that escapes from some starts and not others (found by trying: 17 of 20 here).
    run_script("train.py", "--env", PAPER, "--reward", "energy_progress", "--bins", 13, 17, "--epsilon", 0.3, "--alpha", 0.2,
               "--seed", 7, "--episodes", 60, "--out", out, "--quiet")
    report = evaluate_run(out, starts=20, seed=1)
    outcomes = [e["escaped"] for e in report["episodes"]]
    assert len(outcomes) == 20 and 0 < sum(outcomes) < 20
    assert report["success_rate"] == sum(outcomes) / len(outcomes)
    assert report["mean_steps"] == np.mean([e["steps"] for e in report["episodes"]])
