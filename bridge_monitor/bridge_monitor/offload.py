"""Where the monitor's identification updates run: inline, in a thread, or in a worker process.

The monitor's updates (output-only SSI over the window, some 20-60 ms; the closed-loop fit once a
dither period, up to about 125 ms) are pure functions of plain values. MonitorCore submits
them here and takes their results identify_lag_s of sample time later, so what it reports does
not depend on where they ran; a node that shares its thread with the control loop (a
single-process graph) runs them in a worker process and the loop does not wait for them.

- ``inline``: run at submission (bridge-sim, the report, replays, tests);
- ``thread``: one worker thread (shares the interpreter's lock with the caller: Python-level
  work of the update still delays it);
- ``process``: one worker process (forkserver: a fresh interpreter, never a fork of a process
  that runs DDS threads), the arguments pickled across (the SSI's decimated window is some
  10^4 floats). If the worker dies, the update runs inline from then on and ``broken`` says
  why.

A caller that knows an update's arguments before it submits it (the simulator, which has the
samples ahead of the monitor: MonitorCore.lookahead) can ``prefetch`` it: the update starts
then, on one of ``workers`` workers, and the later ``submit`` with equal arguments (compared
in full) takes its result instead of starting it again. What was prefetched and never
submitted is dropped; a submit that matches no prefetch runs as the kind says.

Plain module: no ROS import.
"""

from __future__ import annotations

import multiprocessing
import os
import select
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

import numpy as np

#: The ways an update can run (the monitor's identify_worker parameter).
KINDS = ("inline", "thread", "process")

#: Default sample time (s) from an identification's window end to the first status that
#: carries it (MonitorConfig.identify_lag_s): an update of 20-140 ms is done well within it
#: in real time, and a lockstep graph up to some 4x real time does not wait for it.
IDENTIFY_LAG_S = 0.5

#: How long close() lets an update under way finish before it kills the worker process, s.
CLOSE_TIMEOUT_S = 1.0

#: What the worker process imports once at its start (the updates' modules, not the caller's).
WORKER_PRELOAD = ["bridge_monitor.identification", "bridge_monitor.closed_loop_id"]

#: At most this many prefetched updates wait for their submit; the oldest is dropped beyond.
MAX_PREFETCHED = 64

#: Worker processes of a caller that prefetches (bridge-sim --bag's default): two kept the
#: updates of a 200 Hz run ahead of the bag on this project's 2-core machine (BENCHMARKS.md).
PREFETCH_WORKERS = 2


class Pending(Protocol):
    """A submitted update: result() blocks until it is done (and re-raises its error)."""

    def result(self) -> Any: ...


class Offload:
    """Runs updates as its kind says (see the module docstring); ``close()`` stops its worker."""

    def __init__(self, kind: str = "inline", workers: int = 1) -> None:
        if kind not in KINDS:
            raise ValueError(f"identify_worker must be one of {', '.join(KINDS)}, got {kind!r}")
        if workers < 1:
            raise ValueError(f"an offload needs at least one worker, got {workers}")
        self.kind = kind
        self.workers = int(workers)
        self._pool: Executor | None = None
        #: why the worker process stopped being used (None while it works or was never used)
        self.broken: str | None = None
        self.submitted = 0
        #: prefetched updates waiting for their submit, oldest first: (fn, args, pending)
        self._prefetched: list[tuple[Callable[..., Any], tuple[Any, ...], Pending]] = []
        #: submits that took a prefetched result; prefetches dropped unclaimed
        self.prefetch_hits = 0
        self.prefetch_dropped = 0

    def submit(self, fn: Callable[..., Any], *args: Any) -> Pending:
        """Run fn(*args) as the kind says (or take the prefetch of the same call); its result
        (or error) from the returned result()."""
        self.submitted += 1
        for i, (f, a, pending) in enumerate(self._prefetched):
            if f is fn and same_arguments(a, args):
                self.prefetch_dropped += i  # the older ones will not be asked for
                del self._prefetched[: i + 1]
                self.prefetch_hits += 1
                return pending
        return self._start(fn, args)

    def prefetch(self, fn: Callable[..., Any], *args: Any) -> None:
        """Start fn(*args) now on a worker, for a later submit of the same call to take. Does
        nothing inline (nothing would be gained) or once the worker is broken."""
        if self.kind == "inline" or self.broken is not None:
            return
        self._prefetched.append((fn, args, self._start(fn, args)))
        if len(self._prefetched) > MAX_PREFETCHED:
            del self._prefetched[0]
            self.prefetch_dropped += 1

    def _start(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> Pending:
        if self.kind == "inline" or self.broken is not None:
            return _done(fn, args)
        if self._pool is None:
            self._pool = self._make_pool()
        try:
            return _Guarded(self, self._pool.submit(fn, *args), fn, args)
        except (BrokenProcessPool, RuntimeError) as exc:  # a dead worker, a pool shut down
            self.broken = f"worker unavailable ({exc!r}); updates run inline"
            return _done(fn, args)

    def start(self, background: bool = False) -> None:
        """Start the workers now (a thread or process kind), so that the first update does not
        wait for them: a worker process takes a second or more to start (a fresh interpreter
        importing numpy and scipy), and a result taken identify_lag_s after its submission
        would hold up the caller that long. (In the main job the first update's wait stalled
        the single-process graph past the tendons' 0.5 s liveliness lease.) `background`:
        from a thread of its own, so that the caller does not wait for that start either (a
        submit meanwhile waits for it)."""
        if self.kind == "inline" or self._pool is not None or self.broken is not None:
            return
        pool = self._pool = self._make_pool()

        def warm_up() -> None:
            try:
                for _ in range(self.workers):  # the pool starts a worker per waiting task
                    pool.submit(_ready)
            except (BrokenProcessPool, RuntimeError):  # closed meanwhile: nothing to start
                pass

        if background:
            threading.Thread(target=warm_up, name="offload_start", daemon=True).start()
        else:
            warm_up()

    def _make_pool(self) -> Executor:
        if self.kind == "thread":
            return ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="monitor_update")
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(WORKER_PRELOAD)
        # the worker computes with the caller's BLAS threads, library by library (the runner
        # gives the nodes one): the same arithmetic as inline, bit for bit, whatever the
        # environment says now
        return ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=ctx,
            initializer=_init_worker,
            initargs=(blas_threads(), os.getpid()),
        )

    def worker_pids(self) -> list[int]:
        """The worker process's pid (empty unless a process worker has started)."""
        procs = getattr(self._pool, "_processes", None) or {}
        return sorted(procs)

    def close(self, timeout_s: float = CLOSE_TIMEOUT_S) -> None:
        """Stop the worker: what is queued is dropped, an update under way may finish within
        timeout_s (s), and a worker process still busy after that is killed.

        The pool's own thread is joined before this returns. Python 3.11's exit handler for
        process pools writes to that thread's wake-up pipe unlocked, and a thread that closes
        the pipe at the same time makes that write fail at exit with EBADF and a traceback.
        """
        pool, self._pool = self._pool, None
        self._prefetched.clear()
        if pool is None:
            return
        manager = getattr(pool, "_executor_manager_thread", None)
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        if isinstance(manager, threading.Thread):
            manager.join(timeout_s)
            if manager.is_alive():
                for proc in procs:
                    proc.kill()
                manager.join(timeout_s)


