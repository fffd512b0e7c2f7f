"""Where parallel work runs: joblib everywhere, the backend a setting.

Library code calls :func:`parallel_map`, which hands independent tasks to
``joblib.Parallel()`` and lets the active ``joblib.parallel_config`` choose where they run.
:func:`backend` sets that configuration:

* ``"loky"`` (default): worker processes on this machine;
* ``"threading"``: threads (numpy releases the GIL in the heavy parts);
* ``"dask"``: a ``dask.distributed`` cluster — ``Client(scheduler)`` is opened and
  ``joblib.parallel_config(backend="dask")`` routes the tasks to its workers (``scheduler``
  None starts a local cluster).

Tasks never write into their arguments (joblib passes arrays over 1 MB to loky workers as
read-only memmaps) and carry their own seeds, so results never depend on the backend or on
``n_jobs``.

Worker processes never outlive the work: loky workers are started with SIGINT and SIGTERM
blocked (a Ctrl-C reaches the whole process group, and a worker still importing its modules
would print a traceback; the resource tracker is started before, because its own start
unblocks them), then ignore Ctrl-C — the parent handles it — and leave as soon as their
parent process is gone, even after a ``kill -9`` of it (``_worker_start``).
:func:`stop_workers` closes the result iterators an interrupt left open and kills the
workers, quietly (an interrupted command calls it before it prints its one line).

:func:`one_blas_thread` runs a block with BLAS on one thread (results that do not depend on
n_jobs: a multi-threaded product sums in another order), through one threadpoolctl
controller per process — a fresh ``threadpool_limits`` rescans every loaded library each
time (about 4 ms), which small per-configuration blocks paid again and again.
"""

from __future__ import annotations

import os
import signal
import threading
import time
import warnings
import weakref
from contextlib import contextmanager, nullcontext
from numbers import Integral

import joblib
from joblib.parallel import LokyBackend, get_active_backend
from threadpoolctl import ThreadpoolController

from placement.errors import PlacementError

BACKENDS = ("loky", "threading", "dask")

#: this process's threadpoolctl controller, made on first use (the BLAS libraries are
#: loaded by then: numpy and scipy are imported before any block runs)
_controller: ThreadpoolController | None = None


def one_blas_thread():
    """A context manager: BLAS on one thread inside the block, as before it after."""
    global _controller
    if _controller is None:
        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")


def check_jobs(n_jobs, where: str = "n_jobs") -> int | None:
    """``n_jobs`` as joblib reads it — a nonzero integer: k ≥ 1 workers, −1 every core, −k
    every core but k − 1 (at least one) — or None (every core); anything else is a
    :class:`PlacementError` naming ``where``. The one rule of a study file's ``n_jobs``, the
    ``--n-jobs`` flags and the library's ``n_jobs`` arguments."""
    if n_jobs is not None and (isinstance(n_jobs, bool) or not isinstance(n_jobs, Integral)
                               or n_jobs == 0):
        raise PlacementError(f"{where}: expected a nonzero integer (k workers, -1 every "
                             f"core, -k every core but k-1), got {n_jobs!r}")
    return None if n_jobs is None else int(n_jobs)


def effective_jobs(n_jobs, n_tasks: int) -> int:
    """Workers to use for ``n_tasks`` tasks: ``n_jobs`` (:func:`check_jobs`), ``None`` or -1
    meaning every core (with the dask backend: every worker thread of the cluster), ``-k``
    all but k−1; never more than the tasks."""
    n_jobs = check_jobs(n_jobs)
    if n_jobs is None:
        n_jobs = -1
    if n_jobs < 0:
        n_jobs = max(joblib.effective_n_jobs(n_jobs), 1)     # asks the active backend
    return max(min(n_jobs, n_tasks), 1)


def parallel_map(func, arg_tuples, n_jobs=None) -> list:
    """``[func(*args) for args in arg_tuples]``, in order, run by joblib's active backend.

    ``func`` must be a module-level function (it is pickled for process and dask workers).
    With one effective worker the tasks run in this process without a pool.
    """
    return list(parallel_imap(func, arg_tuples, n_jobs))


def parallel_imap(func, arg_tuples, n_jobs=None):
    """The results of :func:`parallel_map` as an iterator, in order: each one as soon as it
    and those before it are done, while the workers go on with the next tasks."""
    global _started
    arg_tuples = list(arg_tuples)
    jobs = effective_jobs(n_jobs, len(arg_tuples))
    if jobs == 1:
        return (func(*args) for args in arg_tuples)
    loky = isinstance(get_active_backend()[0], LokyBackend)
    setup = (joblib.parallel_config(backend="loky", initializer=_worker_start,
                                    initargs=(os.getpid(),)) if loky else nullcontext())
    _started = _started or loky
    if loky:
        _start_resource_tracker()
    with setup, _signals_blocked():           # workers start with them blocked (module doc)
        outputs = joblib.Parallel(n_jobs=jobs, return_as="generator")(
            joblib.delayed(func)(*args) for args in arg_tuples)
        _unfinished.add(outputs)              # before a signal held back here is delivered
    return _consumed(outputs)


