"""The control loop's nodes under SCHED_FIFO (realtime_priority), started as `ros2 run` starts
them: every thread of a realtime plant's and of a tendon's process gets the priority (its CPU
guard's thread one above), or, where
the kernel refuses it, the node warns, says what to do and runs on at normal priority. A
lockstep plant refuses the parameter in one line (it runs flat out: at FIFO priority it would
take a core from every other process for the whole run). A node group leaves it off and says
so.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bridge_bringup.runner import executable_path

pytestmark = pytest.mark.ros
PRIORITY = 10
#: How long a node may take to say how it is scheduled, s.
START_S = 30.0
NODES = {
    "plant": ("bridge_plant", "plant", ["-p", "clock_mode:=realtime", "-p", "duration_s:=0.0"]),
    "tendon": ("bridge_controller", "tendon", ["-p", "cable:=a_left"]),
}


def start(name: str, extra: list[str]) -> subprocess.Popen[str]:
    package, exe, params = NODES[name]
    node = f"{name}_rt_{os.getpid()}"
    return subprocess.Popen(
        [str(executable_path(package, exe)), "--ros-args", "-r", f"__node:={node}", *params,
         *extra],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip


def read_until(proc: subprocess.Popen[str], needles: tuple[str, ...]) -> str:
    """The node's output up to the first line holding one of needles (fails after START_S).
    Whole lines are read by a thread of their own, which stops at that line, so the caller
    can read the rest afterwards."""
    stdout = proc.stdout
    assert stdout is not None
    lines: list[str] = []
    done = threading.Event()

    def pump() -> None:
        for line in stdout:
            lines.append(line)
            if any(n in line for n in needles):
                break
        done.set()

    threading.Thread(target=pump, daemon=True).start()
    if done.wait(START_S) and lines and any(n in lines[-1] for n in needles):
        return "".join(lines)
    proc.kill()
    pytest.fail("no scheduling line:\n" + "".join(lines))


def policies(pid: int) -> dict[int, tuple[int, int]]:
    """(policy, priority) of every thread of process pid."""
    out = {}
    for tid in (int(t) for t in os.listdir(f"/proc/{pid}/task")):
        with contextlib.suppress(ProcessLookupError):  # the thread ended
            out[tid] = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
    return out


@pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="Linux scheduling policies")
@pytest.mark.parametrize("name", ["plant", "tendon"])
def test_a_loop_node_runs_every_thread_under_fifo(name: str) -> None:
    proc = start(name, ["-p", f"realtime_priority:={PRIORITY}"])
    try:
        out = read_until(proc, ("scheduling: SCHED_FIFO", "realtime_priority: normal scheduler"))
        if "normal scheduler" in out:  # not permitted on this machine: said, and running
            assert f"ulimit -r {PRIORITY}" in out, out
            assert proc.poll() is None, out
            assert all(p[0] == os.SCHED_OTHER for p in policies(proc.pid).values())
            return
        time.sleep(1.0)  # spinning: the executor's and the DDS threads all started
        got = policies(proc.pid)
        assert len(got) > 3, got
        assert all(p[0] == os.SCHED_FIFO for p in got.values()), got
        # the loop's threads at the priority, its CPU guard's one above
        priorities = sorted(p[1] for p in got.values())
        assert priorities == [PRIORITY] * (len(got) - 1) + [PRIORITY + 1], got
        proc.send_signal(signal.SIGTERM)
        rest, _ = proc.communicate(timeout=5.0)
        assert proc.returncode == 0, out + rest
        assert "Traceback" not in out + rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_lockstep_plant_refuses_realtime_priority_in_one_line() -> None:
    package, exe, _ = NODES["plant"]
    out = subprocess.run(
        [str(executable_path(package, exe)), "--ros-args", "-p", "realtime_priority:=20"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 2, out
    assert out.stderr.strip().startswith(
        "plant: error: realtime_priority 20 needs clock_mode realtime"
    ), out.stderr
    assert "Traceback" not in out.stderr


def test_a_node_group_does_not_apply_it_and_says_so(tmp_path: Path) -> None:
    """In a node group the process also serves the observers: the priority is left off, with
    a warning naming the node, and every thread stays on the normal scheduler."""
    spec = tmp_path / "group.json"
    node = f"tendon_group_{os.getpid()}"
    args = ["--ros-args", "-r", f"__node:={node}", "-p", "cable:=a_left"]
    args += ["-p", f"realtime_priority:={PRIORITY}"]
    entry = {"name": node, "node_class": "bridge_controller.tendon_node:TendonNode", "args": args}
    spec.write_text(json.dumps([entry]))
    proc = subprocess.Popen(
        [sys.executable, "-m", "bridge_bringup.node_group", str(spec)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        out = read_until(proc, ("node_group: executor:",))
        assert (
            f"node_group: warning: node {node}: realtime_priority {PRIORITY} is not applied in a "
            "node group"
        ) in out, out
        assert all(p[0] == os.SCHED_OTHER for p in policies(proc.pid).values())
        proc.send_signal(signal.SIGTERM)
        rest, _ = proc.communicate(timeout=5.0)
        assert proc.returncode == 0, out + rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
