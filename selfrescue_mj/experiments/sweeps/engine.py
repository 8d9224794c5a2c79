"""Running a sweep: its runs as tasks on a backend, each finished run a row of DIR/results.csv, resumable after any crash.

A sweep folder holds ``sweep.json`` (the spec it was started with: a folder is one sweep),
``results.csv`` (a row per finished run, appended whole or not at all and fsynced, so a crash or
a full disk never leaves a torn row and a re-run skips what is done; a line that cannot be
counted is named and moved to ``results.rejected.txt``), and with the spec's options
``trials.jsonl`` (every trial of every run) and ``runs/<task>/`` (run folders that ``evaluate``
and ``replay`` read, each a real folder locked as ``train`` locks one). A lock of the folder
itself keeps a second process out while one runs (``.lock`` names its pid).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import subprocess
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import selfrescue_mj
from selfrescue_mj.core.files import append_synced, lock_or_raise, real_dir, refuse_symlink, write_atomic, write_text_atomic
from selfrescue_mj.envs import PAPER_ENV_ID
from selfrescue_mj.experiments.sweeps.spec import SweepSpec, Task
from selfrescue_mj.experiments.sweeps.tables import typed
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import ADDED_FIELDS, DEEP_LEARNERS, TrainConfig

SPEC_FILE, RESULTS_FILE, TRIALS_FILE, RUNS_DIR, LOCK_FILE = "sweep.json", "results.csv", "trials.jsonl", "runs", ".lock"
REJECTED_FILE = "results.rejected.txt"
"""Where a repair of results.csv moves the lines it cannot count (damaged, duplicated, another
sweep's), as they were: set aside, never deleted."""
TASK_KEY = re.compile(r"[0-9a-f]{16}")
"""What ``Task.key`` looks like."""
REQUIRED_COLUMNS = ("task", "env_id", "reward", "bins_x", "bins_v", "episodes", "alpha", "gamma", "epsilon", "max_steps", "seed",
                    "escapes", "trials", "steps")
"""Cells every row has a value in."""
PARAMETER_COLUMNS = ("task", "env_id", "env_kwargs", "reward", "bins_x", "bins_v", "episodes", "alpha", "gamma", "epsilon", "q_init",
                     "max_steps", "seed", "stop_at_first_escape", "starts", "learner", "observation", "timesteps", "probe")
"""What a run was: its key, every training option, and what was measured of it."""
RESULT_COLUMNS = ("first_escape", "escapes", "trials", "steps", "first_escape_steps", "greedy_escape_steps", "bottom_escaped",
                  "bottom_steps", "success_rate", "mean_steps", "median_steps", "engine", "wall_seconds", "cpu_seconds", "version")
"""What came of it: the 1-based trial of its first escape (empty: none), escapes and trials run,
decisions in all (the deep learners: the environment steps trained, trials cut off by the stop
included), decisions up to the end of the first escape and (with ``probe``) decisions of
training before the greedy policy first escaped from the bottom; with evaluation, the greedy
policy from the bottom and from the starts; what ran it ("compiled", "python" or "sb3"), its
wall and CPU seconds, and the code's version."""
COLUMNS = PARAMETER_COLUMNS + RESULT_COLUMNS
FIRST_COLUMNS = tuple(c for c in PARAMETER_COLUMNS if c not in ("learner", "observation", "timesteps", "probe")) + tuple(
    "learner" if c == "engine" else c for c in RESULT_COLUMNS if c not in ("first_escape_steps", "greedy_escape_steps"))
"""results.csv's columns before the deep learners came (their "learner" is now "engine"): such a
file is read as the runs of the paper's Q-learner, and rewritten in today's columns when its sweep
next opens it."""
PAPER_BATCH = 64
"""Paper-model runs handed to a worker at once: each takes milliseconds compiled, so one task per
process call would cost more in hand-over than in training."""


class SweepError(ValueError):
    """A sweep folder that does not fit the command: one line, no traceback."""


# --- one run -----------------------------------------------------------------------------------
def code_version() -> str:
    """The package version, with the git commit when run from a checkout, marked ".dirty" when the
    package's files there differ from that commit (the commit alone would not make the result)."""
    version = selfrescue_mj.__version__
    package = Path(selfrescue_mj.__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=package, capture_output=True, text=True, timeout=10).stdout.strip()
        changed = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."], cwd=package, capture_output=True,
                                 text=True, timeout=10).stdout.strip() if commit else ""
    except (OSError, subprocess.SubprocessError):
        commit, changed = "", ""
    return f"{version}+{commit}{'.dirty' if changed else ''}" if commit else version


