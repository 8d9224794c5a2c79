"""scripts/train.py and scripts/evaluate.py as a user runs them: outputs, determinism, resume, errors."""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
from conftest import PAPER, assert_one_line_error, start_script

pytestmark = pytest.mark.subprocess  # every test runs train.py or evaluate.py as a user does


def paper_run(script, out, *extra):
    return script("train.py", "--env", PAPER, "--reward", "heuristic", "--bins", 20, "--seed", 0, "--out", out, "--quiet", *extra)


def table_arrays(path):
    with np.load(path, allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


def metrics_without_wall(run_dir):
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k != "wall_seconds"} for row in csv.DictReader(f)]


@pytest.mark.slow
def test_smoke_run_writes_config_metrics_and_table_and_escapes_quickly(script, tmp_path):
    out = tmp_path / "run"
    proc = paper_run(script, out, "--episodes", 50)
    assert "done: 50 episodes" in proc.stdout
    config = json.loads((out / "config.json").read_text())["config"]
    assert config["env_id"] == PAPER and config["bins"] == [20, 20] and config["alpha"] == 0.5
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [int(r["episode"]) for r in rows] == list(range(50))
    assert set(rows[0]) == {"episode", "steps", "escaped", "return", "epsilon", "wall_seconds"}
    report = json.loads(script("evaluate.py", out, "--starts", 20, "--json", "-").stdout)
    assert report["bottom_escaped"] and report["bottom_steps"] <= 130
    for key in ("success_rate", "mean_steps", "median_steps"):
        assert key in report
    full = tmp_path / "eval.json"
    script("evaluate.py", out, "--starts", 20, "--json", full)
    assert len(json.loads(full.read_text())["episodes"]) == 20


@pytest.mark.slow
def test_same_seed_gives_identical_table_and_metrics(script, tmp_path):
    paper_run(script, tmp_path / "a", "--episodes", 30)
    paper_run(script, tmp_path / "b", "--episodes", 30)
    a, b = table_arrays(tmp_path / "a" / "q_table.npz"), table_arrays(tmp_path / "b" / "q_table.npz")
    assert a.keys() == b.keys() == {"q", "header", "rng_state"}
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert metrics_without_wall(tmp_path / "a") == metrics_without_wall(tmp_path / "b")
    paper_run(script, tmp_path / "c", "--episodes", 30, "--seed", 1)
    assert not np.array_equal(table_arrays(tmp_path / "c" / "q_table.npz")["q"], a["q"])