#: joblib's warning when its generator is dropped before the end: advice to a developer
#: about the task iterator; here it only ever follows an error or an interrupt, reported
#: on their own
_LEFT_EARLY = r".*(tasks have been successfully executed|tasks which were still being processed)"


def _consumed(outputs):
    """``outputs`` (joblib's generator), closed without joblib's early-exit warning when
    the consumer stops before the end."""
    try:
        for result in outputs:  # noqa: UP028 (``yield from`` would close ``outputs`` itself)
            yield result
    finally:
        _close_quietly(outputs)


def _close_quietly(outputs) -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=_LEFT_EARLY, category=UserWarning)
        outputs.close()


#: seconds between two checks of a loky worker that its parent process is alive
PARENT_CHECK_SECONDS = 0.5
_SIGNALS = {signal.SIGINT, signal.SIGTERM}
#: whether this process has started loky workers (so that :func:`stop_workers` has work)
_started = False
#: joblib's result generators not yet finished or collected (:func:`stop_workers` closes
#: them)
_unfinished = weakref.WeakSet()


@contextmanager
def _signals_blocked():
    """SIGINT and SIGTERM held back in this thread (and so in the processes and threads it
    starts) inside the block; one that arrives meanwhile is delivered at its end."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _start_resource_tracker() -> None:
    """Start the standard library's resource tracker now, before the signals are blocked:
    loky starts it with its first worker if it is not running, and its start (Python 3.11)
    unblocks SIGINT and SIGTERM in the calling thread instead of restoring the mask it found,
    so that the workers launched right after it would start unprotected."""
    from multiprocessing import resource_tracker
    resource_tracker.ensure_running()


def _worker_start(parent: int) -> None:
    """First call in every loky worker: Ctrl-C ignored (the parent stops the workers),
    SIGTERM back to its default, and a thread that ends the worker when its parent process
    ``parent`` is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="vgt-parent-watch").start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_SECONDS)
    os._exit(1)


def stop_workers() -> None:
    """Close the result iterators still open (an interrupt left them behind, and garbage
    collection would close them at some later moment), then kill the loky worker processes
    this process started (none: nothing to do). Both shut the pool down under loky's own
    threads, which can fail on the way (``_pool_threads_quiet``)."""
    global _started
    with _pool_threads_quiet():
        for outputs in list(_unfinished):
            _close_quietly(outputs)
        if _started:
            from joblib.externals.loky import get_reusable_executor
            get_reusable_executor(reuse=True).shutdown(wait=True, kill_workers=True)
            _started = False


#: the threads of a loky pool (its manager and its queues' feeders)
_POOL_THREADS = ("ExecutorManagerThread", "QueueFeederThread")


@contextmanager
def _pool_threads_quiet():
    """Inside the block an exception that ends one of the pool's own threads is not printed:
    killing the workers cancels the queued tasks, and loky's manager thread, still moving
    them to the workers' queue, can then fail on one it no longer knows (``KeyError``) —
    noise about a pool that is being torn down on purpose. Other threads' are printed."""
    previous = threading.excepthook

    def hook(args):
        if args.thread is None or not args.thread.name.startswith(_POOL_THREADS):
            previous(args)
    threading.excepthook = hook
    try:
        yield
    finally:
        threading.excepthook = previous


@contextmanager
def backend(name: str | None = "loky", scheduler: str | None = None):
    """Context in which :func:`parallel_map` (and any joblib code) runs on ``name``.

    ``scheduler`` is the address of a dask.distributed scheduler (``"tcp://host:8786"``), only
    with ``name="dask"``. Yields the dask ``Client`` (or None).
    """
    name = name or "loky"
    if name not in BACKENDS:
        raise PlacementError(f"unknown parallel backend {name!r} (use {', '.join(BACKENDS)})")
    if scheduler is not None and name != "dask":
        raise PlacementError(f"a scheduler address needs the dask backend, not {name!r}")
    if name != "dask":
        with joblib.parallel_config(backend=name):
            yield None
        return
    try:
        from dask.distributed import Client
    except ImportError:
        raise PlacementError("the dask backend needs dask.distributed "
                             "(pip install 'dask[distributed]')") from None
    with Client(scheduler) as client, joblib.parallel_config(backend="dask"):
        yield client
