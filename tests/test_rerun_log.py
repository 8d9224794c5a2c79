"""Rerun logging read back from the .rrd: entity paths, rows per episode, x equal to the saved trajectory, blueprint, kills."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
from collections import defaultdict

import mujoco
import numpy as np
import pytest
from conftest import ROOT, SCRIPTS, child_pids, run_script
from rerun.chunk import RrdReader

from selfrescue_mj import rerun_log as rl
from selfrescue_mj.terrain import X_GOAL
from selfrescue_mj.trajectory import load_trajectory
from selfrescue_mj.training import EpisodeResult, TrainConfig, make_env

PAPER = "selfrescue_mj/PaperMountainCar-v0"
ROVER = "selfrescue_mj/PitEscape-v0"


# --- reading .rrd files back (test_replay.py uses these too) ---------------------------------------
def entity_rows(path, *, blueprint: bool = False) -> dict[str, int]:
    """Rows per entity path (without the leading slash) in the recording (or its blueprint)."""
    reader = RrdReader(path)
    store = reader.blueprints()[0] if blueprint else None
    rows: dict[str, int] = defaultdict(int)
    for chunk in reader.stream(store=store):
        rows[chunk.entity_path.lstrip("/")] += chunk.num_rows
    return dict(rows)


def temporal_column(path, entity: str, component: str) -> dict:
    """The temporal rows of one component of ``entity``: step, episode and the values, by step."""
    steps, episodes, values = [], [], []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path.lstrip("/") != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        steps += batch.column("step").to_pylist()
        episodes += batch.column("episode").to_pylist()
        values += batch.column(component).to_pylist()
    order = np.argsort(steps, kind="stable")
    return {"step": np.asarray(steps)[order], "episode": np.asarray(episodes)[order], "values": [values[i] for i in order]}


def scalars(path, entity: str) -> dict:
    """A Scalars entity's rows: step, episode and one float per row."""
    column = temporal_column(path, entity, "Scalars:scalars")
    column["values"] = np.array([v[0] for v in column["values"]], dtype=float)
    return column


def blueprint_views(path) -> list[tuple[str, str]]:
    """(view class, space origin) of every view in the file's blueprint."""
    reader = RrdReader(path)
    views = []
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in batch.schema.names:
            for cls, origin in zip(batch.column("ViewBlueprint:class_identifier").to_pylist(), batch.column("ViewBlueprint:space_origin").to_pylist()):
                views.append((cls[0], origin[0]))
    return views


def metrics(run_dir):
    with open(run_dir / "metrics.csv", newline="") as f:
        return {int(r["episode"]): r for r in csv.DictReader(f)}


# --- a small training run logged with --rerun ------------------------------------------------------
@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """train.py on the paper car, 25 episodes, every 10th logged; the standard reward escapes late,
    so the first escape is an episode of its own."""
    out = tmp_path_factory.mktemp("paper") / "run"
    run_script("train.py", "--env", PAPER, "--reward", "standard", "--episodes", 25, "--seed", 0,
               "--out", out, "--quiet", "--rerun", "--rerun-every", 10, timeout=120)
    return out


def logged_episodes(run_dir) -> list[int]:
    return sorted(int(p.stem.split("_")[1]) for p in (run_dir / rl.EPISODES_DIR).glob("*.npz"))


def test_logged_episodes_are_the_first_every_kth_the_first_escape_and_the_last(paper_run):
    rows = metrics(paper_run)
    first_escape = min(e for e, r in rows.items() if r["escaped"] == "1")
    assert first_escape not in (0, 10, 20, 24), "pick a seed whose first escape is not a scheduled episode"
    assert logged_episodes(paper_run) == sorted({0, 10, 20, 24, first_escape})