def _start_long_run(out, episodes):
    # Random actions (epsilon 1) rarely escape, so each of these trials runs its 1000 steps: about
    # 4 ms each, a run long enough to be stopped part-way however fast training has become.
    return start_script("train.py", "--env", PAPER, "--reward", "standard", "--epsilon", 1, "--bins", "20", "--seed", "3", "--episodes", episodes,
                        "--checkpoint-every", "5", "--out", out, "--quiet", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_rows(out, rows, proc, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (out / "q_table.npz").exists() and len(list(csv.DictReader(open(out / "metrics.csv")))) >= rows:
            return
        assert proc.poll() is None, "training finished before it could be stopped"
        time.sleep(0.02)
    raise AssertionError("no checkpoint appeared")


def _read_until(stream, text: str, timeout: float) -> str:
    """What ``stream`` (a child's pipe) says up to and including the first line holding ``text``,
    read no further (the rest is the caller's); AssertionError if not said within ``timeout`` seconds."""
    seen: list[str] = []

    def read() -> None:
        for line in iter(stream.readline, ""):
            seen.append(line)
            if text in line:
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout)
    if reader.is_alive() or not seen or text not in seen[-1]:
        raise AssertionError(f"no {text!r} within {timeout} s: {''.join(seen)!r}")
    return "".join(seen)


@pytest.mark.slow
@pytest.mark.subprocess
def test_sigkilled_run_resumes_to_the_same_table_as_an_uninterrupted_one(script, tmp_path):
    episodes = 300
    killed = tmp_path / "killed"
    proc = _start_long_run(killed, episodes)
    _wait_for_rows(killed, 10, proc)
    proc.kill()
    proc.wait()
    done_before = len(list(csv.DictReader(open(killed / "metrics.csv"))))
    assert 0 < done_before < episodes
    for name in ("config.json", "metrics.csv", "q_table.npz"):  # whole files, whatever the moment of the kill
        assert (killed / name).stat().st_size > 0
    script("train.py", "--resume", killed, "--quiet")
    whole = _start_long_run(tmp_path / "whole", episodes)
    assert whole.wait(timeout=300) == 0
    a, b = table_arrays(killed / "q_table.npz"), table_arrays(tmp_path / "whole" / "q_table.npz")
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert metrics_without_wall(killed) == metrics_without_wall(tmp_path / "whole")


@pytest.mark.slow
@pytest.mark.subprocess
def test_ctrl_c_saves_and_exits_cleanly_and_the_run_resumes(script, tmp_path):
    out = tmp_path / "run"
    proc = _start_long_run(out, 300)
    _wait_for_rows(out, 5, proc)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted:" in stdout
    rows = len(list(csv.DictReader(open(out / "metrics.csv"))))
    with np.load(out / "q_table.npz", allow_pickle=False) as data:
        assert json.loads(str(data["header"]))["metadata"]["episodes_done"] == rows
    proc = script("train.py", "--resume", out, "--episodes", rows + 3, "--quiet")
    assert f"done: {rows + 3} episodes" in proc.stdout


@pytest.mark.slow
def test_a_second_ctrl_c_abandons_the_trial_in_one_line_and_the_last_checkpoint_stands(script, tmp_path):
    out = tmp_path / "run"
    # No motor: the car never escapes, so every trial runs all its 100,000 steps (a second or more;
    # random steps could escape at any moment and end the trial before the second Ctrl-C).
    proc = start_script("train.py", "--env", PAPER, "--reward", "standard", "--motor-force", 0, "--max-steps", 100_000, "--seed", 3,
                        "--episodes", 100, "--checkpoint-every", 1, "--out", out, "--quiet", stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                        text=True)
    _wait_for_rows(out, 1, proc)
    time.sleep(0.3)  # into the second trial: a Ctrl-C between two trials stops the run with no trial to abandon
    proc.send_signal(signal.SIGINT)
    # The second Ctrl-C only once the first was handled: two signals that arrive before Python runs
    # its handler are one, and under load that was the whole run's luck.
    first = _read_until(proc.stderr, "stopping after this episode", timeout=120)
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=60)
    stderr = first + rest
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr
    assert stderr.strip().splitlines()[-1] == "train.py: interrupted"
    done = len(list(csv.DictReader(open(out / "metrics.csv"))))
    with np.load(out / "q_table.npz", allow_pickle=False) as data:  # the last checkpoint, whole
        assert json.loads(str(data["header"]))["metadata"]["episodes_done"] == done >= 1


@pytest.mark.parametrize(
    "args, message",
    [
        (["--bins", "1"], "bins must be an int >= 2"),
        (["--bins", "20", "20", "20"], "--bins takes one or two numbers, got 3"),
        (["--alpha", "0"], "alpha must be in (0, 1]"),
        (["--alpha", "1.5"], "alpha must be in (0, 1]"),
        (["--gamma", "1.2"], "gamma must be in [0, 1]"),
        (["--env", "CartPole-v1"], "unknown env 'CartPole-v1'"),
        (["--reward", "shaped"], "unknown reward 'shaped'"),
        (["--episodes", "0"], "episodes must be a whole number in [1, 10,000,000], got 0"),
        (["--seed", "-1"], "seed must be a whole number in [0, "),
        (["--alpha", "fast"], "invalid float value"),
        (["--scale", "3"], "PaperMountainCar-v0 takes no option scale"),
    ],
)
@pytest.mark.slow
def test_bad_arguments_exit_with_one_clear_line(script, tmp_path, args, message):
    proc = script("train.py", "--env", PAPER, "--out", tmp_path / "run", *args, check=False)
    assert_one_line_error(proc, message)
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_an_out_folder_holding_another_run_is_refused_and_left_intact(script, tmp_path):
    out = tmp_path / "run"
    paper_run(script, out, "--episodes", 5)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = script("train.py", "--env", PAPER, "--out", out, "--episodes", 5, "--quiet", check=False)
    assert proc.returncode == 2 and "already holds a run" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.slow
