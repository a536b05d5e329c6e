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

Plain module: no ROS import.
"""

from __future__ import annotations

import multiprocessing
import threading
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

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


class Pending(Protocol):
    """A submitted update: result() blocks until it is done (and re-raises its error)."""

    def result(self) -> Any: ...


class Offload:
    """Runs updates as its kind says (see the module docstring); ``close()`` stops its worker."""

    def __init__(self, kind: str = "inline") -> None:
        if kind not in KINDS:
            raise ValueError(f"identify_worker must be one of {', '.join(KINDS)}, got {kind!r}")
        self.kind = kind
        self._pool: Executor | None = None
        #: why the worker process stopped being used (None while it works or was never used)
        self.broken: str | None = None
        self.submitted = 0

    def submit(self, fn: Callable[..., Any], *args: Any) -> Pending:
        """Run fn(*args) as the kind says; its result (or error) from the returned result()."""
        self.submitted += 1
        if self.kind == "inline" or self.broken is not None:
            return _done(fn, args)
        if self._pool is None:
            self._pool = self._make_pool()
        try:
            return _Guarded(self, self._pool.submit(fn, *args), fn, args)
        except (BrokenProcessPool, RuntimeError) as exc:  # a dead worker, a pool shut down
            self.broken = f"worker unavailable ({exc!r}); updates run inline"
            return _done(fn, args)

    def start(self) -> None:
        """Start the worker now (a thread or process kind), so that the first update does not
        wait for it: a worker process takes a second or more to start (a fresh interpreter
        importing numpy and scipy), and a result taken identify_lag_s after its submission
        would hold up the caller that long. (In the main job the first update's wait stalled
        the single-process graph past the tendons' 0.5 s liveliness lease.)"""
        if self.kind == "inline" or self._pool is not None or self.broken is not None:
            return
        self._pool = self._make_pool()
        self._pool.submit(_ready)

    def _make_pool(self) -> Executor:
        if self.kind == "thread":
            return ThreadPoolExecutor(max_workers=1, thread_name_prefix="monitor_update")
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(WORKER_PRELOAD)
        # the worker computes with the caller's BLAS threads (the runner gives the nodes one):
        # the same arithmetic as inline, bit for bit, whatever the environment says now
        return ProcessPoolExecutor(
            max_workers=1, mp_context=ctx, initializer=_use_blas_threads, initargs=(blas_threads(),)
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


def _ready() -> None:
    """The warm-up task (Offload.start): nothing, once the worker runs."""


def blas_threads() -> int | None:
    """The BLAS threads this process computes with (None if no BLAS is loaded)."""
    import numpy  # noqa: F401  (threadpoolctl sees the libraries loaded)
    from threadpoolctl import threadpool_info

    n = [i["num_threads"] for i in threadpool_info() if i.get("user_api") == "blas"]
    return int(n[0]) if n else None


_limits: list[Any] = []  # the worker's BLAS limit, kept for its lifetime


def _use_blas_threads(n: int | None) -> None:
    """A worker's initializer: compute with n BLAS threads (the caller's)."""
    if n is None:
        return
    import numpy  # noqa: F401
    from threadpoolctl import threadpool_limits

    _limits.append(threadpool_limits(limits=n, user_api="blas"))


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