def _parameters(task: Task) -> dict[str, Any]:
    c = task.config
    return {"task": task.key, "env_id": c.env_id, "env_kwargs": json.dumps(c.env_kwargs, sort_keys=True), "reward": c.reward,
            "bins_x": c.bins[0], "bins_v": c.bins[1], "episodes": c.episodes, "alpha": c.alpha, "gamma": c.gamma,
            "epsilon": c.epsilon, "q_init": c.q_init, "max_steps": c.max_steps, "seed": c.seed,
            "stop_at_first_escape": int(task.stop_at_first_escape), "starts": task.starts, "learner": c.learner,
            "observation": c.observation, "timesteps": c.timesteps, "probe": int(task.probe)}


@dataclass
class Outcome:
    """A finished run: its results row, its trials (when kept) and the learner it ended with."""

    row: dict[str, Any]
    trials: dict[str, list] | None = None


def _train(task: Task):
    """Train one task in memory: the compiled learner for the paper's model where numba is
    installed (the paper's constants; select_every's choice of table included), else the training loop. Returns its metrics rows, a function that gives the learner
    it ended with (built only when evaluation or a run folder needs it), and which learner ran."""
    config = task.config
    if config.env_id == PAPER_ENV_ID and config.learner == "q_learning" and not task.probe and not config.env_kwargs:
        from selfrescue_mj.training import compiled as fast

        if fast.available():
            (result,) = fast.train_runs([config], stop_at_first_escape=task.stop_at_first_escape)
            rows = [{"episode": i, "steps": s, "escaped": int(e), "return": r, "epsilon": config.epsilon, "wall_seconds": 0.0}
                    for i, (s, e, r) in enumerate(zip(result.steps.tolist(), result.escaped.tolist(), result.returns.tolist(), strict=True))]
            return rows, result.learner, None, "compiled"
    from selfrescue_mj.training.run import learn

    learner, rows, greedy_escape = learn(config, until_first_escape=task.stop_at_first_escape, probe=task.probe)
    return rows, lambda: learner, greedy_escape, "sb3" if config.learner in DEEP_LEARNERS else "python"


