"""A sweep folder against full disks, damaged results, planted links, deleted locks, killed workers and ill-typed specs: one line or a named repair, never a count changed silently."""

from __future__ import annotations

import errno
import json
import os
import random
import signal
import subprocess
import threading
import time

import pytest
from conftest import PAPER, alive, child_pids, descendants, gone_within, start_script

from selfrescue_mj.experiments.sweeps import engine
from selfrescue_mj.experiments.sweeps.backends import LocalBackend
from selfrescue_mj.experiments.sweeps.spec import SweepSpec, load_spec
from selfrescue_mj.experiments.sweeps.tables import cell_summaries, compare_rewards, sweep_tables, typed
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import ConfigError
from selfrescue_mj.training.run import train

TIMING = ("wall_seconds", "cpu_seconds", "version")  # the version names the commit, and others commit meanwhile


def without_timing(rows):
    return {r["task"]: {k: v for k, v in r.items() if k not in TIMING} for r in rows}


def tiny_spec(**changes) -> SweepSpec:
    options = {"base": {"env_id": PAPER, "episodes": 25}, "grid": ({"reward": ("standard", "heuristic"), "bins": (10, 20)},),
               "seeds": 3, **changes}
    return SweepSpec(**options)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """tiny_spec's rows as an undisturbed sweep leaves them."""
    return engine.run_sweep(tiny_spec(), tmp_path_factory.mktemp("reference") / "sweep", LocalBackend(1), progress=False)


def lines(out) -> list[bytes]:
    return (out / engine.RESULTS_FILE).read_bytes().split(b"\n")[:-1]


def write_lines(out, new_lines) -> None:
    (out / engine.RESULTS_FILE).write_bytes(b"".join(line + b"\n" for line in new_lines))


