"""bridge_graph.realtime: every thread of a process under SCHED_FIFO, refusals said, not raised.

The policy is changed only in child processes, so that this test process keeps the normal
scheduler.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from bridge_graph import realtime

#: A child that starts two threads, enters SCHED_FIFO, starts a third and forks; it prints each
#: thread's (policy, priority), then the forked child's.
CHILD = """
import json, os, sys, threading
from bridge_graph import realtime

hold = threading.Event()
tids = []
def park():
    tids.append(threading.get_native_id())
    hold.wait()
before = [threading.Thread(target=park) for _ in range(2)]
for t in before:
    t.start()
while len(tids) < 2:
    pass
outcome = realtime.enter_fifo(int(sys.argv[1]))
late = threading.Thread(target=park)
late.start()
while len(tids) < 3:
    pass
def policy(tid):
    return [os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority]
threads = {str(t): policy(t) for t in [threading.get_native_id(), *tids]}
r, w = os.pipe()
pid = os.fork()
if pid == 0:
    os.write(w, json.dumps(policy(0)).encode())
    os._exit(0)
os.waitpid(pid, 0)
forked = json.loads(os.read(r, 100))
hold.set()
print(json.dumps({"refused": outcome.refused, "threads": threads, "late": str(tids[2]),
                  "forked": forked, "count": outcome.threads}))
"""


def run_child(priority: int) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(priority)],
        capture_output=True, text=True, timeout=60, check=True,
    )  # fmt: skip
    return json.loads(out.stdout)


@pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="Linux scheduling policies")
def test_every_thread_enters_fifo_and_later_threads_and_children_inherit_it() -> None:
    got = run_child(10)
    if got["refused"]:
        # not root and no rtprio limit here: nothing changed, and the outcome says what to do
        assert "ulimit -r 11" in got["refused"]
        assert all(p == [os.SCHED_OTHER, 0] for p in got["threads"].values()), got
        return
    assert got["count"] == 3, got  # main + the two started before; the third came after
    assert len(got["threads"]) == 4
    assert all(p == [os.SCHED_FIFO, 10] for p in got["threads"].values()), got
    assert got["threads"][got["late"]] == [os.SCHED_FIFO, 10]  # inherited
    assert got["forked"] == [os.SCHED_FIFO, 10]


@pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="Linux scheduling policies")
def test_priority_zero_changes_nothing() -> None:
    got = run_child(0)
    assert got["refused"] == "" and got["count"] == 0
    assert all(p == [os.SCHED_OTHER, 0] for p in got["threads"].values()), got


def test_a_refusal_is_returned_with_what_to_do_and_nothing_changed() -> None:
    calls: list[int] = []

    def deny(tid: int, policy: int, param: os.sched_param) -> None:
        calls.append(tid)
        raise PermissionError(1, "Operation not permitted")

    outcome = realtime.enter_fifo(40, setscheduler=deny)
    assert len(calls) == 1  # the calling thread first: nothing else was tried
    assert not outcome.applied and outcome.threads == 0
    # the guard's priority, one above the loop's, is tried first: it is what the limit must allow
    assert "EPERM" in outcome.refused and "ulimit -r 41" in outcome.refused
    assert outcome.describe().startswith("normal scheduler: the kernel refused")


def test_a_thread_that_ends_meanwhile_is_skipped(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(realtime, "_threads", lambda: [1, 2, 3])
    seen: list[int] = []

    def flaky(tid: int, policy: int, param: os.sched_param) -> None:
        seen.append(tid)
        if len(seen) == 2:
            raise ProcessLookupError(3, "No such process")

    outcome = realtime.enter_fifo(5, setscheduler=flaky)
    assert seen[1:] == [1, 2, 3]  # after the guard's priority, tried on this thread
    assert outcome.applied and outcome.threads == 2


@pytest.mark.parametrize("bad", [-1, 99, 1.5, True, "50"])
def test_a_priority_outside_0_to_98_is_refused_naming_the_range(bad: object) -> None:
    """99 too: the guard runs one above the loop, and Linux's highest is 99."""
    with pytest.raises(ValueError, match="realtime_priority .*: give an integer from 0 to 98"):
        realtime.enter_fifo(bad)  # type: ignore[arg-type]


