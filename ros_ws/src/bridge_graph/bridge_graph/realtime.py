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
- Needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO (``ulimit -r``) at least the priority. Refused,
  the process stays on the normal scheduler and the outcome says why and what to do: a node logs
  it as a warning and runs on.
- **Its safe state is the normal scheduler.** A loop that cannot keep its rate runs flat out,
  and under SCHED_FIFO (with the kernel's real-time throttling off, as on this project's test
  machine) it takes its cores from every other process: at 500 Hz here the plant and a tendon
  held both cores and the recorder wrote nothing more. `CpuGuard` watches the process's CPU
  time from a thread one priority above the loop's; once the process has used more than
  ``realtime_cpu_limit`` of one core over `GUARD_WINDOW_S` it puts every thread back on the
  normal scheduler for good, and says why (the node logs an ERROR; the plant's /diagnostics
  value ``scheduling`` keeps the reason).
- Memory is not locked (mlockall): with Python's allocator the loop's page faults were not what
  delayed it here.

Plain module (no rclpy): the nodes, the node group and the tests share it.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from bridge_graph.schema import Param

#: The SCHED_FIFO priorities Linux accepts (1 lowest, 99 highest); 0 asks for none.
PRIORITY_RANGE = (0, 99)
#: The parameter of the loop's nodes (plant, tendon) that asks for it.
PARAMETER = "realtime_priority"
PARAMETER_DESCRIPTION = (
    "SCHED_FIFO priority (1-99) for every thread of the node's own process, so that the "
    "control loop preempts the monitor and the recorder; 0 = the normal scheduler. Needs root, "
    "CAP_SYS_NICE or ulimit -r; refused, the node warns and runs at normal priority. Not "
    "applied in a node group, whose process also serves the observers"
)
#: The guard's limit parameter and its default, fraction of one core.
CPU_LIMIT_PARAMETER = "realtime_cpu_limit"
CPU_LIMIT_DEFAULT = 0.8
#: The guard's window and check period, s of wall time.
GUARD_WINDOW_S = 2.0
GUARD_PERIOD_S = 0.25
#: The parameters as the loop's node schemas declare them.
CPU_LIMIT_PARAM = Param(
    CPU_LIMIT_PARAMETER,
    CPU_LIMIT_DEFAULT,
    "under realtime_priority: the CPU use (fraction of one core, over the last "
    f"{GUARD_WINDOW_S:g} s) above which the process goes back to the normal scheduler for "
    "good, so that a loop that cannot keep its rate does not take the host's cores (a loop "
    "node used 0.13-0.40 of a core at 200 Hz here)",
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


def check_priority(priority: int) -> None:
    """ValueError naming the range for a priority Linux does not accept."""
    lo, hi = PRIORITY_RANGE
    if isinstance(priority, bool) or not isinstance(priority, int) or not lo <= priority <= hi:
        raise ValueError(f"{PARAMETER} {priority!r}: give an integer from {lo} to {hi}")


def _threads() -> list[int]:
    """The thread ids of this process (/proc/self/task), the calling thread's first."""
    try:
        tids = sorted(int(t) for t in os.listdir("/proc/self/task"))
    except OSError:
        tids = []
    me = _own_tid()
    return [me] + [t for t in tids if t != me]


def _own_tid() -> int:
    return int(getattr(os, "gettid", os.getpid)())


def enter_fifo(
    priority: int,
    setscheduler: Callable[[int, int, os.sched_param], None] | None = None,
) -> Outcome:
    """Put every thread of this process under SCHED_FIFO at `priority` (1-99); 0 does nothing.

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
    policy = fifo
    param = os.sched_param(priority)
    done = 0
    for i, tid in enumerate(_threads()):
        try:
            setter(tid, policy, param)
        except PermissionError:
            if i == 0:  # the first is this thread: nothing was changed
                return Outcome(
                    priority,
                    0,
                    f"the kernel refused SCHED_FIFO priority {priority} (EPERM): run as root, "
                    f"grant CAP_SYS_NICE, or raise the real-time limit (ulimit -r {priority}, "
                    f"rtprio in /etc/security/limits.conf)",
                )
            raise  # allowed for one thread, refused for another of the same process: a bug
        except ProcessLookupError:
            continue  # the thread ended
        done += 1
    return Outcome(priority, done)


def leave_fifo(setscheduler: Callable[[int, int, os.sched_param], None] | None = None) -> int:
    """Put every thread of this process back on the normal scheduler (always permitted); the
    number of threads changed."""
    setter = setscheduler if setscheduler is not None else os.sched_setscheduler
    done = 0
    for tid in _threads():
        try:
            setter(tid, os.SCHED_OTHER, os.sched_param(0))
        except ProcessLookupError:
            continue
        done += 1
    return done


class CpuGuard:
    """Drops a SCHED_FIFO process back to the normal scheduler once it uses more than
    `limit` of one core over `window_s` of wall time (module docstring: the safe state).

    `check()` does one step; `start()` runs it every GUARD_PERIOD_S in a daemon thread one
    priority above the loop's, so that a loop thread running flat out cannot keep it from
    running. The clocks and the scheduler call are injectable for tests.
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
    ) -> None:
        if not limit > 0 or not window_s > 0:
            raise ValueError("CpuGuard: limit and window_s must be > 0")
        self.outcome = outcome
        self.limit, self.window_s = limit, window_s
        self.on_drop = on_drop
        self._cpu_s, self._wall_s, self._leave = cpu_s, wall_s, leave
        self._samples: list[tuple[float, float]] = [(wall_s(), cpu_s())]
        #: why the process left SCHED_FIFO (empty while it has not)
        self.dropped = ""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def describe(self) -> str:
        """The process's scheduling now, one line (Outcome.describe, or why it was dropped)."""
        if self.dropped:
            return f"normal scheduler: {self.dropped}"
        return self.outcome.describe()

    def check(self) -> bool:
        """Take a sample; drop to the normal scheduler if the last window's use is over the
        limit. True once dropped."""
        if self.dropped or not self.outcome.applied:
            return bool(self.dropped)
        now, cpu = self._wall_s(), self._cpu_s()
        self._samples.append((now, cpu))
        while len(self._samples) > 2 and now - self._samples[1][0] >= self.window_s:
            self._samples.pop(0)
        t0, c0 = self._samples[0]
        if now - t0 < self.window_s:
            return False
        use = (cpu - c0) / (now - t0)
        if use <= self.limit:
            return False
        self._leave()
        self.dropped = (
            f"left SCHED_FIFO priority {self.outcome.priority}: the process used "
            f"{100 * use:.0f} % of a core over the last {now - t0:.1f} s (limit "
            f"{100 * self.limit:.0f} %, {CPU_LIMIT_PARAMETER}): the loop does not keep its "
            "rate, and at FIFO priority it would take the host's cores from every other process"
        )
        if self.on_drop is not None:
            self.on_drop(self.dropped)
        return True

    def start(self) -> CpuGuard:
        """Run check() every GUARD_PERIOD_S in a daemon thread above the loop's priority."""
        if not self.outcome.applied or self._thread is not None:
            return self
        self._thread = threading.Thread(target=self._run, name="realtime-cpu-guard", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        priority = min(PRIORITY_RANGE[1], self.outcome.priority + 1)
        # refused: at the loop's own priority (inherited), it still runs when a core is free
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        while not self._stop.wait(GUARD_PERIOD_S):
            if self.check():
                return

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
