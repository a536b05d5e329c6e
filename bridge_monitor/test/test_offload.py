"""Where the monitor's identification updates run (bridge_monitor.offload) and when their results
are taken (MonitorConfig.identify_lag_s): the same statuses wherever they run, results taken
exactly identify_lag_s of sample time after the window they describe."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from monitor_synthetic import modal_system, simulate

from bridge_graph.contract import CABLES
from bridge_monitor import offload
from bridge_monitor.identification import SSIConfig, identify
from bridge_monitor.monitor_core import MonitorConfig, MonitorCore
from bridge_monitor.offload import Offload

F_B, F_T = 3.3653 / (2 * np.pi), 5.6863 / (2 * np.pi)
FS = 20.0


@pytest.fixture(scope="module")
def record():
    a, b, c = modal_system([F_B, F_T], [0.02, 0.01], np.eye(2))
    wy = 0.01 * simulate(a, b, c, FS, 260.0, seed=5)
    t = (np.arange(wy.shape[0]) + 1) / FS
    return t, wy[:, 0] + 0.5 * wy[:, 1], wy[:, 0] - 0.5 * wy[:, 1]


def run(
    record, offload: Offload, lag_s: float, ahead: int = 0
) -> tuple[list[dict], list[tuple[float, float]]]:
    """Feed the record; the status after every deck sample where the identification changed,
    and (stamp, first torsion frequency seen) where core.result first became set. `ahead`:
    the deck samples are given to core.lookahead that many samples early, in blocks of 50."""
    t, zl, zr = record
    z = np.column_stack([zl, zr])
    cfg = MonitorConfig(
        expected_hz={"bending": F_B, "torsion": F_T},
        deck_rate_hz=FS,
        window_s=120.0,
        identify_period_s=20.0,
        identify_lag_s=lag_s,
    )
    core = MonitorCore(cfg, offload)
    statuses, first = [], []
    last = None
    looked = 0
    for k in range(t.size):
        if ahead and k + ahead >= looked and looked < t.size:
            core.lookahead(t[looked : looked + 50], z[looked : looked + 50])
            looked += 50
        core.add_wind(t[k], 30.0)
        for cab in CABLES:
            core.add_anchorage(cab, t[k], 2.77e6, False)
        core.add_deck(t[k], zl[k], zr[k])
        if core.result is not last:
            last = core.result
            if not first and last is not None:
                first.append((t[k], last.modes["torsion"].frequency_hz))
            statuses.append(core.status())
    offload.close()
    return statuses, first


def test_results_are_taken_the_lag_after_their_window(record) -> None:
    """Identification is due every 20 s of sample time: its first result shows on the deck
    sample of its window's end at once, on the sample 0.5 s later with a 0.5 s lag (10 samples
    at 20 Hz), and the same identification is reported in both."""
    _, at_once = run(record, Offload("inline"), 0.0)
    _, lagged = run(record, Offload("inline"), 0.5)
    assert lagged[0][0] - at_once[0][0] == pytest.approx(0.5, abs=1e-9)
    assert lagged[0][1] == at_once[0][1]


@pytest.mark.parametrize("kind", ["thread", "process"])
def test_wherever_the_updates_run_the_statuses_are_the_same(record, kind: str) -> None:
    inline, _ = run(record, Offload("inline"), 0.5)
    elsewhere, _ = run(record, Offload(kind), 0.5)
    assert len(inline) >= 5  # updates from 120 to 260 s
    assert repr(inline) == repr(elsewhere)


def test_updates_started_by_the_lookahead_change_nothing_reported(record) -> None:
    inline, _ = run(record, Offload("inline"), 0.5)
    off = Offload("thread", workers=2)
    ahead, _ = run(record, off, 0.5, ahead=100)
    assert repr(inline) == repr(ahead)
    # every update the core submitted was one the lookahead had started
    assert off.submitted >= 5 and off.prefetch_hits == off.submitted
    assert off.prefetch_dropped == 0


def test_the_process_worker_is_another_process_and_a_dead_one_is_replaced_inline(record) -> None:
    t, zl, zr = record
    y = np.column_stack([0.5 * (zl + zr), zl - zr])[::2]
    cfg = SSIConfig(expected_hz={"bending": F_B, "torsion": F_T})
    off = Offload("process")
    try:
        off.start()  # the worker up before the first update
        assert len(off.worker_pids()) == 1 and off.submitted == 0
        here = identify(y, FS / 2, cfg)
        there = off.submit(identify, y, FS / 2, cfg).result()
        (pid,) = off.worker_pids()
        assert pid != os.getpid()
        assert repr(there) == repr(here)
        os.kill(pid, signal.SIGKILL)
        time.sleep(0.5)
        again = off.submit(identify, y, FS / 2, cfg).result()  # computed inline instead
        assert repr(again) == repr(here)
        assert off.broken is not None and "inline" in off.broken
    finally:
        off.close()


def test_an_unknown_worker_kind_is_refused() -> None:
    with pytest.raises(ValueError, match="identify_worker must be one of inline, thread, process"):
        Offload("gpu")


def test_close_ends_the_pool_thread_and_kills_a_worker_that_does_not_finish() -> None:
    """close() returns with the pool's thread ended (an exit handler that wakes it at exit
    finds its pipe closed and writes nothing) and a worker stuck in an update killed."""
    off = Offload("process")
    off.start()
    pending = off.submit(time.sleep, 60.0)
    time.sleep(1.0)  # the sleep under way in the worker
    (pid,) = off.worker_pids()
    manager = off._pool._executor_manager_thread  # type: ignore[union-attr]
    t0 = time.monotonic()
    off.close(timeout_s=0.5)
    assert time.monotonic() - t0 < 5.0
    assert not manager.is_alive()
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    del pending


def test_a_submit_takes_the_prefetch_of_the_same_call_and_only_of_the_same() -> None:
    rng = np.random.default_rng(3)
    y = rng.standard_normal((1500, 2))
    cfg = SSIConfig(expected_hz={"bending": F_B, "torsion": F_T})
    off = Offload("thread", workers=2)
    try:
        off.prefetch(identify, y, FS, cfg)
        off.prefetch(identify, 2.0 * y, FS, cfg)
        other = y.copy()
        other[-1, -1] = np.nextafter(other[-1, -1], np.inf)  # one bit away
        miss = off.submit(identify, other, FS, cfg).result()
        assert off.prefetch_hits == 0
        got = off.submit(identify, 2.0 * y, FS, cfg).result()
        # the later one taken: the earlier one will not be asked for, and is dropped
        assert (off.prefetch_hits, off.prefetch_dropped) == (1, 1)
        assert repr(got) == repr(identify(2.0 * y, FS, cfg))
        assert repr(miss) == repr(identify(other, FS, cfg))
        off.submit(identify, y, FS, cfg).result()  # dropped: computed again
        assert off.prefetch_hits == 1
    finally:
        off.close()


def test_inline_prefetch_does_nothing_and_at_most_max_prefetched_wait() -> None:
    inline = Offload("inline")
    inline.prefetch(time.sleep, 60.0)  # would hold the test for a minute if it ran
    assert inline.prefetch_hits == inline.prefetch_dropped == 0
    off = Offload("thread")
    try:
        for k in range(offload.MAX_PREFETCHED + 3):
            off.prefetch(abs, -k)
        assert off.prefetch_dropped == 3
        assert off.submit(abs, -2).result() == 2 and off.prefetch_hits == 0  # dropped
        assert off.submit(abs, -3).result() == 3 and off.prefetch_hits == 1
    finally:
        off.close()


@pytest.mark.parametrize(
    ("a", "b", "same"),
    [
        ((np.zeros(3), 1.0), (np.zeros(3), 1.0), True),
        ((np.array([np.nan]),), (np.array([np.nan]),), True),  # NaN is itself
        ((np.array([0.0]),), (np.array([-0.0]),), False),  # == would call them equal
        ((np.zeros(3),), (np.zeros((3, 1)),), False),
        ((np.eye(3),), (np.asfortranarray(np.eye(3)),), False),  # the same bytes, another layout
        ((np.zeros(3),), (np.zeros(3, dtype=np.float32),), False),
        ((np.zeros(3),), ([0.0, 0.0, 0.0],), False),
        ((1.0, 2.0), (1.0,), False),
        (("x", {"k": 1}), ("x", {"k": 1}), True),
    ],
)
def test_same_arguments_is_bit_for_bit(a: tuple, b: tuple, same: bool) -> None:
    assert offload.same_arguments(a, b) is same


def test_a_process_worker_starts_in_the_background() -> None:
    off = Offload("process", workers=2)
    try:
        t0 = time.monotonic()
        off.start(background=True)
        assert time.monotonic() - t0 < 0.5  # a fresh interpreter takes a second or more
        pid = off.submit(os.getpid).result()  # a submit meanwhile waits for the start
        assert pid != os.getpid() and pid in off.worker_pids()
    finally:
        off.close()


def test_a_worker_computes_with_each_blas_library_s_threads_of_the_caller() -> None:
    """numpy's and scipy's OpenBLAS each keep the thread count of when they were loaded; the
    worker takes each one's (1 and 2 threads round differently). Here: the first library
    with 1 thread and the others with 2, whatever the environment says."""
    from threadpoolctl import ThreadpoolController, threadpool_info

    controller = ThreadpoolController()
    paths = sorted(offload.blas_threads())
    wanted = {path: 1 if k == 0 else 2 for k, path in enumerate(paths)}
    limits = [controller.select(filepath=p).limit(limits=n) for p, n in wanted.items()]
    off = Offload("process")
    try:
        assert offload.blas_threads() == wanted
        info = off.submit(threadpool_info).result()
        there = {i["filepath"]: i["num_threads"] for i in info if i["user_api"] == "blas"}
        assert there == wanted
    finally:
        off.close()
        for limit in limits:
            limit.restore_original_limits()


def _running(pid: int) -> bool:
    """Whether process `pid` exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:  # gone: before the open (FileNotFoundError) or during the read (ESRCH)
        return False


def test_the_workers_end_when_their_caller_is_killed() -> None:
    """A caller killed without closing its Offload (SIGKILL) takes its workers with it: they are
    the fork server's children, not the caller's, and would otherwise wait for ever."""
    import subprocess
    import sys

    script = (
        "from bridge_monitor.offload import Offload\n"
        "import time\n"
        "if __name__ == '__main__':\n"
        "    off = Offload('process', workers=2)\n"
        "    off.start()\n"
        "    off.submit(abs, -1).result()\n"
        "    off.submit(abs, -1).result()\n"
        "    print(*off.worker_pids(), flush=True)\n"
        "    time.sleep(60)\n"
    )
    # stderr: the killed caller's resource tracker warns of the semaphores it leaves
    caller = subprocess.Popen(
        [sys.executable, "-c", script],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert caller.stdout is not None
        workers = [int(p) for p in caller.stdout.readline().split()]
        assert workers and all(_running(p) for p in workers)
        caller.kill()
        caller.wait()
        deadline = time.monotonic() + 10.0
        while any(_running(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_running(p) for p in workers), workers
    finally:
        if caller.poll() is None:
            caller.kill()