def test_the_parameter_is_checked_by_the_schema_range() -> None:
    from bridge_graph.schema import SchemaError

    realtime.PRIORITY_PARAM.check(98)
    with pytest.raises(SchemaError, match="realtime_priority"):
        realtime.PRIORITY_PARAM.check(99)


class FakeClocks:
    """Wall, process CPU and host clocks a test advances: `run(dt, use, idle)` passes dt s of
    wall time with the process at `use` cores and the host's two cores idle `idle` of it."""

    def __init__(self) -> None:
        self.wall = self.cpu = self.idle = 0.0

    def run(self, dt: float, use: float, idle: float = 0.3) -> None:
        self.wall += dt
        self.cpu += dt * use
        self.idle += 2 * dt * idle

    def host(self) -> tuple[float, float]:
        return self.idle, 2 * self.wall


def guard_with(clocks: FakeClocks, limit: float = 0.8) -> tuple[realtime.CpuGuard, list[str]]:
    dropped: list[str] = []
    guard = realtime.CpuGuard(
        realtime.Outcome(50, 12), limit, window_s=2.0, on_drop=dropped.append,
        cpu_s=lambda: clocks.cpu, wall_s=lambda: clocks.wall, leave=lambda: 12,
        host_idle=clocks.host,
    )  # fmt: skip
    return guard, dropped


def test_the_guard_keeps_fifo_for_a_loop_within_its_cpu_limit() -> None:
    clocks = FakeClocks()
    guard, dropped = guard_with(clocks)
    for _ in range(100):  # 25 s at 0.75 of a core, under 0.8
        clocks.run(0.25, 0.75)
        assert not guard.check()
    assert not dropped and guard.describe() == "SCHED_FIFO priority 50 (12 threads)"


def test_the_guard_drops_fifo_once_the_window_is_over_the_limit_and_says_why() -> None:
    clocks = FakeClocks()
    guard, dropped = guard_with(clocks)
    for _ in range(8):  # 2 s at 0.5
        clocks.run(0.25, 0.5)
        assert not guard.check()
    checks = 0
    while not guard.check():  # then flat out: the window's mean passes 0.8 within 2 s
        clocks.run(0.25, 1.0)
        checks += 1
        assert checks <= 8
    assert 0.25 * checks > 1.0  # not at the first busy sample: it is the window's mean
    assert len(dropped) == 1 and guard.check()  # for good, said once
    assert "left SCHED_FIFO priority 50" in dropped[0] and "realtime_cpu_limit" in dropped[0]
    assert guard.describe() == "normal scheduler: " + dropped[0]


def test_the_guard_drops_fifo_when_the_host_has_no_idle_time() -> None:
    """The process under its CPU limit, but the loop's processes together hold every core."""
    clocks = FakeClocks()
    guard, dropped = guard_with(clocks)
    for _ in range(8):  # 2 s with idle cores
        clocks.run(0.25, 0.5)
        assert not guard.check()
    checks = 0
    while not guard.check():  # then no idle time at all: the window's mean goes under 1 %
        clocks.run(0.25, 0.5, idle=0.0)
        checks += 1
        assert checks <= 8
    assert "the host's cores were idle" in dropped[0], dropped


def test_an_error_inside_the_guard_still_leaves_fifo() -> None:
    left: list[int] = []

    def leave() -> int:
        left.append(1)
        raise OSError(22, "Invalid argument")

    clocks = FakeClocks()
    guard = realtime.CpuGuard(
        realtime.Outcome(50, 3), 0.5, cpu_s=lambda: clocks.cpu, wall_s=lambda: clocks.wall,
        leave=leave, host_idle=clocks.host,
    )  # fmt: skip
    clocks.run(3.0, 1.0)
    with pytest.raises(OSError):
        guard.check()
    assert left and guard.dropped.startswith("left SCHED_FIFO priority 50")