def test_rrd_has_every_entity_path(paper_run):
    rows = entity_rows(paper_run / "train.rrd")
    expected = {rl.TERRAIN, rl.GOAL, rl.CAR, rl.TRAIL, rl.PHASE_POLICY, rl.PHASE_VALUE, rl.PHASE_PATH, rl.PHASE_STATE, rl.PHASE_FRAME,
                rl.SERIES_X, rl.SERIES_V, rl.SERIES_ACTION, f"{rl.SERIES_REWARD}/time", rl.EPISODE_STEPS, rl.EPISODE_ESCAPED,
                rl.EPISODE_RETURN, rl.EPISODE_EPSILON, rl.OUTCOMES}
    assert expected <= set(rows), expected - set(rows)


def test_each_logged_episode_has_one_row_per_state_and_per_decision(paper_run):
    rows = metrics(paper_run)
    x = scalars(paper_run / "train.rrd", rl.SERIES_X)
    action = scalars(paper_run / "train.rrd", rl.SERIES_ACTION)
    logged = logged_episodes(paper_run)
    assert set(x["episode"]) == set(logged)
    for episode in logged:
        steps = int(rows[episode]["steps"])
        assert np.sum(x["episode"] == episode) == steps + 1
        assert np.sum(action["episode"] == episode) == steps
    # Episodes never share a step, so each view shows one moment of one episode.
    assert len(np.unique(x["step"])) == len(x["step"])


def test_logged_x_and_actions_equal_the_saved_trajectories(paper_run):
    x = scalars(paper_run / "train.rrd", rl.SERIES_X)
    u = scalars(paper_run / "train.rrd", rl.SERIES_ACTION)
    for episode in logged_episodes(paper_run):
        arrays, meta = load_trajectory(rl.episode_file(paper_run / rl.EPISODES_DIR, episode))
        assert meta["episode"] == episode
        np.testing.assert_array_equal(x["values"][x["episode"] == episode], arrays["x"])
        np.testing.assert_array_equal(u["values"][u["episode"] == episode], arrays["u"])
        assert x["step"][x["episode"] == episode][0] == meta["step0"]
        assert arrays["q"].shape == (400, 3)


def test_each_logged_episode_has_its_own_trail_even_when_sent_together(paper_run):
    trail = temporal_column(paper_run / "train.rrd", rl.TRAIL, "LineStrips3D:strips")
    assert sorted(trail["episode"]) == logged_episodes(paper_run)
    for episode, strips in zip(trail["episode"], trail["values"]):
        arrays, meta = load_trajectory(rl.episode_file(paper_run / rl.EPISODES_DIR, episode))
        np.testing.assert_allclose(np.asarray(strips[0])[:, 0], arrays["x"], rtol=1e-6)  # the car's x, in paper units
    assert list(trail["step"]) == sorted(load_trajectory(rl.episode_file(paper_run / rl.EPISODES_DIR, e))[1]["step0"] for e in trail["episode"])


def test_every_episode_outcome_is_logged_even_when_its_steps_are_not(paper_run):
    rows = metrics(paper_run)
    steps = scalars(paper_run / "train.rrd", rl.EPISODE_STEPS)
    assert list(steps["episode"]) == sorted(rows)
    np.testing.assert_array_equal(steps["values"], [float(rows[e]["steps"]) for e in sorted(rows)])
    assert entity_rows(paper_run / "train.rrd")[rl.OUTCOMES] == len(rows)


def test_blueprint_is_in_the_file_with_3d_phase_and_time_series_views(paper_run):
    views = blueprint_views(paper_run / "train.rrd")
    assert ("3D", rl.WORLD) in views
    assert views.count(("2D", rl.PHASE)) == 2
    assert ("TimeSeries", rl.SERIES_X) in views and ("TimeSeries", rl.SERIES_V) in views


def test_closed_log_has_a_footer(paper_run):
    # LazyStore needs the footer's manifest, written when the logger closes the stream.
    store = RrdReader(paper_run / "train.rrd").store()
    assert len(store) > 0


# --- the logger's choices ----------------------------------------------------------------------
class _Learner:
    q = np.zeros((400, 3))