def run_task(task: Task, out_dir: Path, version: str) -> Outcome:
    """Train and, if asked, evaluate one task; a run folder under runs/ when the spec keeps them."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    rows, learner, greedy_escape, engine = _train(task)
    row = {**_parameters(task), **dict.fromkeys(RESULT_COLUMNS, "")}
    first = next((r["episode"] + 1 for r in rows if r["escaped"]), None)
    trained = getattr(learner(), "timesteps", None) if engine == "sb3" else None  # the deep learners: trials cut off included
    row.update(first_escape="" if first is None else first, escapes=sum(r["escaped"] for r in rows), trials=len(rows),
               steps=trained if trained is not None else sum(r["steps"] for r in rows), engine=engine, version=version,
               first_escape_steps="" if first is None else rows[first - 1].get("env_steps", sum(r["steps"] for r in rows[:first])),
               greedy_escape_steps="" if greedy_escape is None else greedy_escape)
    if task.save_run:
        _write_run(out_dir / RUNS_DIR / task.key, task.config, learner(), rows)
    if task.starts:
        from selfrescue_mj.training.evaluation import evaluate_policy

        policy = learner()
        policy.rng = np.random.default_rng(task.config.seed)  # ties seeded as evaluate_run seeds them
        report = evaluate_policy(task.config, policy, starts=task.starts, seed=task.config.seed, rocking=False)
        row.update(bottom_escaped=int(report["bottom_escaped"]), bottom_steps=report["bottom_steps"], success_rate=report["success_rate"],
                   mean_steps=report["mean_steps"], median_steps=report["median_steps"])
    row.update(wall_seconds=round(time.perf_counter() - wall0, 4), cpu_seconds=round(time.process_time() - cpu0, 4))
    trials = None
    if task.keep_trials:
        trials = {"task": task.key, "steps": [r["steps"] for r in rows], "escaped": [r["escaped"] for r in rows],
                  "return": [r["return"] for r in rows]}
        if rows and "env_steps" in rows[0]:  # PPO's trials run side by side: when each ended
            trials["env_steps"] = [r["env_steps"] for r in rows]
        if task.config.continuous:  # its control from the bottom, to set beside bang-bang's
            from selfrescue_mj.training.evaluation import greedy_throttle

            trials["greedy_u"] = greedy_throttle(task.config, learner())
    return Outcome(row, trials)


def _write_run(path: Path, config: TrainConfig, learner, rows: list[dict[str, Any]]) -> None:
    """A run folder as ``train`` leaves it, from a run trained in memory: in a real folder under
    the sweep's own runs/ (a symbolic link planted there is refused, never followed into another
    run), locked as ``train`` locks it."""
    try:
        real_dir(path.parent)
    except ValueError as err:
        raise SweepError(str(err)) from None
    with runs.RunLock(path):
        for name in runs.RUN_FILES:  # a run the sweep lost the row of (killed between the two): made anew
            if os.path.lexists(path / name):
                os.unlink(path / name)
        runs.write_config(path, config)
        runs.write_metrics(path, rows)
        runs.save_table(path, learner, config, len(rows))


def run_batch(tasks: list[Task], out_dir: str, version: str) -> list[Outcome]:
    """What a worker does: every task of a batch, in order."""
    return [run_task(task, Path(out_dir), version) for task in tasks]


def batches(tasks: list[Task], jobs: int) -> list[list[Task]]:
    """Tasks grouped for hand-over: the tabular paper-model runs in batches (PAPER_BATCH at most,
    at least four batches per worker so the cores stay busy to the end), rover and deep-learner
    runs one by one, longest kinds first."""
    quick = [t for t in tasks if t.config.env_id == PAPER_ENV_ID and t.config.learner not in DEEP_LEARNERS]
    paper, other = quick, [t for t in tasks if t not in quick]
    size = max(1, min(PAPER_BATCH, math.ceil(len(paper) / (4 * max(1, jobs))))) if paper else 1
    return [[t] for t in other] + [paper[i:i + size] for i in range(0, len(paper), size)]


# --- the folder --------------------------------------------------------------------------------
def _cell(value: Any) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def _csv_line(row: dict[str, Any]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([_cell(row[c]) for c in COLUMNS])
    return buffer.getvalue()


class SweepFolder:
    """A sweep's folder, locked by this process for as long as it is open."""

    def __init__(self, out_dir: str | os.PathLike, spec: SweepSpec):
        self.path = Path(out_dir)
        if self.path.exists() and not self.path.is_dir():
            raise SweepError(f"{self.path} is a file, not a sweep folder")
        self.path.mkdir(parents=True, exist_ok=True)
        for name in (SPEC_FILE, RESULTS_FILE, TRIALS_FILE, LOCK_FILE):
            try:
                refuse_symlink(self.path / name)
            except ValueError as err:
                raise SweepError(str(err)) from None
        self._lock = None
        self._lock = lock_or_raise(self.path, LOCK_FILE, SweepError,
                                   f"{self.path} is in use by another sweep (pid {{holder}}); wait for it or choose another --out")
        try:
            self._open(spec)
        except BaseException:
            self.close()
            raise

    def _open(self, spec: SweepSpec) -> None:
        """Check that the folder is ``spec``'s (or make it so), with the lock held."""
        spec_path = self.path / SPEC_FILE
        if spec_path.is_file():
            try:
                saved = SweepSpec.from_dict(json.loads(spec_path.read_text(), parse_constant=_no_constant), str(spec_path))
            except (ValueError, TypeError, OverflowError) as err:
                raise SweepError(f"{spec_path} is not a sweep spec: {err}") from None
            if not saved.same_runs(spec):
                raise SweepError(f"{self.path} holds another sweep ({spec_path} differs); choose another --out")
        elif any(self.path.glob("*.csv")) or any(os.path.lexists(self.path / name) for name in (RUNS_DIR, *runs.RUN_FILES)):
            raise SweepError(f"{self.path} holds files but no {SPEC_FILE}: not a sweep folder; choose another --out")
        else:
            write_text_atomic(spec_path, json.dumps(spec.to_json(), indent=2) + "\n")
        self.spec = spec
        self._keys = {task.key for task in spec.tasks()}
        results = self.path / RESULTS_FILE
        if results.is_file():
            self.rows()  # repaired now, before anything is appended to it
            with results.open() as f:
                if tuple(next(csv.reader(f), ())) == FIRST_COLUMNS:
                    _rewrite_in_today_columns(results, spec)

    def close(self) -> None:
        if self._lock is not None:
            os.close(self._lock)  # releases the lock
            self._lock = None

    def __enter__(self) -> SweepFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def rows(self) -> list[dict[str, str]]:
        """The finished runs, as read (strings); a torn last line, from a crash mid-write, is cut off,
        and lines that cannot be counted are set aside with a warning (``read_results``)."""
        return read_results(self.path, repair=True, keys=self._keys)

    def append(self, outcomes: Iterable[Outcome]) -> None:
        """Add finished runs: all the lines whole or none (``files.append_synced``), fsynced before
        the next task counts as done."""
        data = "".join(_csv_line(o.row) for o in outcomes)
        trials = "".join(json.dumps(o.trials) + "\n" for o in outcomes if o.trials is not None)
        if trials:
            append_synced(self.path / TRIALS_FILE, trials)
        append_synced(self.path / RESULTS_FILE, data, header=",".join(COLUMNS) + "\n")