# --- case 1: a full disk ---------------------------------------------------------------------------
def test_a_short_write_is_finished_and_a_failed_one_leaves_the_file_as_it_was(tmp_path, monkeypatch):
    path = tmp_path / "results.csv"
    engine.append_synced(path, "a,b\n", header="h\n")
    real_write = os.write
    monkeypatch.setattr(os, "write", lambda fd, data: real_write(fd, bytes(data[: max(1, len(data) // 3)])))
    engine.append_synced(path, "c,d\ne,f\n")
    assert path.read_text() == "h\na,b\nc,d\ne,f\n"
    calls = []

    def full_disk(fd, data):
        calls.append(len(data))
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, bytes(data[:3]))

    monkeypatch.setattr(os, "write", full_disk)
    with pytest.raises(OSError, match="No space left"):
        engine.append_synced(path, "g,h\ni,j\n")
    assert path.read_text() == "h\na,b\nc,d\ne,f\n"  # no part line for the next append to glue onto
    monkeypatch.setattr(os, "write", lambda fd, data: 0)
    with pytest.raises(OSError, match="a write took nothing"):
        engine.append_synced(path, "k,l\n")
    assert path.read_text() == "h\na,b\nc,d\ne,f\n"


def test_a_sweep_whose_writes_come_up_short_keeps_every_row_whole(tmp_path, monkeypatch, reference):
    real_write = os.write
    monkeypatch.setattr(os, "write", lambda fd, data: real_write(fd, bytes(data[: max(1, len(data) // 2)])))
    rows = engine.run_sweep(tiny_spec(), tmp_path / "sweep", LocalBackend(1), progress=False)
    assert without_timing(rows) == without_timing(reference)


def test_a_disk_full_mid_sweep_loses_nothing_and_the_resume_ends_as_an_undisturbed_sweep(tmp_path, monkeypatch, reference):
    out = tmp_path / "sweep"
    real_write, appends = os.write, []

    def filling(fd, data):
        if data[:1] != b"1" and data[:1] != b"{" and b"," in bytes(data[:80]):  # a results line
            appends.append(1)
            if len(appends) == 3:
                written = real_write(fd, bytes(data[: len(data) // 2]))
                monkeypatch.setattr(os, "write", lambda fd, data: (_ for _ in ()).throw(OSError(errno.ENOSPC, "No space left on device")))
                return written
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", filling)
    with pytest.raises(OSError, match="No space left"):
        engine.run_sweep(tiny_spec(), out, LocalBackend(1), progress=False)
    monkeypatch.setattr(os, "write", real_write)  # space freed
    data = (out / engine.RESULTS_FILE).read_bytes()
    assert data.endswith(b"\n"), "a part row was left for the next append to glue onto"
    before = len(engine.read_results(out))
    rows = engine.run_sweep(tiny_spec(), out, LocalBackend(1), progress=False)
    assert 0 < before < len(rows) and without_timing(rows) == without_timing(reference)
    sweep_tables(tiny_spec(), typed(rows))  # the table prints again


def test_a_glued_middle_row_is_set_aside_with_a_warning_and_its_runs_done_again(tmp_path, capsys, reference):
    out = tmp_path / "sweep"
    engine.run_sweep(tiny_spec(), out, LocalBackend(1), progress=False)
    old = lines(out)
    glued = old[3][: len(old[3]) // 2] + old[4]  # a short write's half row, and the next append's first row after it
    write_lines(out, [*old[:3], glued, *old[5:]])
    with pytest.raises(engine.SweepError, match=r"results\.csv line 4: .* fields, not 34"):
        engine.read_results(out)
    capsys.readouterr()
    rows = engine.run_sweep(tiny_spec(), out, LocalBackend(1), progress=False)
    assert without_timing(rows) == without_timing(reference)
    warning = capsys.readouterr().err
    assert "results.csv line 4:" in warning and engine.REJECTED_FILE in warning
    assert glued in (out / engine.REJECTED_FILE).read_bytes()
    assert len(engine.read_results(out)) == len(reference)  # and the file is whole again: no repair needed now


# --- case 6: a damaged results.csv ---------------------------------------------------------------------
def _duplicated(old, other):
    return [*old[:5], old[2], *old[5:]], 6


def _another_specs(old, other):
    return old + other[1:], len(old) + 1


def _nul_in_a_key(old, other):
    return [*old[:2], old[2][:5] + b"\x00" + old[2][6:], *old[3:]], 3


def _torn_middle(old, other):
    return [*old[:6], old[6][:40], *old[7:]], 7


def _unmatched_quote(old, other):
    return [*old[:4], old[4].replace(b",", b',"', 1), *old[5:]], 5


@pytest.mark.slow
@pytest.mark.parametrize("damage", [_duplicated, _another_specs, _nul_in_a_key, _torn_middle, _unmatched_quote])
def test_a_damaged_results_file_is_named_by_line_then_repaired_keeping_every_good_row(tmp_path, capsys, reference, damage):
    out, other = tmp_path / "sweep", tmp_path / "other"
    engine.run_sweep(tiny_spec(), out, LocalBackend(1), progress=False)
    engine.run_sweep(tiny_spec(base={"env_id": PAPER, "episodes": 20}), other, LocalBackend(1), progress=False)
    damaged, number = damage(lines(out), lines(other))
    write_lines(out, damaged)
    capsys.readouterr()
    rows = engine.run_sweep(tiny_spec(), out, LocalBackend(1), progress=False)
    warning = capsys.readouterr().err
    assert f"results.csv line {number}:" in warning, warning
    assert len(rows) == len(reference) and without_timing(rows) == without_timing(reference)
    summaries = cell_summaries(tiny_spec(), typed(rows))
    assert [cell["runs"] for cell in summaries] == [3, 3, 3, 3]  # never 4 runs in a cell "over 3 seeds"


def test_a_damaged_results_file_is_one_line_naming_it_for_a_reader_that_does_not_repair(tmp_path):
    out = tmp_path / "sweep"
    engine.run_sweep(tiny_spec(seeds=1), out, LocalBackend(1), progress=False)
    old = lines(out)
    write_lines(out, [*old[:2], b'"' + old[2], *old[3:]])
    with pytest.raises(engine.SweepError, match=r"results\.csv line 3: not a CSV row"):
        engine.read_results(out)


# --- case 2: a planted symlink under runs/ -------------------------------------------------------------
@pytest.fixture
def victim(tmp_path):
    out = tmp_path / "victim"
    train(tiny_spec(seeds=1).tasks()[0].config, out, progress=False)
    return out


def snapshot(folder) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file() and p.name != runs.LOCK_FILE}


@pytest.mark.slow
@pytest.mark.parametrize("where", ["runs/<task>", "runs"])
def test_a_symlink_planted_where_a_sweep_keeps_its_runs_is_refused_and_the_run_it_points_at_untouched(tmp_path, victim, where):
    spec = tiny_spec(seeds=1, save_runs=True)
    out = tmp_path / "sweep"
    engine.SweepFolder(out, spec).close()  # a sweep folder, begun
    if where == "runs":
        (out / engine.RUNS_DIR).symlink_to(victim.parent)
        os.rename(victim, victim.parent / spec.tasks()[0].key)
        victim = victim.parent / spec.tasks()[0].key
    else:
        (out / engine.RUNS_DIR).mkdir()
        (out / engine.RUNS_DIR / spec.tasks()[0].key).symlink_to(victim)
    before = snapshot(victim)
    with pytest.raises(ValueError, match="is a symbolic link; refusing to follow it"):
        engine.run_sweep(spec, out, LocalBackend(1), progress=False)
    assert snapshot(victim) == before


def test_a_sweep_does_not_write_into_a_run_folder_another_process_holds(tmp_path):
    spec = tiny_spec(seeds=1, save_runs=True)
    out = tmp_path / "sweep"
    engine.SweepFolder(out, spec).close()
    held = out / engine.RUNS_DIR / spec.tasks()[0].key
    with runs.RunLock(held), pytest.raises(runs.RunError, match="is in use by another process"):
        engine.run_sweep(spec, out, LocalBackend(1), progress=False)
    assert not os.path.lexists(held / runs.CONFIG_FILE)


# --- case 5: the table does not depend on the order rows were appended -----------------------------
@pytest.mark.slow
def test_the_printed_table_is_the_same_whatever_order_the_rows_were_appended_in(tmp_path):
    spec = tiny_spec(seeds=6, base={"env_id": PAPER, "episodes": 40}, grid=({"reward": ("standard", "heuristic"), "bins": (5, 10, 20)},))
    rows = typed(engine.run_sweep(spec, tmp_path / "sweep", LocalBackend(1), progress=False))
    shuffled = list(rows)
    random.Random(1).shuffle(shuffled)
    for other in (list(reversed(rows)), shuffled):
        assert sweep_tables(spec, other) == sweep_tables(spec, rows)
        assert sweep_tables(spec, other, "bins", "reward") == sweep_tables(spec, rows, "bins", "reward")
        assert cell_summaries(spec, other) == cell_summaries(spec, rows)
        assert compare_rewards(other) == compare_rewards(rows)


# --- case 7: deleting the lock file ------------------------------------------------------------------
def test_deleting_a_held_sweeps_lock_file_lets_no_second_sweep_in(tmp_path):
    out = tmp_path / "sweep"
    with engine.SweepFolder(out, tiny_spec()):
        os.unlink(out / engine.LOCK_FILE)
        with pytest.raises(engine.SweepError, match="is in use by another sweep"):
            engine.SweepFolder(out, tiny_spec())
    engine.SweepFolder(out, tiny_spec()).close()  # free once released


# --- case 12: what a killed writer left ------------------------------------------------------------
def test_a_sweep_removes_the_temporary_files_its_dead_writers_left(tmp_path):
    out = tmp_path / "sweep"
    engine.run_sweep(tiny_spec(seeds=1), out, LocalBackend(1), progress=False)
    proc = subprocess.Popen(["true"])
    proc.wait()
    stale = out / f".results.csv.{proc.pid}.0123abcd.tmp"
    stale.write_text("half")
    engine.run_sweep(tiny_spec(seeds=1), out, LocalBackend(1), progress=False)
    assert not os.path.lexists(stale)


# --- case 9 and 10: a spec is checked whole before any folder is touched ---------------------------
@pytest.mark.parametrize("text, message", [
    ('stop_at_first_escape = "yes"\n', "stop_at_first_escape must be true or false, got 'yes'"),
    ("stop_at_first_escape = 2\n", "stop_at_first_escape must be true or false, got 2"),
    ('keep_trials = "no"\n', "keep_trials must be true or false, got 'no'"),
    ('save_runs = "false"\n', "save_runs must be true or false, got 'false'"),
    ('probe = "no"\n', "probe must be true or false"),
    ("description = 3\n", "description must be a text"),
    ('[view]\nrows = "nonsense"\n', "rows = 'nonsense', not an axis of the sweep"),
    ("[view]\ncolumns = 7\n", "columns = 7, not an axis of the sweep"),
    ("[grid]\nbins = [inf]\n", "do not make a run: cannot convert float infinity to integer"),
    ("starts = 100000000000\n", "starts must be at most 100,000"),
])
def test_a_spec_value_of_the_wrong_type_or_size_is_refused(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text("seeds = 2\n" + text if not text.startswith("[") else f'seeds = 2\n[base]\nenv_id = "{PAPER}"\n' + text)
    with pytest.raises(ConfigError) as err:
        load_spec(str(path))
    assert message in str(err.value)


def test_an_ill_typed_spec_leaves_no_folder_and_the_corrected_one_runs_there(tmp_path):
    spec = tmp_path / "s.toml"
    out = tmp_path / "s"
    body = f'seeds = 1\n[base]\nenv_id = "{PAPER}"\nepisodes = 3\n'
    spec.write_text('stop_at_first_escape = "yes"\n' + body)
    with pytest.raises(ConfigError, match="stop_at_first_escape must be true or false"):
        engine.run_sweep(load_spec(str(spec)), out, LocalBackend(1), progress=False)
    assert not out.exists()
    spec.write_text("stop_at_first_escape = true\n" + body)
    assert len(engine.run_sweep(load_spec(str(spec)), out, LocalBackend(1), progress=False)) == 1


def test_a_sweep_json_holding_infinity_is_one_line(tmp_path):
    out = tmp_path / "sweep"
    engine.SweepFolder(out, tiny_spec(seeds=1)).close()
    path = out / engine.SPEC_FILE
    path.write_text(path.read_text().replace('"seeds": 1', '"seeds": Infinity'))
    with pytest.raises(engine.SweepError, match=r"sweep\.json is not a sweep spec"):
        engine.SweepFolder(out, tiny_spec(seeds=1))


# --- case 10: a worker killed mid-sweep ----------------------------------------------------------------
@pytest.mark.slow
def test_a_worker_killed_mid_sweep_is_one_error_and_the_resume_ends_as_an_undisturbed_sweep(tmp_path, reference):
    out = tmp_path / "sweep"

    def kill_the_first_worker():
        # As soon as a worker exists, before it can have run every task (killing it after the first
        # result raced the pool: under load the other tasks were all done by then).
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            # A pool worker by its command line: other children (git, forked but not yet exec'd) are not.
            workers = [p for p in child_pids(os.getpid()) if "spawn_main" in _cmdline(p)]
            if workers:
                os.kill(workers[0], signal.SIGKILL)
                return
            time.sleep(0.005)

    killer = threading.Thread(target=kill_the_first_worker)
    killer.start()
    try:
        with pytest.raises(engine.SweepError, match="a worker process of the sweep died"):
            engine.run_sweep(tiny_spec(), out, LocalBackend(2), progress=False)
    finally:
        killer.join()
    assert len(engine.read_results(out)) < len(reference)
    rows = engine.run_sweep(tiny_spec(), out, LocalBackend(1), progress=False)
    assert without_timing(rows) == without_timing(reference)


class _PoolBrokenWhileStartingAWorker:
    """A pool whose manager thread closed its queue's pipe while submit was starting a worker: the
    start fails as CPython's does then, and the pool is marked broken (or, ``broken=False``, not)."""

    def __init__(self, broken: bool = True):
        self._broken, self._processes = ("A child process terminated abruptly" if broken else False), {}

    def submit(self, function, item):
        raise ValueError("bad value(s) in fds_to_keep")

    def shutdown(self, **kwargs):
        pass


def test_a_worker_start_failing_because_another_worker_died_is_the_one_worker_died_line():
    backend = LocalBackend(2)
    backend._pool = _PoolBrokenWhileStartingAWorker()
    with pytest.raises(engine.SweepError, match="a worker process of the sweep died"):
        list(backend.map(abs, [1, 2]))
    assert backend._pool is None  # closed, so the next sweep starts a fresh pool


def test_a_worker_start_failing_in_a_healthy_pool_is_not_blamed_on_a_dead_worker():
    backend = LocalBackend(2)
    backend._pool = _PoolBrokenWhileStartingAWorker(broken=False)
    with pytest.raises(ValueError, match="fds_to_keep"):
        list(backend.map(abs, [1, 2]))


@pytest.mark.slow
def test_one_backends_sweeps_share_their_workers_and_an_interrupted_one_stops_them(tmp_path, reference):
    def workers() -> set[int]:
        return {p for p in child_pids(os.getpid()) if "spawn_main" in _cmdline(p)}

    with LocalBackend(2) as backend:
        rows = engine.run_sweep(tiny_spec(), tmp_path / "a", backend, progress=False)
        first = workers()
        assert first and without_timing(rows) == without_timing(reference)
        engine.run_sweep(tiny_spec(seeds=1, first_seed=7), tmp_path / "b", backend, progress=False)
        assert workers() == first  # the second sweep started none
        outcomes = backend.run(engine.batches(tiny_spec(seeds=4, first_seed=20).tasks(), 2), str(tmp_path / "c"), engine.code_version())
        next(outcomes)
        outcomes.close()  # as Ctrl-C leaves the sweep's loop
        assert all(gone_within(pid, 30) for pid in first)
        engine.run_sweep(tiny_spec(seeds=1, first_seed=9), tmp_path / "d", backend, progress=False)  # a new pool after it
        second = workers()
        assert second and not second & first
    assert all(gone_within(pid, 30) for pid in second)  # closed with the backend


# --- case 8: a SIGKILLed sweep takes its workers with it -----------------------------------------------
@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.parametrize("delay", [0.1, 0.2, 0.3])
def test_a_sweep_sigkilled_just_after_its_workers_spawn_leaves_no_process_behind(tmp_path, delay):
    proc = start_script("sweep.py", "--env", PAPER, "--reward", "standard", "heuristic", "--bins", 10, 20, "--episodes", 3000,
                        "--seeds", 20, "--jobs", 2, "--out", tmp_path / "s", "--quiet", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seen: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while len([p for p in child_pids(proc.pid) if "resource_tracker" not in _cmdline(p)]) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, "the sweep's workers never started"
            time.sleep(0.01)
        seen.update(descendants(proc.pid))
        time.sleep(delay)
        seen.update(descendants(proc.pid))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        left = [pid for pid in seen if not gone_within(pid, 30)]
        assert not left, f"still running after their sweep was killed: {[(p, _cmdline(p)) for p in left]}"
    finally:
        for pid in seen:  # only the processes this test saw its sweep start
            if alive(pid):
                os.kill(pid, signal.SIGKILL)


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def test_results_rows_stay_json_readable(tmp_path):
    out = tmp_path / "sweep"
    rows = engine.run_sweep(tiny_spec(seeds=1), out, LocalBackend(1), progress=False)
    assert all(isinstance(json.loads(row["env_kwargs"]), dict) for row in rows)


def test_a_torn_or_damaged_trials_file_is_read_to_its_last_whole_line_or_named_by_line(tmp_path):
    out = tmp_path / "sweep"
    engine.run_sweep(tiny_spec(seeds=1, keep_trials=True), out, LocalBackend(1), progress=False)
    path = out / engine.TRIALS_FILE
    whole = path.read_bytes()
    assert len(engine.read_trials(out)) == 4
    path.write_bytes(whole + whole[:30])  # a crash in the middle of an append
    assert len(engine.read_trials(out)) == 4
    first, rest = whole.split(b"\n", 1)
    path.write_bytes(first[:30] + b"\n" + rest)
    with pytest.raises(engine.SweepError, match=r"trials\.jsonl line 1 is not a record"):
        engine.read_trials(out)


@pytest.mark.slow
def test_a_sweep_over_an_option_results_csv_has_no_column_for_prints_its_table(tmp_path):
    spec = SweepSpec(base={"env_id": PAPER, "learner": "sarsa_lambda", "reward": "standard", "episodes": 5},
                     grid=({"lam": (0.5, 0.9)},), seeds=2)
    rows = typed(engine.run_sweep(spec, tmp_path / "sweep", LocalBackend(1), progress=False))
    assert "lam" not in rows[0]  # results.csv keeps no lam: the table takes it from each task's config
    text = sweep_tables(spec, rows)
    assert any(line.startswith("lam=0.5:") for line in text) and any(line.startswith("lam=0.9:") for line in text)
    assert sorted(cell["lam"] for cell in cell_summaries(spec, rows)) == [0.5, 0.9]
