"""Rerun logging read back from the .rrd: entity paths, rows per episode, x equal to the saved trajectory, blueprint, kills."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import struct
import subprocess
import sys
import threading
import time

import mujoco
import numpy as np
import pytest
from conftest import (
    PAPER,
    ROVER,
    alive,
    blueprint_views,
    child_pids,
    entity_rows,
    gone_within,
    run_script,
    scalars,
    start_script,
    static_column,
    temporal_column,
)
from rerun.chunk import RrdReader

from selfrescue_mj.core.trajectory import TrajectoryRecorder, load_trajectory
from selfrescue_mj.learners.q_learning import QLearner, QLearningConfig
from selfrescue_mj.learners.rollout import EpisodeResult, run_episode
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.viz.rerun_log import names as rn
from selfrescue_mj.viz.rerun_log import wire
from selfrescue_mj.viz.rerun_log.layout import new_recording
from selfrescue_mj.viz.rerun_log.logger import TrainingLogger
from selfrescue_mj.viz.rerun_log.scene import (
    ACTION_COLORS,
    LoggedEpisode,
    Scene,
    phase_point,
    table_images,
    terrain_mesh,
    value_colors,
    xyzw,
)
from selfrescue_mj.viz.rerun_log.writer import episode_file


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
    return sorted(int(p.stem.split("_")[1]) for p in (run_dir / rn.EPISODES_DIR).glob("*.npz"))


@pytest.mark.slow
def test_logged_episodes_are_the_first_every_kth_the_first_escape_and_the_last(paper_run):
    rows = metrics(paper_run)
    first_escape = min(e for e, r in rows.items() if r["escaped"] == "1")
    assert first_escape not in (0, 10, 20, 24), "pick a seed whose first escape is not a scheduled episode"
    assert logged_episodes(paper_run) == sorted({0, 10, 20, 24, first_escape})


@pytest.mark.slow
def test_rrd_has_every_entity_path(paper_run):
    rows = entity_rows(paper_run / "train.rrd")
    expected = {rn.TERRAIN, rn.GOAL, rn.CAR, rn.TRAIL, rn.PHASE_POLICY, rn.PHASE_VALUE, rn.PHASE_PATH, rn.PHASE_STATE, rn.PHASE_FRAME,
                rn.SERIES_X, rn.SERIES_V, rn.SERIES_ACTION, f"{rn.SERIES_REWARD}/time", rn.EPISODE_STEPS, rn.EPISODE_ESCAPED,
                rn.EPISODE_RETURN, rn.EPISODE_EPSILON, rn.OUTCOMES}
    assert expected <= set(rows), expected - set(rows)


@pytest.mark.slow
def test_each_logged_episode_has_one_row_per_state_and_per_decision(paper_run):
    rows = metrics(paper_run)
    x = scalars(paper_run / "train.rrd", rn.SERIES_X)
    action = scalars(paper_run / "train.rrd", rn.SERIES_ACTION)
    logged = logged_episodes(paper_run)
    assert set(x["episode"]) == set(logged)
    for episode in logged:
        steps = int(rows[episode]["steps"])
        assert np.sum(x["episode"] == episode) == steps + 1
        assert np.sum(action["episode"] == episode) == steps
    # Episodes never share a step, so each view shows one moment of one episode.
    assert len(np.unique(x["step"])) == len(x["step"])


def test_logged_x_and_actions_equal_the_saved_trajectories(paper_run):
    x = scalars(paper_run / "train.rrd", rn.SERIES_X)
    u = scalars(paper_run / "train.rrd", rn.SERIES_ACTION)
    for episode in logged_episodes(paper_run):
        arrays, meta = load_trajectory(episode_file(paper_run / rn.EPISODES_DIR, episode))
        assert meta["episode"] == episode
        np.testing.assert_array_equal(x["values"][x["episode"] == episode], arrays["x"])
        np.testing.assert_array_equal(u["values"][u["episode"] == episode], arrays["u"])
        assert x["step"][x["episode"] == episode][0] == meta["step0"]
        assert arrays["q"].shape == (400, 3)


def test_each_logged_episode_has_its_own_trail_even_when_sent_together(paper_run):
    trail = temporal_column(paper_run / "train.rrd", rn.TRAIL, "LineStrips3D:strips")
    assert sorted(trail["episode"]) == logged_episodes(paper_run)
    for episode, strips in zip(trail["episode"], trail["values"], strict=True):
        arrays, _meta = load_trajectory(episode_file(paper_run / rn.EPISODES_DIR, episode))
        np.testing.assert_allclose(np.asarray(strips[0])[:, 0], arrays["x"], rtol=1e-6)  # the car's x, in paper units
    assert list(trail["step"]) == sorted(load_trajectory(episode_file(paper_run / rn.EPISODES_DIR, e))[1]["step0"] for e in trail["episode"])


def test_every_episode_outcome_is_logged_even_when_its_steps_are_not(paper_run):
    rows = metrics(paper_run)
    steps = scalars(paper_run / "train.rrd", rn.EPISODE_STEPS)
    assert list(steps["episode"]) == sorted(rows)
    np.testing.assert_array_equal(steps["values"], [float(rows[e]["steps"]) for e in sorted(rows)])
    assert entity_rows(paper_run / "train.rrd")[rn.OUTCOMES] == len(rows)


def test_blueprint_is_in_the_file_with_3d_phase_and_time_series_views(paper_run):
    views = blueprint_views(paper_run / "train.rrd")
    assert ("3D", rn.WORLD) in views
    assert views.count(("2D", rn.PHASE)) == 2
    assert ("TimeSeries", rn.SERIES_X) in views and ("TimeSeries", rn.SERIES_V) in views


def test_closed_log_has_a_footer(paper_run):
    # LazyStore needs the footer's manifest, written when the logger closes the stream.
    store = RrdReader(paper_run / "train.rrd").store()
    assert len(store) > 0


# --- the logger's choices ----------------------------------------------------------------------
class _Learner:
    q = np.zeros((400, 3))


def test_wants_trajectory_for_every_episode_until_the_first_escape_then_only_scheduled(tmp_path):
    config = TrainConfig(env_id=PAPER, episodes=50)
    logger = TrainingLogger(tmp_path / "t.rrd", config, every=10, background=False)
    try:
        assert all(logger.wants_trajectory(e) for e in range(0, 7))
        logger.on_episode(0, EpisodeResult(5, False, -5.0), None, _Learner())
        logger.on_episode(1, EpisodeResult(5, True, -4.0), None, _Learner())
        assert [e for e in range(2, 50) if logger.wants_trajectory(e)] == [10, 20, 30, 40, 49]
    finally:
        logger.close()


def _train_until_logged(out, count):
    proc = start_script("train.py", "--env", PAPER, "--reward", "standard", "--epsilon", 1, "--episodes", 400, "--seed", 3,
                        "--out", out, "--quiet", "--rerun", "--rerun-every", 2, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while len(list((out / rn.EPISODES_DIR).glob("*.npz"))) < count:
        assert proc.poll() is None and time.monotonic() < deadline, f"training ended before it logged {count} episodes"
        time.sleep(0.02)
    return proc, child_pids(proc.pid)


def _assert_rrd_holds_the_saved_episodes(out, saved):
    x = scalars(out / "train.rrd", rn.SERIES_X)
    assert set(saved) <= set(x["episode"].tolist())
    for episode in saved:
        arrays, _ = load_trajectory(episode_file(out / rn.EPISODES_DIR, episode))
        np.testing.assert_array_equal(x["values"][x["episode"] == episode], arrays["x"])


@pytest.mark.slow
@pytest.mark.subprocess
def test_a_sigkilled_training_still_gets_a_complete_rrd_from_its_writer(tmp_path):
    out = tmp_path / "run"
    proc, writers = _train_until_logged(out, 4)
    proc.kill()
    proc.wait()
    assert len(writers) == 1 and gone_within(writers[0], 30), "the writer process outlived training"
    assert len(RrdReader(out / "train.rrd").store()) > 0  # it wrote the footer
    _assert_rrd_holds_the_saved_episodes(out, logged_episodes(out))


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_killing_training_and_writer_leaves_every_flushed_episode_readable(tmp_path):
    out = tmp_path / "run"
    proc, writers = _train_until_logged(out, 4)
    for pid in writers:
        os.kill(pid, signal.SIGKILL)
    proc.kill()
    proc.wait()
    assert all(gone_within(pid, 10) for pid in writers)
    # The .npz is saved after its episode is sent to the .rrd, so every saved episode is in it.
    _assert_rrd_holds_the_saved_episodes(out, logged_episodes(out))


@pytest.mark.slow
@pytest.mark.subprocess
def test_ctrl_c_during_training_leaves_a_complete_rrd(tmp_path):
    out = tmp_path / "run"
    # Far more trials than the wait takes: the writer process saves the episodes, and on a loaded
    # machine it can lag so far behind that a short run is over (exit 0, rightly) before they show.
    proc = start_script("train.py", "--env", PAPER, "--reward", "standard", "--epsilon", 1, "--episodes", 5000, "--seed", 3,
                        "--out", out, "--quiet", "--rerun", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while len(list((out / rn.EPISODES_DIR).glob("*.npz"))) < 2:
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in stderr
    assert len(RrdReader(out / "train.rrd").store()) > 0  # the footer is there
    done = len(metrics(out))
    assert len(scalars(out / "train.rrd", rn.EPISODE_STEPS)["step"]) == done
    assert alive(proc.pid) is False


RERUN_PROBE = """
import sys
{run}
bad = sorted(m for m in sys.modules if m == 'rerun' or m.startswith(('rerun.', 'rerun_bindings', 'rerun_cli')))
print('RERUN_MODULES', bad)
"""


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.parametrize("how", ["script", "console command"])
def test_without_rerun_flag_no_rerun_module_is_imported(tmp_path, how):
    argv = ["--env", PAPER, "--episodes", "2", "--out", str(tmp_path / "run"), "--quiet"]
    if how == "script":
        run = f"from selfrescue_mj.cli import script_main\ntry:\n    script_main('train', 'train.py', {argv!r})\nexcept SystemExit:\n    pass"
    else:
        run = f"from selfrescue_mj.cli import main\ntry:\n    main(['train', *{argv!r}])\nexcept SystemExit:\n    pass"
    proc = subprocess.run([sys.executable, "-c", RERUN_PROBE.format(run=run)], capture_output=True, text=True, timeout=120)
    assert "RERUN_MODULES []" in proc.stdout, proc.stdout + proc.stderr
    assert (tmp_path / "run" / "q_table.npz").is_file()


@pytest.mark.slow
@pytest.mark.subprocess
def test_the_wire_protocol_needs_no_rerun():
    run = "from selfrescue_mj.viz.rerun_log import wire\nassert wire.read_message"
    proc = subprocess.run([sys.executable, "-c", RERUN_PROBE.format(run=run)], capture_output=True, text=True, timeout=120)
    assert "RERUN_MODULES []" in proc.stdout, proc.stdout + proc.stderr


# --- the pipe to the writer process -------------------------------------------------------------
def test_messages_round_trip_their_arrays_and_header():
    arrays = {"x": np.linspace(0, 1, 7), "action": np.arange(6, dtype=np.int64), "escaped": np.array([True, False]), "q": np.ones((4, 3))}
    stream = io.BytesIO(wire.encode_message("episode", {"episode": 3}, arrays) + wire.encode_message("outcomes", {"rows": [[1, 2]]}))
    header, got = wire.read_message(stream)
    assert header["kind"] == "episode" and header["episode"] == 3
    assert got.keys() == arrays.keys()
    for key in arrays:
        np.testing.assert_array_equal(got[key], arrays[key])
        assert got[key].dtype == arrays[key].dtype
    header, got = wire.read_message(stream)
    assert header["rows"] == [[1, 2]] and got == {}
    with pytest.raises(EOFError):
        wire.read_message(stream)


def test_a_message_never_turns_bytes_into_objects():
    head = json.dumps({"kind": "episode", "arrays": [["x", "|O", [1]]]}).encode()
    blob = bytes(8)
    stream = io.BytesIO(struct.pack("<Q", len(head)) + head + struct.pack("<Q", len(blob)) + blob)
    with pytest.raises(ValueError, match="not a number"):
        wire.read_message(stream)


def test_outbox_keeps_what_the_pipe_cannot_take_and_sends_it_all_on_close():
    read_end, write_end = os.pipe()
    outbox = wire.Outbox(os.fdopen(write_end, "wb"))
    messages = [wire.encode_message("episode", {"episode": i}, {"x": np.full(40_000, float(i))}) for i in range(40)]
    for message in messages:  # 12.8 MB, far more than a pipe holds, and nobody reads yet
        outbox.send(message)
    assert outbox.pending > 0  # send returned instead of waiting for a reader
    received = []

    def read():
        with os.fdopen(read_end, "rb") as stream:
            while True:
                try:
                    received.append(wire.read_message(stream))
                except EOFError:
                    return

    reader = threading.Thread(target=read)
    reader.start()
    outbox.close()
    reader.join(timeout=60)
    assert [h["episode"] for h, _ in received] == list(range(40))
    assert all((a["x"] == h["episode"]).all() for h, a in received)


@pytest.mark.slow
def test_the_writer_saves_a_waiting_episode_when_due_without_waiting_for_the_next(tmp_path):
    config = TrainConfig(env_id=PAPER, episodes=100, max_steps=50)
    env, grid = config.make_env(), config.grid()
    learner = QLearner(400, 3, QLearningConfig(), np.random.default_rng(0))
    logger = TrainingLogger(tmp_path / "train.rrd", config, every=1)
    try:
        for episode in (0, 1):  # back to back: the second arrives before its flush is due
            recorder = TrajectoryRecorder()
            result = run_episode(env, grid, learner, max_steps=config.max_steps, learn=True, seed=episode, recorder=recorder)
            logger.on_episode(episode, result, recorder, learner)
        deadline = time.monotonic() + 30
        while not episode_file(tmp_path / rn.EPISODES_DIR, 1).exists():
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
    policy, value = table_images(q, nx, nv)
    assert policy.shape == value.shape == (nv, nx, 3)
    np.testing.assert_array_equal(policy[nv - 1, 2], ACTION_COLORS[2])  # bottom row is the lowest v
    assert (policy[: nv - 1] == ACTION_COLORS[0]).all()  # ties go to action 0
    np.testing.assert_array_equal(value[nv - 1, 2], value_colors(np.array([0.0, 5.0]))[1])


def test_phase_plane_puts_v_up_and_keeps_x_in_paper_units():
    p = phase_point([0.1, 0.1], [0.05, -0.05])
    assert p[0, 0] == 0.1 and p[0, 1] < 0 < p[1, 1]  # Rerun's 2D y points down


def test_mujoco_quaternions_become_xyzw():
    np.testing.assert_array_equal(xyzw(np.array([[1.0, 0.0, 0.0, 0.0], [0.1, 0.2, 0.3, 0.4]])), [[0, 0, 0, 1], [0.2, 0.3, 0.4, 0.1]])


@pytest.fixture(scope="module")
def rover_recording(tmp_path_factory):
    """One greedy-free (learning) rover episode logged by a Scene built from the config, as the writer builds it."""
    config = TrainConfig(env_id=ROVER, max_steps=50)
    env, grid = config.make_env(), config.grid()
    scene = Scene.for_env(env, grid)
    recorder = TrajectoryRecorder()
    learner = QLearner(grid.n, 3, QLearningConfig(), np.random.default_rng(0))
    run_episode(env, grid, learner, max_steps=config.max_steps, learn=True, seed=0, recorder=recorder)
    path = tmp_path_factory.mktemp("rover") / "rover.rrd"
    rec = new_recording(path, scale=scene.scale)
    scene.log_static(rec)
    scene.log_episodes(rec, [LoggedEpisode(recorder.arrays(), 0, 0, learner.q)])
    rec.disconnect()
    yield env.unwrapped.model, scene, recorder.arrays(), path
    env.close()


def test_rover_terrain_matches_the_heightfield(rover_recording):
    model, scene, _, _ = rover_recording
    # The mesh is the profile scaled by S: compare with the compiled heightfield geom's top surface.
    hfield = next(g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD)
    h = model.geom_dataid[hfield]
    ncol = model.hfield_ncol[h]
    top = model.geom_pos[hfield][2] + model.hfield_size[h][2] * model.hfield_data[model.hfield_adr[h]: model.hfield_adr[h] + ncol]
    vertices = np.asarray(terrain_mesh(scene.scale).vertex_positions.as_arrow_array().to_pylist())
    np.testing.assert_allclose(vertices[:ncol, 2], top, atol=1e-5)
    np.testing.assert_allclose(vertices[[0, ncol - 1], 0], model.geom_pos[hfield][0] + np.array([-1, 1]) * model.hfield_size[h][0], atol=1e-9)
    np.testing.assert_allclose(vertices[[0, ncol], 1], [-model.hfield_size[h][1], model.hfield_size[h][1]])


def test_a_deeper_pit_is_drawn_as_deep_as_its_heightfield():
    from selfrescue_mj.core.grid import PaperGrid
    from selfrescue_mj.envs.pit_escape import PitEscapeEnv

    env = PitEscapeEnv(depth_scale=1.5)
    scene = Scene.for_env(env, PaperGrid(20))
    model = env.model
    h = model.hfield("pit").id
    geom = model.geom("pit")
    ncol = model.hfield_ncol[h]
    top = geom.pos[2] + model.hfield_size[h][2] * model.hfield_data[model.hfield_adr[h]: model.hfield_adr[h] + ncol]
    vertices = np.asarray(terrain_mesh(scene.scale, scene.depth_scale).vertex_positions.as_arrow_array().to_pylist())
    assert scene.depth_scale == 1.5
    np.testing.assert_allclose(vertices[:ncol, 2], top, atol=1e-5)
    env.close()


def test_rover_bodies_follow_qpos_one_transform_per_state(rover_recording):
    model, scene, arrays, path = rover_recording
    positions, quats = scene.body_poses(arrays["qpos"])
    data = mujoco.MjData(model)
    data.qpos[:] = arrays["qpos"][-1]
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(positions[-1], data.xpos[1:])
    np.testing.assert_allclose(quats[-1][:, 3], data.xquat[1:, 0])  # w last
    rows = entity_rows(path)
    for name in scene.body_names:
        assert rows[f"{rn.ROVER}/{name}"] == len(arrays["x"])
    assert any(p.startswith(f"{rn.ROVER}/{scene.body_names[0]}/") for p in rows)  # the chassis' geoms


def test_the_drawn_goal_gate_is_the_models_goal_site(rover_recording):
    model, _, _, path = rover_recording
    site = model.site("goal")
    assert site.bodyid[0] == 0 and np.allclose(site.quat, [1, 0, 0, 0])  # in the world frame, unrotated
    (centre,) = static_column(path, rn.GOAL, "Boxes3D:centers")
    (half_size,) = static_column(path, rn.GOAL, "Boxes3D:half_sizes")
    np.testing.assert_allclose(centre[0], site.pos, rtol=1e-6)
    np.testing.assert_allclose(half_size[0], site.size, rtol=1e-6)


def test_static_transforms_of_rotated_geoms_are_the_models(rover_recording):
    # The end wall and the wheel visuals are rotated in their body frames: a quaternion passed in
    # the wrong component order would draw them turned.
    model, scene, _, path = rover_recording
    checked = 0
    for name in ("wall", "front_left_wheel_visual", "rear_right_wheel_visual"):
        g = model.geom(name).id
        body = model.geom_bodyid[g]
        parent = rn.SCENERY if body == 0 else f"{rn.ROVER}/{scene.body_names[body - 1]}"
        (quat,) = static_column(path, f"{parent}/{name}", "Transform3D:quaternion")
        (translation,) = static_column(path, f"{parent}/{name}", "Transform3D:translation")
        w, x, y, z = model.geom_quat[g]
        assert not np.allclose(model.geom_quat[g], [1, 0, 0, 0])  # really rotated
        np.testing.assert_allclose(quat[0] if isinstance(quat[0], list) else quat, [x, y, z, w], rtol=1e-6)
        np.testing.assert_allclose(translation[0] if isinstance(translation[0], list) else translation, model.geom_pos[g], rtol=1e-6)
        checked += 1
    assert checked == 3


def test_the_paper_env_draws_the_gate_terrain_describes(paper_run):
    from selfrescue_mj.core.terrain import goal_gate

    (centre,) = static_column(paper_run / "train.rrd", rn.GOAL, "Boxes3D:centers")
    (half_size,) = static_column(paper_run / "train.rrd", rn.GOAL, "Boxes3D:half_sizes")
    expected_centre, expected_half = goal_gate(1.0)
    np.testing.assert_allclose(centre[0], expected_centre, rtol=1e-6)
    np.testing.assert_allclose(half_size[0], expected_half, rtol=1e-6)