def _no_constant(name: str):
    """JSON has no Infinity or NaN (Python's json reads them): no value of a spec is one."""
    raise ValueError(f"{name} is not a JSON number")


def read_results(out_dir: str | os.PathLike, *, repair: bool = False, keys: set[str] | None = None) -> list[dict[str, str]]:
    """The rows of a sweep's results.csv ([] before the first run ends).

    A last line without its newline is a torn write (a crash mid-append): left out, and with
    ``repair`` cut from the file. Any other line that cannot be counted (damaged: torn, glued to
    another, an unmatched quote, a NUL byte, a bad value; a second row of one task; with ``keys``,
    a run not of this sweep) is named with its line number: with ``repair`` it is moved to
    REJECTED_FILE with a warning on stderr, every good row kept (its run is then done again);
    without, SweepError. A count never changes silently.
    """
    path = Path(out_dir) / RESULTS_FILE
    if not path.is_file():
        return []
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        data = data[:cut]
        if repair:
            os.truncate(path, cut)
    if not data:
        return []
    lines = data.split(b"\n")[:-1]
    columns = _columns(path, lines[0])
    rows, good, bad, seen = [], [lines[0]], [], set()
    for number, line in enumerate(lines[1:], start=2):
        row, problem = _parse_row(line, columns)
        if problem is None and row["task"] in seen:
            problem = f"a second row of task {row['task']}"
        if problem is None and keys is not None and row["task"] not in keys:
            problem = f"task {row['task']} is not a run of this sweep"
        if problem is not None:
            bad.append((number, line, problem))
            continue
        seen.add(row["task"])
        rows.append(row)
        good.append(line)
    if bad:
        if not repair:
            more = f" (and {len(bad) - 1} more lines)" if len(bad) > 1 else ""
            raise SweepError(f"{path} line {bad[0][0]}: {bad[0][2]}{more}; the sweep's command sets such lines aside")
        _set_aside(path, good, bad)
    return rows


def _columns(path: Path, header: bytes) -> tuple[str, ...]:
    """The columns a results.csv's first line names: this version's, or the first version's."""
    try:
        columns = tuple(next(csv.reader([header.decode()], strict=True), ()))
    except (UnicodeDecodeError, csv.Error):
        columns = ()
    if columns not in (COLUMNS, FIRST_COLUMNS):
        raise SweepError(f"{path} has other columns than this version writes; start a new sweep folder")
    return columns


def _parse_row(line: bytes, columns: tuple[str, ...]) -> tuple[dict[str, str] | None, str | None]:
    """A line of results.csv as a row in today's columns, or None and what is wrong with it."""
    try:
        text = line.decode()
    except UnicodeDecodeError:
        return None, "not UTF-8 text"
    if "\0" in text:
        return None, "a NUL byte"
    try:
        fields = next(csv.reader([text], strict=True), [])
    except csv.Error as err:
        return None, f"not a CSV row ({err})"
    if len(fields) != len(columns):
        return None, f"{len(fields)} fields, not {len(columns)} (a torn or glued line)"
    row = dict(zip(columns, fields, strict=True))
    if columns == FIRST_COLUMNS:
        row = _from_first_columns(row)
    if not TASK_KEY.fullmatch(row["task"]):
        return None, f"task {row['task']!r} is not a task key"
    empty = [c for c in REQUIRED_COLUMNS if row[c] == ""]
    if empty:
        return None, f"no value for {', '.join(empty)}"
    try:
        typed([row])
        if not isinstance(json.loads(row["env_kwargs"]), dict):
            raise ValueError("env_kwargs is not a JSON object")
    except (ValueError, TypeError, OverflowError) as err:
        return None, f"a bad value ({err})"
    return row, None