def test_evaluate_refuses_a_table_that_does_not_fit(script, tmp_path):
    out = tmp_path / "run"
    paper_run(script, out, "--episodes", 3)
    config = json.loads((out / "config.json").read_text())
    config["config"]["bins"] = [10, 10]
    (out / "config.json").write_text(json.dumps(config))
    proc = script("evaluate.py", out, check=False)
    assert proc.returncode == 2 and "does not fit this env" in proc.stderr and "bins" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    proc = script("evaluate.py", tmp_path / "nothing", check=False)
    assert proc.returncode == 2 and "nothing does not exist" in proc.stderr
    (tmp_path / "empty").mkdir()
    proc = script("evaluate.py", tmp_path / "empty", check=False)
    assert proc.returncode == 2 and "holds no run" in proc.stderr


@pytest.mark.slow
def test_default_run_trains_the_rover_through_the_paper_state_grid(script, tmp_path):
    out = tmp_path / "rover"
    proc = script("train.py", "--episodes", 3, "--max-steps", 300, "--scale", 3.5, "--out", out, "--quiet")
    assert "done: 3 episodes" in proc.stdout
    config = json.loads((out / "config.json").read_text())["config"]
    assert config["env_id"] == "selfrescue_mj/PitEscape-v1" and config["env_kwargs"] == {"scale": 3.5}
    with np.load(out / "q_table.npz", allow_pickle=False) as data:
        assert data["q"].shape == (400, 3) and np.any(data["q"] != 0)
    report = json.loads(script("evaluate.py", out, "--starts", 2, "--json", "-").stdout)
    assert report["env_id"] == "selfrescue_mj/PitEscape-v1" and report["rocking"]["bottom_escaped"]


@pytest.mark.slow
@pytest.mark.subprocess
def test_a_randomised_run_records_what_each_episode_drew(script, tmp_path):
    from selfrescue_mj.core.trajectory import load_trajectory

    out = tmp_path / "randomised"
    script("train.py", "--randomize", "thrust_to_weight=0.35:0.45,friction=1:1.5", "--episodes", 2, "--max-steps", 60,
           "--out", out, "--rerun", "--quiet")
    config = json.loads((out / "config.json").read_text())["config"]
    assert config["env_kwargs"] == {"randomize": {"friction": [1.0, 1.5], "thrust_to_weight": [0.35, 0.45]}}
    drawn = [load_trajectory(path)[1]["physics"] for path in sorted((out / "episodes").glob("*.npz"))]
    assert len(drawn) == 2 and drawn[0] != drawn[1]
    assert all(0.35 <= d["thrust_to_weight"] <= 0.45 and 1.0 <= d["friction"] <= 1.5 for d in drawn)


@pytest.mark.slow
@pytest.mark.subprocess
def test_rerun_on_resume_writes_a_new_recording_and_never_overwrites(script, tmp_path):
    out = tmp_path / "run"
    paper_run(script, out, "--episodes", 12, "--rerun")
    first = (out / "train.rrd").read_bytes()
    script("train.py", "--resume", out, "--episodes", 15, "--rerun", "--quiet")
    assert (out / "train.rrd").read_bytes() == first and (out / "train.1.rrd").stat().st_size > 0
    proc = script("train.py", "--resume", out, "--episodes", 16, "--rerun", out / "train.rrd", "--quiet", check=False)
    assert proc.returncode == 2 and "exists" in proc.stderr and (out / "train.rrd").read_bytes() == first
    proc = script("train.py", "--env", PAPER, "--out", out, "--episodes", 3, "--rerun", "--quiet", check=False)
    assert proc.returncode == 2 and "already holds a run" in proc.stderr
    assert not (out / "train.2.rrd").exists()


