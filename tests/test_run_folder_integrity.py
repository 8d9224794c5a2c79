"""A run folder against hand edits, deleted locks, killed writers and folders that are not runs: one line, nothing written, nothing lost."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import PAPER, assert_one_line_error, run_script

from selfrescue_mj.learners.q_learning import QLearner
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.training.run import train


def snapshot(folder) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file() and p.name != runs.LOCK_FILE}


@pytest.fixture
def run_dir(tmp_path):
    """A finished 12-trial run of the paper's model (alpha 0.5)."""
    out = tmp_path / "run"
    train(TrainConfig(env_id=PAPER, reward="standard", episodes=12, seed=0, alpha=0.5), out, progress=False)
    return out


def dead_pid() -> int:
    """The pid of a process that has ended (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def rewrite_header(path, **changes) -> None:
    """The table at ``path`` saved again with its metadata changed (None: the key removed)."""
    learner, meta = QLearner.load(path)
    meta = {**meta, **changes}
    learner.save(path, {k: v for k, v in meta.items() if v is not None})


# --- case 4: config.json and the table disagree -------------------------------------------------
@pytest.mark.slow
@pytest.mark.subprocess
def test_a_config_whose_alpha_differs_from_the_tables_is_one_line_naming_both_for_resume_and_evaluate(run_dir):
    record = json.loads((run_dir / runs.CONFIG_FILE).read_text())
    record["config"]["alpha"] = 0.9
    (run_dir / runs.CONFIG_FILE).write_text(json.dumps(record))
    before = snapshot(run_dir)
    for command in (("train.py", "--resume", run_dir, "--episodes", 20, "--quiet"), ("evaluate.py", run_dir, "--starts", 2)):
        assert_one_line_error(run_script(*command, check=False), "alpha is 0.9 in config.json but 0.5 in the table")
    assert snapshot(run_dir) == before


# --- case 10: a damaged header or config is one line, caught before anything is written ----------
@pytest.mark.subprocess
@pytest.mark.parametrize("changes, message", [
    ({"episodes_done": -5}, "episodes_done is -5, not a whole number"),
    ({"episodes_done": None}, "episodes_done is None, not a whole number"),
    ({"episodes_done": "12"}, "episodes_done is '12', not a whole number"),
])
@pytest.mark.slow
def test_a_table_header_with_a_bad_or_missing_episodes_done_is_one_line_and_nothing_is_written(run_dir, changes, message):
    (run_dir / runs.PREVIOUS_TABLE_FILE).unlink(missing_ok=True)  # no checkpoint to fall back to
    rewrite_header(run_dir / runs.TABLE_FILE, **changes)
    before = snapshot(run_dir)  # a resume to 20 trials would rewrite config.json first, were the header not checked
    for command in (("train.py", "--resume", run_dir, "--episodes", 20, "--quiet"), ("evaluate.py", run_dir, "--starts", 2)):
        assert_one_line_error(run_script(*command, check=False), message)
    assert snapshot(run_dir) == before


@pytest.mark.slow
@pytest.mark.parametrize("field, text", [("bins", "[Infinity, 10]"), ("bins", "1e999"), ("max_steps", "NaN"), ("alpha", "-Infinity")])
def test_a_config_json_holding_infinity_or_nan_is_one_line(run_dir, field, text):
    path = run_dir / runs.CONFIG_FILE
    record = json.loads(path.read_text())
    record["config"][field] = "@"
    path.write_text(json.dumps(record).replace('"@"', text))
    with pytest.raises(runs.RunError, match=r"config\.json is not"):
        runs.load_config(run_dir)


# --- case 7: a lock that deleting its file does not break ----------------------------------------
def test_deleting_the_lock_file_of_a_held_run_lets_no_second_writer_in(run_dir):
    with runs.RunLock(run_dir):
        os.unlink(run_dir / runs.LOCK_FILE)
        with pytest.raises(runs.RunError, match="is in use by another process"):
            runs.RunLock(run_dir)
    with runs.RunLock(run_dir):  # free again once released
        pass


@pytest.mark.slow
@pytest.mark.subprocess
def test_deleting_the_lock_file_of_a_held_run_keeps_out_a_resume_in_another_process(run_dir):
    before = snapshot(run_dir)
    with runs.RunLock(run_dir):
        os.unlink(run_dir / runs.LOCK_FILE)
        proc = run_script("train.py", "--resume", run_dir, "--episodes", 20, "--quiet", check=False)
    assert_one_line_error(proc, "is in use by another process")
    assert snapshot(run_dir) == before


def test_a_run_folder_that_is_a_symlink_is_refused(run_dir, tmp_path):
    link = tmp_path / "link"
    link.symlink_to(run_dir)
    with pytest.raises(runs.RunError, match="is a symbolic link"):
        runs.RunLock(link)


# --- case 12: what a killed writer left, and folders that are not runs ----------------------------
def test_the_next_lock_holder_removes_the_temporary_files_of_dead_writers_only(run_dir):
    dead, live = f".q_table.npz.{dead_pid()}.0123abcd.tmp", f".metrics.csv.{os.getpid()}.89abcdef.tmp"
    for name in (dead, live):
        (run_dir / name).write_bytes(b"half a checkpoint")
    with runs.RunLock(run_dir):
        assert not os.path.lexists(run_dir / dead) and (run_dir / live).is_file()
    _, meta = runs.load_table(run_dir, runs.load_config(run_dir))
    assert meta["episodes_done"] == 12


@pytest.mark.slow
@pytest.mark.subprocess
def test_train_out_into_a_folder_holding_other_files_or_a_sweep_is_refused(tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine\n")
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "sweep.json").write_text("{}\n")
    (sweep / "results.csv").write_text("")
    for out, message in ((other, "holds other files (notes.txt) and no run"), (sweep, "is a sweep's folder, not a run's")):
        before = snapshot(out)
        proc = run_script("train.py", "--env", PAPER, "--episodes", 2, "--out", out, "--quiet", check=False)
        assert_one_line_error(proc, message)
        assert snapshot(out) == before and not (out / runs.LOCK_FILE).exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    run_script("train.py", "--env", PAPER, "--episodes", 2, "--out", empty, "--quiet")  # an empty folder takes a run
    assert (empty / runs.TABLE_FILE).is_file()
