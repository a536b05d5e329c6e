"""Real-time scheduling of a control-loop process: every thread under SCHED_FIFO (Linux).

The plant and the tendons are the control loop; on a machine they share with the monitor, the
recorder and anything else, the kernel's fair scheduler lets those delay a sample or a command
by tens of milliseconds. Under SCHED_FIFO a loop thread that becomes runnable preempts every
normal thread at once (BENCHMARKS.md, "The control loop under SCHED_FIFO"). It is what a
deployment on a PREEMPT_RT kernel does too (`chrt -f`), applied here from the node's
``realtime_priority`` parameter so that a scenario or a parameter file can ask for it.

- Every thread of the calling process gets the policy (Fast DDS's receive and event threads
  exist before the node reads its parameters); threads started later inherit it, and so would
  a child process (the loop's nodes start none). SCHED_RESET_ON_FORK is not set: Linux applies
  it to new threads too, so the executor's threads started later would run at normal priority.
- Needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO (``ulimit -r``) of at least the priority + 1
  (the guard's, tried first). Refused, the process stays on the normal scheduler and the
  outcome says why and what to do: a node logs it as a warning and runs on.
- **Its safe state is the normal scheduler.** A loop that cannot keep its rate runs flat out,
  and under SCHED_FIFO (with the kernel's real-time throttling off, as on this project's test
  machine) it takes its cores from every other process: at 500 Hz here the plant and a tendon
  held both cores and the recorder wrote nothing more. `CpuGuard`, a thread one priority above
  the loop's, puts every thread back on the normal scheduler for good once, over
  `GUARD_WINDOW_S`, the process used more than ``realtime_cpu_limit`` of one core or the host's
  cores were almost never idle, and says why (the node logs an ERROR; the plant's /diagnostics
  value ``scheduling`` keeps the reason).
- Memory is not locked (mlockall): with Python's allocator the loop's page faults were not what
  delayed it here.
- **The heap of the start-up is frozen** (`freeze_heap`, in every node process and node group
  once its nodes are built and before they start, whatever its scheduling). After its imports
  a node's process holds some 85 000 objects that the cyclic garbage collector tracks (rclpy,
  numpy, scipy, the nodes), and a full collection walks all of them: 64 ms here, thirteen
  ticks at 200 Hz, at a moment no one chooses. `gc.freeze()` moves them out of the
  collector's reach, so that a full collection walks only what the run itself created
  (BENCHMARKS.md, "The collector's pauses").

Plain module (no rclpy): the nodes, the node group and the tests share it.
"""

from __future__ import annotations

import contextlib
import gc
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from bridge_graph.schema import Param

#: The loop priorities accepted: Linux's SCHED_FIFO range is 1-99, and the CPU guard runs one
#: above the loop, so 98 is the highest; 0 asks for none.
PRIORITY_RANGE = (0, 98)
#: The parameter of the loop's nodes (plant, tendon) that asks for it.
PARAMETER = "realtime_priority"
PARAMETER_DESCRIPTION = (
    "SCHED_FIFO priority (1-98) for every thread of the node's own process, so that the "
    "control loop preempts the monitor and the recorder; 0 = the normal scheduler. Needs root, "
    "CAP_SYS_NICE or ulimit -r of the priority + 1 (its CPU guard runs one above); refused, "
    "the node warns and runs at normal priority. Not applied in a node group, whose one "
    "process serves several nodes"
)
#: The guard's limit parameter and its default, fraction of one core.
CPU_LIMIT_PARAMETER = "realtime_cpu_limit"
CPU_LIMIT_DEFAULT = 0.8
#: The guard's window and check period, s of wall time.
GUARD_WINDOW_S = 2.0
GUARD_PERIOD_S = 0.25
#: The host counts as saturated when its cores were idle less than this fraction of the window.
HOST_IDLE_MIN = 0.01
#: Passes over the threads when leaving FIFO (threads started meanwhile are caught by the next).
LEAVE_PASSES = 3
#: The parameters as the loop's node schemas declare them.
CPU_LIMIT_PARAM = Param(
    CPU_LIMIT_PARAMETER,
    CPU_LIMIT_DEFAULT,
    "under realtime_priority: the CPU use (fraction of one core, over the last "
    f"{GUARD_WINDOW_S:g} s) above which the process goes back to the normal scheduler for "
    "good, so that a loop that cannot keep its rate does not take the host's cores (a loop "
    "node used 0.12-0.40 of a core at 200 Hz here)",
    range=(0.05, 8.0),
    read_only=True,
)
PRIORITY_PARAM = Param(
    PARAMETER,
    0,
    PARAMETER_DESCRIPTION,
    range=(float(PRIORITY_RANGE[0]), float(PRIORITY_RANGE[1])),
    read_only=True,
)


