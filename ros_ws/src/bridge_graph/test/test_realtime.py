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
        assert "ulimit -r 10" in got["refused"]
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
    assert "EPERM" in outcome.refused and "ulimit -r 40" in outcome.refused
    assert outcome.describe().startswith("normal scheduler: the kernel refused")


def test_a_thread_that_ends_meanwhile_is_skipped(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(realtime, "_threads", lambda: [1, 2, 3])
    seen: list[int] = []

    def flaky(tid: int, policy: int, param: os.sched_param) -> None:
        seen.append(tid)
        if len(seen) == 2:
            raise ProcessLookupError(3, "No such process")

    outcome = realtime.enter_fifo(5, setscheduler=flaky)
    assert seen == [1, 2, 3]
    assert outcome.applied and outcome.threads == 2


@pytest.mark.parametrize("bad", [-1, 100, 1.5, True, "50"])
def test_a_priority_outside_1_to_99_is_refused_naming_the_range(bad: object) -> None:
    with pytest.raises(ValueError, match="realtime_priority .*: give an integer from 0 to 99"):
        realtime.enter_fifo(bad)  # type: ignore[arg-type]


def test_the_parameter_is_checked_by_the_schema_range() -> None:
    from bridge_graph.schema import SchemaError

    realtime.PRIORITY_PARAM.check(99)
    with pytest.raises(SchemaError, match="realtime_priority"):
        realtime.PRIORITY_PARAM.check(100)