@pytest.mark.slow
def test_resume_refuses_settings_that_differ_from_the_run_and_changes_nothing(script, tmp_path):
    out = tmp_path / "run"
    paper_run(script, out, "--episodes", 12)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".lock"}
    proc = script("train.py", "--resume", out, "--reward", "standard", "--alpha", "0.3", "--episodes", 20, check=False)
    assert_one_line_error(proc, "was started with other settings")
    assert "reward: 'heuristic' -> 'standard'" in proc.stderr and "alpha: 0.5 -> 0.3" in proc.stderr
    proc = script("train.py", "--resume", out, "--episodes", 5, check=False)
    assert_one_line_error(proc, "has 12 episodes done; 5 would shorten it")
    proc = script("train.py", "--resume", out, "--lam", "0.9", "--episodes", 20, check=False)  # Sarsa's default, which q_learning never used
    assert_one_line_error(proc, "q_learning has no traces")
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".lock"} == before
    proc = script("train.py", "--resume", out, "--reward", "heuristic", "--episodes", 14, "--quiet")  # the same settings are fine
    assert "done: 14 episodes" in proc.stdout


@pytest.mark.slow
def test_sarsa_lambda_trains_through_the_same_command_and_resumes_to_the_same_weights(script, tmp_path):
    common = ("--env", PAPER, "--preset", "sarsa_lambda", "--seed", 4, "--quiet")
    script("train.py", *common, "--episodes", 12, "--out", tmp_path / "part")
    script("train.py", "--resume", tmp_path / "part", "--episodes", 25, "--quiet")
    script("train.py", *common, "--episodes", 25, "--out", tmp_path / "whole")
    part, whole = table_arrays(tmp_path / "part" / "q_table.npz"), table_arrays(tmp_path / "whole" / "q_table.npz")
    assert part.keys() == whole.keys()
    for key in part:
        np.testing.assert_array_equal(part[key], whole[key])
    assert metrics_without_wall(tmp_path / "part") == metrics_without_wall(tmp_path / "whole")
    report = json.loads(script("evaluate.py", tmp_path / "whole", "--starts", 10, "--json", "-").stdout)
    assert report["bottom_escaped"] and report["bottom_steps"] <= 150 and report["success_rate"] == 1.0
    config = json.loads((tmp_path / "whole" / "config.json").read_text())["config"]
    assert config["learner"] == "sarsa_lambda" and config["alpha"] == 1.5 and config["gamma"] == 1.0
    script("replay.py", tmp_path / "whole", "--save", tmp_path / "whole.rrd")


@pytest.mark.slow
def test_the_near_optimal_preset_settles_within_five_percent_of_minimum_time_on_a_held_out_seed(script, tmp_path):
    # Seed 100, held out from the tuning on seeds 0-19, against the minimum 103 (seeds 100-139:
    # docs/NEAR_OPTIMAL.md). The command runs the preset for 300 trials (its Python loop takes 25 s for
    # the 6,000); the 6,000 run in the compiled learner, the same runs to the bit (test_compiled_options).
    from selfrescue_mj.training import compiled
    from selfrescue_mj.training.config import PRESETS, TrainConfig
    from selfrescue_mj.training.evaluation import evaluate_policy

    out = tmp_path / "near"
    script("train.py", "--env", PAPER, "--preset", "near_optimal", "--seed", 100, "--episodes", 300, "--out", out, "--quiet")
    config = json.loads((out / "config.json").read_text())["config"]
    assert (config["reward"], config["alpha"], config["epsilon"], config["episodes"], config["select_every"]) == (
        "energy", 0.3, 0.05, 300, 100)
    report = json.loads(script("evaluate.py", out, "--json", "-").stdout)
    assert report["minimum_time"]["bottom_ratio"] == report["bottom_steps"] / 103
    assert json.loads((out / "metrics.csv").read_text().splitlines()[1].split(",")[2]) == 1  # escaped in the first trial
    preset = TrainConfig(env_id=PAPER, seed=100, **PRESETS["near_optimal"])
    assert preset.episodes == 6000
    (result,) = compiled.train_runs([preset])
    policy = result.learner()
    policy.rng = np.random.default_rng(preset.seed)  # ties seeded as evaluate_run seeds them
    settled = evaluate_policy(preset, policy, starts=10, rocking=False)
    assert settled["bottom_escaped"] and settled["bottom_steps"] <= 1.05 * 103