@dataclass(frozen=True)
class Outcome:
    """What a request for real-time scheduling did."""

    #: the priority asked for (0: none asked)
    priority: int
    #: the threads that now run under SCHED_FIFO at that priority
    threads: int
    #: empty when applied (or not asked for); else why not and what to do
    refused: str = ""

    @property
    def applied(self) -> bool:
        return self.priority > 0 and not self.refused

    def describe(self) -> str:
        """One line for a log or a diagnostic value."""
        if self.priority == 0:
            return "normal scheduler (realtime_priority 0)"
        if self.refused:
            return f"normal scheduler: {self.refused}"
        return f"SCHED_FIFO priority {self.priority} ({self.threads} threads)"


def freeze_heap() -> int:
    """Collect, then move every object alive to the collector's permanent generation
    (gc.freeze): the modules, classes and nodes of the start-up are never walked again, and a
    full collection later takes what the run created only. Call it once the process's nodes
    are built, before they start: the collection takes tens of milliseconds (64 ms measured),
    and a realtime plant's ticks are due from its start (called after it, it cost the first
    13 ticks at 200 Hz). Returns how many objects are frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def guard_priority(priority: int) -> int:
    """The CPU guard's SCHED_FIFO priority for a loop at `priority`: one above it."""
    return priority + 1


def check_priority(priority: int) -> None:
    """ValueError naming the range for a priority Linux does not accept."""
    lo, hi = PRIORITY_RANGE
    if isinstance(priority, bool) or not isinstance(priority, int) or not lo <= priority <= hi:
        raise ValueError(f"{PARAMETER} {priority!r}: give an integer from {lo} to {hi}")


def _threads(me_last: bool = False) -> list[int]:
    """The thread ids of this process (/proc/self/task), the calling thread's first (or last)."""
    try:
        tids = sorted(int(t) for t in os.listdir("/proc/self/task"))
    except OSError:
        tids = []
    me = threading.get_native_id()
    others = [t for t in tids if t != me]
    return [*others, me] if me_last else [me, *others]


def enter_fifo(
    priority: int,
    setscheduler: Callable[[int, int, os.sched_param], None] | None = None,
) -> Outcome:
    """Put every thread of this process under SCHED_FIFO at `priority` (1-98); 0 does nothing.

    setscheduler: os.sched_setscheduler unless a test gives another. A refusal (EPERM, or a
    platform without SCHED_FIFO) is returned in the outcome, never raised; a thread that ends
    while the threads are walked is skipped.
    """
    check_priority(priority)
    if priority == 0:
        return Outcome(0, 0)
    fifo = getattr(os, "SCHED_FIFO", None)
    if fifo is None or not hasattr(os, "sched_param"):
        return Outcome(priority, 0, "this platform has no SCHED_FIFO (Linux only)")
    setter = setscheduler if setscheduler is not None else os.sched_setscheduler
    param = os.sched_param(priority)
    guard = guard_priority(priority)
    try:  # the guard's priority, one above, must be allowed too: tried on this thread first
        setter(threading.get_native_id(), fifo, os.sched_param(guard))
    except PermissionError:
        return Outcome(
            priority,
            0,
            f"the kernel refused SCHED_FIFO priority {guard} (the loop's {priority} and its CPU "
            f"guard's one above; EPERM): run as root, grant CAP_SYS_NICE, or raise the "
            f"real-time limit (ulimit -r {guard}, rtprio {guard} in /etc/security/limits.conf)",
        )
    done = 0
    for i, tid in enumerate(_threads()):
        try:
            setter(tid, fifo, param)
        except PermissionError:
            if i == 0:  # this thread, now at the guard's priority: back to normal
                with contextlib.suppress(OSError):
                    setter(tid, os.SCHED_OTHER, os.sched_param(0))
            raise  # allowed one above, refused at the loop's own: not a user's setting
        except ProcessLookupError:
            continue  # the thread ended
        done += 1
    return Outcome(priority, done)


