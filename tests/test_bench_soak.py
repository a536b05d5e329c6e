"""The soak benchmark's helpers (tests/benchmarks/bench_soak.py) and the /proc sampling it
shares with other benchmarks (tests/support/procs.py): the process table, the scenarios it
writes and its verdicts. Fast; no graph is started."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "benchmarks"))
import bench_soak  # noqa: E402

from bridge_bringup.scenario import scenario_from_mapping  # noqa: E402
from support import procs  # noqa: E402


def test_rss_and_fds_of_this_process_count_an_opened_file() -> None:
    rss, fds = procs.rss_and_fds(os.getpid()) or (0, 0)
    assert rss > 1000  # KiB: a Python process is several MiB
    with tempfile.TemporaryFile():
        _, more = procs.rss_and_fds(os.getpid()) or (0, 0)
    assert more == fds + 1


def test_a_gone_process_has_no_sample() -> None:
    child = subprocess.Popen(["true"])
    child.wait()
    assert procs.rss_and_fds(child.pid) is None
    assert procs.cmdline(child.pid) == []


def test_cpu_seconds_grow_with_work_and_a_gone_process_has_none() -> None:
    before = procs.cpu_seconds(os.getpid())
    assert before is not None
    deadline = time.process_time() + 0.2
    while time.process_time() < deadline:
        pass
    after = procs.cpu_seconds(os.getpid())
    assert after is not None and after - before >= 0.1
    child = subprocess.Popen(["true"])
    child.wait()
    assert procs.cpu_seconds(child.pid) is None


def test_descendants_include_grandchildren() -> None:
    child = subprocess.Popen(
        ["sh", "-c", "sleep 30 & echo $!; wait"], stdout=subprocess.PIPE, text=True
    )
    assert child.stdout is not None
    grandchild = int(child.stdout.readline())
    try:
        found = procs.descendants(os.getpid())
        assert child.pid in found and grandchild in found
        assert procs.parent_of(grandchild) == child.pid
        # the shell prints the pid as it forks: the child may not have exec'd sleep yet
        deadline = time.monotonic() + 5.0
        while procs.cmdline(grandchild) != ["sleep", "30"] and time.monotonic() < deadline:
            time.sleep(0.01)
        assert procs.cmdline(grandchild) == ["sleep", "30"]
    finally:
        os.kill(grandchild, 9)
        child.wait()
        child.stdout.close()


@pytest.mark.parametrize(
    ("argv", "label"),
    [
        (["/x/lib/bridge_plant/plant", "--ros-args", "-r", "__node:=plant"], "plant"),
        (
            ["/x/lib/bridge_monitor/record", "-o", "b", "--ros-args", "-r", "__node:=recorder"],
            "recorder",
        ),
        (
            ["python", "-m", "bridge_bringup.node_group", "g.json"],
            "node_group (all nodes + recorder)",
        ),
        (["python3", "/x/lib/bridge_bringup/run", "s.yaml"], "bridge-run (runner)"),
        (["python3", "/x/lib/bridge_monitor/record", "-o", "b", "--progress"], "recorder"),
        (["/usr/bin/sleep", "1"], "sleep"),
    ],
)
def test_process_label(argv: list[str], label: str) -> None:
    assert procs.process_label(argv) == label


def test_process_table_ends_before_the_run_ends() -> None:
    s = bench_soak.Sample
    samples = [
        s(0.0, 100.0, {1: (1000, 10), 2: (2000, 20)}),
        s(2.0, 110.0, {1: (1010, 10), 2: (2500, 21)}),
        s(4.0, 120.0, {1: (1020, 10), 2: (2100, 20)}),
        s(6.0, 130.0, {1: (1030, 11), 2: (2200, 22)}),
        s(8.0, 140.0, {1: (1040, 10), 2: (2040, 20)}),
        s(10.0, 150.0, {1: (9999, 99)}),  # process 2 ended: the run is ending
    ]
    table = bench_soak.process_table(samples, [1, 2], {1: "a", 2: "b"}, duration_s=200.0)
    rows = {r["pid"]: r for r in table}
    b = rows[2]
    assert (b["process"], b["start_sim_s"], b["end_sim_s"]) == ("b", 100.0, 140.0)
    assert (b["rss_start_kib"], b["rss_end_kib"], b["rss_max_kib"]) == (2000, 2040, 2500)
    assert b["rss_growth_pct"] == pytest.approx(2.0)
    assert (b["fds_start"], b["fds_end"], b["fds_max"], b["fds_growth_pct"]) == (20, 20, 22, 0.0)
    assert b["rss_quarters_kib"] == [2000, 2500, 2100, 2200, 2040]
    assert rows[1]["rss_growth_pct"] == pytest.approx(4.0)
    # the plant reported the end at 140 s: every process is tearing down from there
    table = bench_soak.process_table(samples, [1, 2], {1: "a", 2: "b"}, duration_s=140.0)
    assert [r["end_sim_s"] for r in table] == [130.0, 130.0]


def test_warmup_is_ten_percent_or_the_monitor_window() -> None:
    assert bench_soak.warmup_s(3600.0) == 360.0
    assert bench_soak.warmup_s(600.0) == 180.0
    assert bench_soak.warmup_s(120.0) == 60.0


def test_run_log_finds_the_run_folder_and_the_connection() -> None:
    log = bench_soak.RunLog()
    log.feed("[bridge-run] run soak: 7 nodes (single_process); output in /tmp/r/soak-1", 1.0)
    log.feed("[bridge-run] graph connected", 3.5)
    assert log.run_dir == Path("/tmp/r/soak-1")
    assert log.connected_s == 3.5


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_soak_scenario_is_the_storm_at_constant_wind(mode: str) -> None:
    data = bench_soak.soak_scenario("soak", mode, 90.0, "single_process", "events")
    sc = scenario_from_mapping(data)
    assert (sc.grouping, sc.executor, sc.duration_s, sc.record) == (
        "single_process",
        "events",
        90.0,
        True,
    )
    plant = next(n for n in sc.nodes if n.name == "plant").parameters
    assert plant["clock_mode"] == mode and plant["wind_mps"] == bench_soak.WIND_MPS
    assert "wind_schedule" not in plant
    assert {n.name for n in sc.nodes} >= {"monitor", "supervisor", "tendon_b_right"}


def test_verdicts() -> None:
    row = {"rss_growth_pct": 4.0, "fds_growth_pct": 0.0}
    topic = {"topic": "/clock", "published": 10, "recorded": 10}
    run = {
        "processes": [row],
        "topics": [topic, {"topic": "/diagnostics", "published": None, "recorded": 3}],
        "recorder_lost_messages": {},
        "lost_counters": {"plant commands_lost_a_left": 0},
    }
    v = bench_soak.verdicts(run)
    assert v["growth_met"] and v["nothing_lost"]
    row["rss_growth_pct"], topic["recorded"] = 5.5, 9
    run["lost_counters"]["tendon_a_left samples_lost"] = 2
    v = bench_soak.verdicts(run)
    assert not v["growth_met"] and not v["nothing_lost"]
    assert v["recorded_short_of_published"] == ["/clock"]
    assert v["lost_counters_nonzero"] == {"tendon_a_left samples_lost": 2}