def test_the_guard_does_nothing_without_fifo() -> None:
    for outcome in (realtime.Outcome(0, 0), realtime.Outcome(50, 0, "refused")):
        clocks = FakeClocks()
        guard = realtime.CpuGuard(
            outcome, 0.1, cpu_s=lambda c=clocks: c.cpu, wall_s=lambda c=clocks: c.wall
        )
        clocks.run(5.0, 1.0)
        assert not guard.check()
        assert guard.start()._thread is None


#: A child pinned to one core under SCHED_FIFO 1 with its guard (CPU limit argv[1] cores) that
#: runs flat out for at most 10 s; it prints when the guard dropped it and every thread's policy
#: then. Pinned, the guard shares the busy core: it must preempt the loop to run.
BUSY = """
import json, os, sys, threading, time
from bridge_graph import realtime

os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core: the guard must preempt
outcome = realtime.enter_fifo(1)
if outcome.refused:
    print(json.dumps({"refused": outcome.refused}))
    sys.exit(0)
dropped = threading.Event()
guard = realtime.CpuGuard(outcome, float(sys.argv[1]), on_drop=lambda why: dropped.set())
guard.start()
t0 = time.monotonic()
while not dropped.is_set() and time.monotonic() - t0 < 10.0:
    pass
after = time.monotonic() - t0
time.sleep(0.2)  # the guard thread puts every thread back, then ends
tids = [int(t) for t in os.listdir("/proc/self/task")]
print(json.dumps({"after_s": after, "why": guard.dropped, "refused": "",
                  "policies": sorted({os.sched_getscheduler(t) for t in tids})}))
"""


@pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="Linux scheduling policies")
def test_a_process_running_flat_out_under_fifo_is_put_back_on_the_normal_scheduler() -> None:
    out = subprocess.run(
        [sys.executable, "-c", BUSY, "0.3"],
        capture_output=True, text=True, timeout=60, check=True,
    )  # fmt: skip
    got = json.loads(out.stdout)
    if got["refused"]:
        pytest.skip(f"SCHED_FIFO not permitted here: {got['refused']}")
    assert got["why"].startswith("left SCHED_FIFO priority 1"), got
    assert "% of a core over the last" in got["why"], got
    # the window (2 s) and a check period, with margin for a loaded machine
    assert realtime.GUARD_WINDOW_S <= got["after_s"] < realtime.GUARD_WINDOW_S + 2.0, got
    assert got["policies"] == [os.SCHED_OTHER], got


#: A child that imports what a node process imports, freezes its heap, and reports what the
#: collector still walks: whether an object of the start-up is among them, and a new one.
FREEZE_CHILD = """
import gc, json
import rclpy, numpy, scipy.signal
from bridge_graph import realtime
class Marker: pass
before = Marker()
tracked = len(gc.get_objects())
frozen = realtime.freeze_heap()
after = Marker()
walked = gc.get_objects()
print(json.dumps({
    "tracked": tracked, "frozen": frozen, "walked": len(walked),
    "before_walked": any(o is before for o in walked),
    "after_walked": any(o is after for o in walked),
}))
"""


def test_freezing_the_heap_takes_the_start_up_out_of_every_later_collection() -> None:
    out = subprocess.run(
        [sys.executable, "-c", FREEZE_CHILD], capture_output=True, text=True, check=True
    )
    got = json.loads(out.stdout)
    # the start-up's objects (tens of thousands) are frozen; the collector walks the new ones
    assert got["frozen"] >= 0.5 * got["tracked"] > 10_000
    assert got["walked"] < 0.05 * got["frozen"]
    assert not got["before_walked"] and got["after_walked"]