def _set_aside(path: Path, good: list[bytes], bad: list[tuple[int, bytes, str]]) -> None:
    """Move the ``bad`` lines of results.csv to REJECTED_FILE (first, so that a crash between
    the two loses nothing) and rewrite it with the ``good`` ones; a warning line for each."""
    rejected = path.with_name(REJECTED_FILE)
    append_synced(rejected, b"".join(f"# {path.name} line {n}: {problem}\n".encode() + line + b"\n" for n, line, problem in bad))
    data = b"".join(line + b"\n" for line in good)
    write_atomic(path, lambda f: f.write(data))
    shown = 5
    for number, _, problem in bad[:shown]:
        print(f"warning: {path} line {number}: {problem}; moved to {rejected.name}, not counted (a run of this sweep is run again)",
              file=sys.stderr)
    if len(bad) > shown:
        print(f"warning: {path}: {len(bad) - shown} more such lines moved to {rejected.name}", file=sys.stderr)


def read_trials(out_dir: str | os.PathLike) -> dict[str, dict[str, list]]:
    """A sweep's trials.jsonl by task key ({} when the spec kept no trials)."""
    path = Path(out_dir) / TRIALS_FILE
    if not path.is_file():
        return {}
    data = path.read_bytes()
    data = data[:data.rfind(b"\n") + 1]  # a torn last line (a crash mid-append, before appends were whole) left out
    out = {}
    for number, line in enumerate(data.split(b"\n")[:-1], start=1):
        try:
            record = json.loads(line)
            out[record["task"]] = record  # a run done twice (its row lost after its trials were kept) is the same run
        except (ValueError, KeyError, TypeError):
            raise SweepError(f"{path} line {number} is not a record of a run's trials") from None
    return out


def _from_first_columns(row: dict[str, str], tasks: dict[str, Task] | None = None) -> dict[str, str]:
    """A row of a results.csv written before the deep learners, in today's columns: its learner
    from its task in ``tasks`` (a sweep's, by key) where known, else the paper's Q-learner (the
    only learner before Sarsa(lambda) came, one commit before these columns)."""
    task = (tasks or {}).get(row["task"])
    config = task.config if task is not None else None
    new = {**row, "engine": row["learner"], "learner": config.learner if config else ADDED_FIELDS["learner"],
           "observation": ADDED_FIELDS["observation"], "timesteps": str(ADDED_FIELDS["timesteps"]), "probe": "0",
           "first_escape_steps": "", "greedy_escape_steps": ""}
    return {c: new[c] for c in COLUMNS}


def _rewrite_in_today_columns(path: Path, spec: SweepSpec) -> None:
    """results.csv in FIRST_COLUMNS rewritten (atomically) in COLUMNS, each row's learner from the
    sweep's own tasks, so that rows appended now fit it."""
    data = path.read_bytes()
    data = data[:data.rfind(b"\n") + 1]  # a torn last line, from a crash mid-write, is cut off
    tasks = {t.key: t for t in spec.tasks()}
    rows = [_from_first_columns(row, tasks) for row in csv.DictReader(io.StringIO(data.decode()))]
    write_text_atomic(path, ",".join(COLUMNS) + "\n" + "".join(_csv_line(row) for row in rows))


# --- running -----------------------------------------------------------------------------------
def run_sweep(spec: SweepSpec, out_dir: str | os.PathLike, backend, *, progress: bool = True, announce=None) -> list[dict[str, str]]:
    """Run every task of ``spec`` not yet in ``out_dir``'s results on ``backend``; the rows of all.
    ``announce(runs, pending)`` is called once the folder is known to fit, before any run."""
    with SweepFolder(out_dir, spec) as folder:
        done = {row["task"] for row in folder.rows()}
        tasks = spec.tasks()
        pending = [t for t in tasks if t.key not in done]
        if announce is not None:
            announce(len(tasks), len(pending))
        bar = _progress(len(tasks), len(tasks) - len(pending), progress)
        try:
            version = code_version()
            for outcomes in backend.run(batches(pending, backend.jobs), str(folder.path), version):
                folder.append(outcomes)
                bar.update(len(outcomes))
        finally:
            bar.close()
        return folder.rows()


def _progress(total: int, done: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="run", file=sys.stderr, disable=not enabled, dynamic_ncols=True, smoothing=0.1)