def host_cpu_times() -> tuple[float, float] | None:
    """The host's (idle, total) CPU time over all cores since boot, in clock ticks (/proc/stat's
    first line; idle includes iowait); None where there is no /proc/stat."""
    try:
        with open("/proc/stat") as f:
            fields = [float(x) for x in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return None
    return fields[3] + fields[4], sum(fields)


def leave_fifo(setscheduler: Callable[[int, int, os.sched_param], None] | None = None) -> int:
    """Put every thread of this process back on the normal scheduler (always permitted); the
    number of threads changed."""
    setter = setscheduler if setscheduler is not None else os.sched_setscheduler
    done: set[int] = set()
    for _ in range(LEAVE_PASSES):  # again: a FIFO thread may have started one meanwhile
        new = [t for t in _threads(me_last=True) if t not in done]
        if not new:
            break
        for tid in new:  # the calling thread last: it stays above the others until they are down
            with contextlib.suppress(OSError):  # ended (ESRCH), or anything else: go on
                setter(tid, os.SCHED_OTHER, os.sched_param(0))
                done.add(tid)
    return len(done)


class CpuGuard:
    """Drops a SCHED_FIFO process back to the normal scheduler for good (module docstring: the
    safe state) once, over the last `window_s` of wall time, either

    - the process used more than `limit` of one core (the loop does not keep its rate), or
    - the host's cores were idle less than HOST_IDLE_MIN of the time (/proc/stat): the loop's
      processes together may hold every core, though each is under its own limit, and then
      nothing on the normal scheduler runs. (A host kept busy by normal work alone trips it
      too: the loop then gives up its priority, the conservative side.)

    `check()` does one step; `start()` runs check() every GUARD_PERIOD_S in a daemon thread
    one priority above the loop's (it ends with the process), so that a loop thread running
    flat out cannot keep it from running. An error inside the guard also drops the
    process (the guard does not end silently with the loop still under FIFO). The clocks and
    the scheduler call are injectable for tests.
    """

    def __init__(
        self,
        outcome: Outcome,
        limit: float = CPU_LIMIT_DEFAULT,
        window_s: float = GUARD_WINDOW_S,
        on_drop: Callable[[str], None] | None = None,
        cpu_s: Callable[[], float] = time.process_time,
        wall_s: Callable[[], float] = time.monotonic,
        leave: Callable[[], int] = leave_fifo,
        host_idle: Callable[[], tuple[float, float] | None] | None = None,
    ) -> None:
        if not limit > 0 or not window_s > 0:
            raise ValueError("CpuGuard: limit and window_s must be > 0")
        self.outcome = outcome
        self.limit, self.window_s = limit, window_s
        self.on_drop = on_drop
        self._cpu_s, self._wall_s, self._leave = cpu_s, wall_s, leave
        #: the host's (idle, total) CPU time counters (host_cpu_times), None where unknown
        self._host = host_idle if host_idle is not None else host_cpu_times
        self._samples: list[tuple[float, float, tuple[float, float] | None]] = [
            (wall_s(), cpu_s(), self._host())
        ]
        #: why the process left SCHED_FIFO (empty while it has not)
        self.dropped = ""
        self._thread: threading.Thread | None = None

    def describe(self) -> str:
        """The process's scheduling now, one line (Outcome.describe, or why it was dropped)."""
        if self.dropped:
            return f"normal scheduler: {self.dropped}"
        return self.outcome.describe()

    def check(self) -> bool:
        """Take a sample; drop to the normal scheduler if the last window's CPU use is over the
        limit or the host had almost no idle time in it. True once dropped."""
        if self.dropped or not self.outcome.applied:
            return bool(self.dropped)
        now, cpu, host = self._wall_s(), self._cpu_s(), self._host()
        self._samples.append((now, cpu, host))
        while len(self._samples) > 2 and now - self._samples[1][0] >= self.window_s:
            self._samples.pop(0)
        t0, c0, h0 = self._samples[0]
        if now - t0 < self.window_s:
            return False
        if host is not None and h0 is not None and host[1] > h0[1]:
            idle = (host[0] - h0[0]) / (host[1] - h0[1])
            if idle < HOST_IDLE_MIN:
                self._drop(
                    f"the host's cores were idle {100 * idle:.1f} % of the last "
                    f"{now - t0:.1f} s (under {100 * HOST_IDLE_MIN:g} %): the loop's processes "
                    "may hold every core, and nothing on the normal scheduler runs"
                )
                return True
        use = (cpu - c0) / (now - t0)
        if use <= self.limit:
            return False
        self._drop(
            f"the process used {100 * use:.0f} % of a core over the last {now - t0:.1f} s "
            f"(limit {100 * self.limit:.0f} %, {CPU_LIMIT_PARAMETER}): the loop does not keep "
            "its rate"
        )
        return True

    def _drop(self, why: str) -> None:
        try:
            self._leave()
        finally:
            self.dropped = (
                f"left SCHED_FIFO priority {self.outcome.priority}: {why}; at FIFO priority it "
                "would take the host's cores from every other process"
            )
            if self.on_drop is not None:
                self.on_drop(self.dropped)

    def start(self) -> CpuGuard:
        """Run check() every GUARD_PERIOD_S in a daemon thread above the loop's priority."""
        if not self.outcome.applied or self._thread is not None:
            return self
        self._thread = threading.Thread(target=self._run, name="realtime-cpu-guard", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            # enter_fifo checked that this priority is allowed
            priority = guard_priority(self.outcome.priority)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            while not self.check():
                time.sleep(GUARD_PERIOD_S)
        except BaseException as exc:  # the guard must not end with the loop still under FIFO
            if not self.dropped:
                self._drop(f"its CPU guard failed ({type(exc).__name__}: {exc})")
            raise