def same_arguments(a: tuple[Any, ...], b: tuple[Any, ...]) -> bool:
    """Whether two calls' arguments are the same: arrays bit for bit (shape, layout and dtype
    too: a -0.0 is not a 0.0, a NaN is itself), anything else by ==."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not (
                isinstance(x, np.ndarray)
                and isinstance(y, np.ndarray)
                and x.shape == y.shape
                and x.strides == y.strides  # the memory layout, which BLAS may round by
                and x.dtype == y.dtype
                and x.tobytes() == y.tobytes()
            ):
                return False
        elif not (x is y or x == y):
            return False
    return True


def _ready() -> None:
    """The warm-up task (Offload.start): nothing, once the worker runs."""


def blas_threads() -> dict[str, int]:
    """The threads of each BLAS library this process has, by file path. numpy and scipy each
    bundle their own OpenBLAS, and each starts with the OPENBLAS_NUM_THREADS of when it was
    loaded: a process can compute with 2 threads in numpy and 1 in scipy's LAPACK."""
    import numpy  # noqa: F401  (threadpoolctl sees the libraries loaded)
    import scipy.linalg  # noqa: F401  (what the updates call)
    from threadpoolctl import threadpool_info

    return {
        str(i["filepath"]): int(i["num_threads"])
        for i in threadpool_info()
        if i.get("user_api") == "blas"
    }


_limits: list[Any] = []  # the worker's BLAS limits, kept for its lifetime


def _init_worker(threads: dict[str, int], caller_pid: int) -> None:
    """A worker process's initializer: the caller's BLAS threads, SIGINT ignored (a Ctrl-C in
    a terminal reaches the whole process group; the caller decides), and an end when the caller
    ends. A forkserver worker is the child of the fork server, not of the caller, and holds
    the server's pipes: a caller killed without closing its Offload (SIGTERM, SIGKILL) left
    the server and its workers waiting for ever."""
    _use_blas_threads(threads)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C is the caller's to act on
    threading.Thread(
        target=_exit_with, args=(caller_pid,), name="offload_caller_watch", daemon=True
    ).start()


def _exit_with(pid: int) -> None:
    """Wait for process `pid` to end, then end this process (os._exit: no cleanup owed)."""
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):  # no pidfd (a kernel before 5.3): look once a second
        while True:
            try:
                os.kill(pid, 0)  # a PermissionError would say it runs, as another user's
            except ProcessLookupError:
                break
            except PermissionError:
                pass
            time.sleep(1.0)
    else:
        select.select([fd], [], [])
    os._exit(0)


def _use_blas_threads(threads: dict[str, int]) -> None:
    """A worker's initializer: each BLAS library with the caller's threads (blas_threads): the
    same arithmetic as the caller's, bit for bit (a count of 1 and of 2 round differently)."""
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import ThreadpoolController

    controller = ThreadpoolController()
    for path, n in threads.items():
        _limits.append(controller.select(filepath=path).limit(limits=n))


def known(result: Any) -> Pending:
    """A Pending whose result is already known."""
    fut: Future[Any] = Future()
    fut.set_result(result)
    return fut


def _done(fn: Callable[..., Any], args: tuple[Any, ...]) -> Pending:
    fut: Future[Any] = Future()
    try:
        fut.set_result(fn(*args))
    except Exception as exc:  # re-raised by result(), as a worker's would be
        fut.set_exception(exc)
    return fut


class _Guarded:
    """A worker's future whose result() runs the update inline if the worker died."""

    def __init__(
        self, owner: Offload, fut: Future[Any], fn: Callable[..., Any], args: tuple[Any, ...]
    ) -> None:
        self._owner, self._fut, self._fn, self._args = owner, fut, fn, args

    def result(self) -> Any:
        try:
            return self._fut.result()
        except BrokenProcessPool as exc:
            self._owner.broken = f"worker process died ({exc}); updates run inline"
            return self._fn(*self._args)
