"""Where a sweep's tasks run: worker processes on this machine, or a Ray cluster (a local one bound to 127.0.0.1, or --address)."""

from __future__ import annotations

import ctypes
import functools
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from selfrescue_mj.core.errors import SetupError
from selfrescue_mj.experiments.sweeps.engine import Outcome, SweepError, run_batch
from selfrescue_mj.experiments.sweeps.spec import Task

BACKENDS = ("local", "ray")


def _die_with_parent(parent: int) -> None:
    """In a worker: SIGTERM when the sweep's process (``parent``) dies, even by SIGKILL (Linux),
    so no run goes on training for nobody. The worker runs this only after its interpreter has
    started and imported the package (a second or so): a parent killed before then is already
    gone, and no signal would come, so the worker ends at once if its parent is not ``parent``."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: watch for the parent's end instead
        threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True).start()
    if os.getppid() != parent:
        os._exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the sweep's to handle


def _exit_when_orphaned(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


class LocalBackend:
    """``jobs`` worker processes (default: every core); 1 runs the tasks in this process.

    The workers outlive a sweep: the next sweep of the same backend (reproduce runs a score of
    them) reuses them, where fresh ones would each import the package, MuJoCo and torch again.
    An interrupted sweep stops them, and ``close`` ends them.
    """

    def __init__(self, jobs: int | None = None):
        jobs = (os.cpu_count() or 1) if jobs is None else jobs
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f"--jobs must be a whole number of at least 1, got {jobs!r}")
        self.jobs = jobs
        self._pool: ProcessPoolExecutor | None = None

    def run(self, batches: list[list[Task]], out_dir: str, version: str) -> Iterator[list[Outcome]]:
        """Each batch's outcomes as soon as it is done (in the order they finish)."""
        return self.map(functools.partial(run_batch, out_dir=out_dir, version=version), batches)

    def map(self, function, items: list) -> Iterator:
        """``function(item)`` of every item, each as soon as it is done (in the order they finish);
        ``function`` must be importable (the workers are fresh interpreters)."""
        if self.jobs == 1:
            for item in items:
                yield function(item)
            return
        if self._pool is None:
            # Fresh interpreters, not forks: no copy of the parent's threads (tqdm's monitor) or
            # locks. The pool starts a worker only when a task waits for one.
            self._pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_die_with_parent, initargs=(os.getpid(),))
        finished_all = False
        try:
            waiting: set[Future] = {self._submit(function, item) for item in items}
            while waiting:
                finished, waiting = wait(waiting, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield _result(future)
            finished_all = True
        finally:
            # On Ctrl-C or an error: no new item starts, and running ones are stopped; what was
            # appended stands and a re-run resumes from it.
            if not finished_all:
                self.close()

    def _submit(self, function, item) -> Future:
        """The pool's ``submit``, a worker's death before every item was submitted as the one line."""
        try:
            return self._pool.submit(function, item)
        except BrokenProcessPool:  # submit itself says so
            raise SweepError(WORKER_DIED) from None
        except (OSError, ValueError):
            # The pool's manager thread tears a broken pool down (closing its queue's pipe) without
            # the lock submit holds, so a worker that dies while submit starts another can fail
            # that start on a pipe closed under it ("bad value(s) in fds_to_keep"): the death is
            # the cause, and the pool says so by then.
            if getattr(self._pool, "_broken", False):
                raise SweepError(WORKER_DIED) from None
            raise

    def __enter__(self) -> LocalBackend:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """End the workers, and any task still running on them."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            if process.is_alive():
                process.terminate()
        pool.shutdown(wait=True, cancel_futures=True)


WORKER_DIED = ("a worker process of the sweep died (killed, or out of memory?); the runs finished before it are kept: "
               "the same command again resumes the sweep")
"""The one line for a local worker that died, wherever the pool notices it."""


def _result(future: Future):
    try:
        return future.result()
    except BrokenProcessPool:
        raise SweepError(WORKER_DIED) from None


RAY_LOCAL_ONLY = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
"""Environment for a Ray instance of this machine alone. Ray 2.60 turns a node address of
127.0.0.1 into the machine's routable one and binds its gRPC servers to every interface; with
clusters off (its own switch, the default on macOS and Windows) its node address is loopback and
every server binds there. Usage statistics off: nothing leaves the machine."""


def _on_loopback(address: str) -> bool:
    """Whether ``address`` (host:port, or ray://host:port) is this machine's loopback."""
    host = address.removeprefix("ray://").rpartition(":")[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1")


class RayBackend:
    """Ray tasks, one per batch. Without ``address`` a Ray instance is started for the sweep, its
    every server bound to 127.0.0.1 and its dashboard off (``dashboard=True`` turns it on);
    ``address`` joins an existing cluster (``auto``, or ``ray://host:10001`` for Ray Client), whose
    workers need this package installed."""

    def __init__(self, address: str | None = None, jobs: int | None = None, dashboard: bool = False):
        # A cluster on this machine's loopback is joined as a local instance is run: Ray would
        # otherwise take 127.0.0.1 for the machine's routable address, where such a cluster does not listen.
        local = not address or _on_loopback(address)
        if local:
            os.environ.update(RAY_LOCAL_ONLY)  # before Ray is imported: it reads them then, and its processes inherit them
        try:
            import ray
            from ray._private import ray_constants
        except ImportError:
            raise SetupError("--backend ray needs Ray: pip install 'selfrescue_mj[ray]'") from None
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            if local:
                ray_constants.ENABLE_RAY_CLUSTER = False  # in case Ray was imported before the environment was set
            kwargs = {"include_dashboard": dashboard, "log_to_driver": False, "configure_logging": False}
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(num_cpus=jobs, **kwargs)
        self.jobs = jobs or int(ray.cluster_resources().get("CPU", 1))
        self._remote = ray.remote(num_cpus=1)(run_batch)

    def run(self, batches: list[list[Task]], out_dir: str, version: str) -> Iterator[list[Outcome]]:
        ray = self._ray
        waiting = [self._remote.remote(batch, out_dir, version) for batch in batches]
        try:
            while waiting:
                finished, waiting = ray.wait(waiting, num_returns=1)
                for ref in finished:
                    yield self._result(ref)
        finally:
            for ref in waiting:
                ray.cancel(ref, force=True)

    def _result(self, ref):
        """A task's outcomes; its error as the sweep's own when it is one of ours (a folder that does
        not fit: one line, not Ray's copy of the remote traceback), or as one line if Ray lost it."""
        exceptions = self._ray.exceptions
        try:
            return self._ray.get(ref)
        except exceptions.RayTaskError as err:
            if isinstance(err.cause, (ValueError, OSError)):
                raise err.cause from None
            raise
        except exceptions.RayError as err:
            first = (str(err).strip().splitlines() or [type(err).__name__])[0]
            raise SweepError(f"a Ray task of the sweep was lost ({first}); the runs finished before it are kept: "
                             "the same command again resumes the sweep") from None

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()


def make_backend(name: str, *, jobs: int | None = None, address: str | None = None, dashboard: bool = False):
    """The backend called ``name`` (one of BACKENDS)."""
    if name == "local":
        if address:
            raise ValueError("--address is for --backend ray")
        return LocalBackend(jobs)
    if name == "ray":
        return RayBackend(address, jobs, dashboard)
    raise ValueError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")
