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
- Memory is not locked (mlockall): with Python's allocator the loop's page faults were not what
  delayed it here.

Plain module (no rclpy): the nodes, the node group and the tests share it.
"""

from __future__ import annotations

import os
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
#: The parameter as the loop's node schemas declare it.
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