def test_wants_trajectory_for_every_episode_until_the_first_escape_then_only_scheduled(tmp_path):
    config = TrainConfig(env_id=PAPER, episodes=50)
    logger = rl.TrainingLogger(tmp_path / "t.rrd", config, every=10, background=False)
    try:
        assert all(logger.wants_trajectory(e) for e in range(0, 7))
        logger.on_episode(0, EpisodeResult(5, False, -5.0), None, _Learner())
        logger.on_episode(1, EpisodeResult(5, True, -4.0), None, _Learner())
        assert [e for e in range(2, 50) if logger.wants_trajectory(e)] == [10, 20, 30, 40, 49]
    finally:
        logger.close()


def _gone(pid: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with open(f"/proc/{pid}/stat") as f:
                if f.read().split(")")[-1].split()[0] == "Z":
                    return True
        except FileNotFoundError:
            return True
        time.sleep(0.05)
    return False


def _train_until_logged(out, count):
    cmd = [sys.executable, str(SCRIPTS / "train.py"), "--env", PAPER, "--reward", "standard", "--episodes", "400", "--seed", "3",
           "--out", str(out), "--quiet", "--rerun", "--rerun-every", "2"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while len(list((out / rl.EPISODES_DIR).glob("*.npz"))) < count:
        assert proc.poll() is None and time.monotonic() < deadline, f"training ended before it logged {count} episodes"
        time.sleep(0.02)
    return proc, child_pids(proc.pid)


def _assert_rrd_holds_the_saved_episodes(out, saved):
    x = scalars(out / "train.rrd", rl.SERIES_X)
    assert set(saved) <= set(x["episode"].tolist())
    for episode in saved:
        arrays, _ = load_trajectory(rl.episode_file(out / rl.EPISODES_DIR, episode))
        np.testing.assert_array_equal(x["values"][x["episode"] == episode], arrays["x"])


def test_a_sigkilled_training_still_gets_a_complete_rrd_from_its_writer(tmp_path):
    out = tmp_path / "run"
    proc, writers = _train_until_logged(out, 4)
    proc.kill()
    proc.wait()
    assert len(writers) == 1 and _gone(writers[0], 30), "the writer process outlived training"
    assert len(RrdReader(out / "train.rrd").store()) > 0  # it wrote the footer
    _assert_rrd_holds_the_saved_episodes(out, logged_episodes(out))


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_killing_training_and_writer_leaves_every_flushed_episode_readable(tmp_path):
    import os

    out = tmp_path / "run"
    proc, writers = _train_until_logged(out, 4)
    for pid in writers:
        os.kill(pid, signal.SIGKILL)
    proc.kill()
    proc.wait()
    assert all(_gone(pid, 10) for pid in writers)
    # The .npz is saved after its episode is sent to the .rrd, so every saved episode is in it.
    _assert_rrd_holds_the_saved_episodes(out, logged_episodes(out))


def test_ctrl_c_during_training_leaves_a_complete_rrd(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, str(SCRIPTS / "train.py"), "--env", PAPER, "--reward", "standard", "--episodes", "400", "--seed", "3",
           "--out", str(out), "--quiet", "--rerun"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while len(list((out / rl.EPISODES_DIR).glob("*.npz"))) < 2:
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in stderr
    assert len(RrdReader(out / "train.rrd").store()) > 0  # the footer is there
    done = len(metrics(out))
    assert len(scalars(out / "train.rrd", rl.EPISODE_STEPS)["step"]) == done


def test_without_rerun_flag_no_rerun_module_is_imported(tmp_path):
    code = (
        "import runpy, sys; sys.argv = ['train.py', '--env', %r, '--episodes', '2', '--out', %r, '--quiet'];"
        "import selfrescue_mj.evaluation, selfrescue_mj.trajectory, selfrescue_mj.training;"
        "sys.modules['__main__'].__dict__.setdefault('x', 0)\n"
        "try:\n    runpy.run_path(%r, run_name='__main__')\nexcept SystemExit:\n    pass\n"
        "bad = sorted(m for m in sys.modules if m == 'rerun' or m.startswith(('rerun.', 'rerun_bindings', 'selfrescue_mj.rerun_log', 'selfrescue_mj.replay')))\n"
        "print('RERUN_MODULES', bad)"
    ) % (PAPER, str(tmp_path / "run"), str(SCRIPTS / "train.py"))
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert "RERUN_MODULES []" in proc.stdout, proc.stdout + proc.stderr


# --- the pipe to the writer process -------------------------------------------------------------
def test_messages_round_trip_their_arrays_and_header():
    import io

    arrays = {"x": np.linspace(0, 1, 7), "action": np.arange(6, dtype=np.int64), "escaped": np.array([True, False]), "q": np.ones((4, 3))}
    stream = io.BytesIO(rl.encode_message("episode", {"episode": 3}, arrays) + rl.encode_message("outcomes", {"rows": [[1, 2]]}))
    header, got = rl.read_message(stream)
    assert header["kind"] == "episode" and header["episode"] == 3
    assert got.keys() == arrays.keys()
    for key in arrays:
        np.testing.assert_array_equal(got[key], arrays[key])
        assert got[key].dtype == arrays[key].dtype
    header, got = rl.read_message(stream)
    assert header["rows"] == [[1, 2]] and got == {}
    with pytest.raises(EOFError):
        rl.read_message(stream)


def test_a_message_never_turns_bytes_into_objects():
    import io
    import json
    import struct

    head = json.dumps({"kind": "episode", "arrays": [["x", "|O", [1]]]}).encode()
    blob = bytes(8)
    stream = io.BytesIO(struct.pack("<Q", len(head)) + head + struct.pack("<Q", len(blob)) + blob)
    with pytest.raises(ValueError, match="not a number"):
        rl.read_message(stream)


def test_outbox_keeps_what_the_pipe_cannot_take_and_sends_it_all_on_close():
    import os
    import threading

    read_end, write_end = os.pipe()
    outbox = rl.Outbox(os.fdopen(write_end, "wb"))
    messages = [rl.encode_message("episode", {"episode": i}, {"x": np.full(40_000, float(i))}) for i in range(40)]
    for message in messages:  # 12.8 MB, far more than a pipe holds, and nobody reads yet
        outbox.send(message)
    assert outbox.pending > 0  # send returned instead of waiting for a reader
    received = []

    def read():
        with os.fdopen(read_end, "rb") as stream:
            while True:
                try:
                    received.append(rl.read_message(stream))
                except EOFError:
                    return

    reader = threading.Thread(target=read)
    reader.start()
    outbox.close()
    reader.join(timeout=60)
    assert [h["episode"] for h, _ in received] == list(range(40))
    assert all((a["x"] == h["episode"]).all() for h, a in received)


def test_the_writer_saves_a_waiting_episode_when_due_without_waiting_for_the_next(tmp_path):
    from selfrescue_mj.agent import QLearner, QLearningConfig
    from selfrescue_mj.trajectory import TrajectoryRecorder
    from selfrescue_mj.training import run_episode

    config = TrainConfig(env_id=PAPER, episodes=100, max_steps=50)
    env = make_env(PAPER, config.reward, config.bins, config.max_steps)
    learner = QLearner(400, 3, QLearningConfig(), np.random.default_rng(0))
    logger = rl.TrainingLogger(tmp_path / "train.rrd", config, every=1)
    try:
        for episode in (0, 1):  # back to back: the second arrives before its flush is due
            recorder = TrajectoryRecorder()
            result = run_episode(env, learner, learn=True, seed=episode, recorder=recorder)
            logger.on_episode(episode, result, recorder, learner)
        deadline = time.monotonic() + 30
        while not rl.episode_file(tmp_path / rl.EPISODES_DIR, 1).exists():
            assert time.monotonic() < deadline, "the second episode waited for a third that never came"
            time.sleep(0.05)
    finally:
        logger.close()
        env.close()
    _assert_rrd_holds_the_saved_episodes(tmp_path, [0, 1])


# --- geometry ------------------------------------------------------------------------------------
def test_table_images_put_each_cell_at_its_grid_place():
    nx, nv = 4, 3
    q = np.zeros((nx * nv, 3))
    q[2 * nv + 0] = [0.0, 0.0, 5.0]  # ix = 2, iv = 0 (lowest v): push right, the highest value
    policy, value = rl.table_images(q, nx, nv)
    assert policy.shape == value.shape == (nv, nx, 3)
    np.testing.assert_array_equal(policy[nv - 1, 2], rl.ACTION_COLORS[2])  # bottom row is the lowest v
    assert (policy[: nv - 1] == rl.ACTION_COLORS[0]).all()  # ties go to action 0
    np.testing.assert_array_equal(value[nv - 1, 2], rl.value_colors(np.array([0.0, 5.0]))[1])


def test_phase_plane_puts_v_up_and_keeps_x_in_paper_units():
    p = rl.phase_point([0.1, 0.1], [0.05, -0.05])
    assert p[0, 0] == 0.1 and p[0, 1] < 0 < p[1, 1]  # Rerun's 2D y points down


def test_mujoco_quaternions_become_xyzw():
    np.testing.assert_array_equal(rl._xyzw(np.array([[1.0, 0.0, 0.0, 0.0], [0.1, 0.2, 0.3, 0.4]])), [[0, 0, 0, 1], [0.2, 0.3, 0.4, 0.1]])


def test_rover_terrain_matches_the_heightfield_and_bodies_follow_qpos(tmp_path):
    env = make_env(ROVER, "heuristic", (20, 20), 50)
    try:
        scene = rl.Scene.from_env(env)
        model = env.unwrapped.model
        # The mesh is the profile scaled by S: compare with the compiled heightfield geom's top surface.
        hfield = next(g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD)
        h = model.geom_dataid[hfield]
        ncol = model.hfield_ncol[h]
        top = model.geom_pos[hfield][2] + model.hfield_size[h][2] * model.hfield_data[model.hfield_adr[h]: model.hfield_adr[h] + ncol]
        mesh = rl.terrain_mesh(scene.scale)
        vertices = np.asarray(mesh.vertex_positions.as_arrow_array().to_pylist())
        np.testing.assert_allclose(vertices[:ncol, 2], top, atol=1e-5)
        np.testing.assert_allclose(vertices[[0, ncol - 1], 0], model.geom_pos[hfield][0] + np.array([-1, 1]) * model.hfield_size[h][0], atol=1e-9)
        from selfrescue_mj.trajectory import TrajectoryRecorder
        from selfrescue_mj.training import run_episode
        from selfrescue_mj.agent import QLearner, QLearningConfig
        recorder = TrajectoryRecorder()
        learner = QLearner(400, 3, QLearningConfig(), np.random.default_rng(0))
        run_episode(env, learner, learn=True, seed=0, recorder=recorder)
        arrays = recorder.arrays()
        positions, quats = scene.body_poses(arrays["qpos"])
        data = mujoco.MjData(model)
        data.qpos[:] = arrays["qpos"][-1]
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(positions[-1], data.xpos[1:])
        np.testing.assert_allclose(quats[-1][:, 3], data.xquat[1:, 0])  # w last
        path = tmp_path / "rover.rrd"
        rec = rl.new_recording(path, scale=scene.scale)
        scene.log_static(rec)
        scene.log_episodes(rec, [rl.LoggedEpisode(arrays, 0, 0, learner.q)])
        rec.disconnect()
        rows = entity_rows(path)
        for name in scene.body_names:
            assert rows[f"{rl.ROVER}/{name}"] == len(arrays["x"])
        assert any(p.startswith(f"{rl.ROVER}/{scene.body_names[0]}/") for p in rows)  # the chassis' geoms
        goal = rl.GOAL_HALF_SIZE
        assert scene.scale * X_GOAL == pytest.approx(4.0 * 0.5) and goal[0] > 0
    finally:
        env.close()
