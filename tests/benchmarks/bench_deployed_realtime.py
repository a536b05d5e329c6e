#!/usr/bin/env python3
"""The whole graph in realtime, one process per node, as deployed: its sensor-to-ram latency
over a long run, from the plant's own /diagnostics. A script, not a test (results:
BENCHMARKS.md, "Realtime as deployed, the whole graph").

    source ros_ws/activate
    python tests/benchmarks/bench_deployed_realtime.py                 # 2 x 10 min
    python tests/benchmarks/bench_deployed_realtime.py --duration 30 --rates 200   # a trial
    python tests/benchmarks/bench_deployed_realtime.py --duration 120 --rates 200 \
        --priorities 0,50,50,0                       # the normal scheduler against SCHED_FIFO

For each rate, and for each of `--priorities` (the plant's and the tendons'
`realtime_priority`, SCHED_FIFO; default 50; 0 for the normal scheduler): `bridge-run` runs
tests/fixtures/realtime_hosts.yaml (Bridge 2 at 40 m/s with typical sensor noise; the plant in
realtime, the supervisor, four tendons on the wall clock with acceleration feedback, the
monitor) in the `processes` grouping, with the recorder, for `--duration` s at the rate.
The plant's last /diagnostics status in the bag gives:

- the histogram of every command age of the run (bridge_plant.command_age: 5 bins a decade),
  hence the bin that holds the whole run's p50 and p99;
- the largest command age of the run, and the missed ticks;
- the p50 / p99 of the last 10 s (the plant's rolling window);
- the p99 of each 10 s after the start-up (the plant's rolling p99 read every 10 s): their
  median, the largest, and how many are at or over the goal's 2 ms (the histogram's bins are
  too coarse to tell 2 ms: one of them spans 1.58-2.51 ms);
- the same after the first STEADY_AFTER_S (10 s) of the run, while the other processes start
  and discover each other: the histogram and the missed ticks of the last status minus those
  of the status 10 s in (the bin of the largest age stands for the maximum);
- each process's CPU use, % of one core, over the run after a warm-up (from /proc).

Baseline, in the same invocation before the runs: an EventsExecutor DDS ping-pong between two
processes (bench_graph's), whose p99 the run's p99 is divided by.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

HERE = Path(__file__).resolve()
REPO = HERE.parents[2]
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parents[1]))
import bench_graph  # noqa: E402

from support.diagnostics import diagnostics_series  # noqa: E402
from support.procs import cmdline, cpu_seconds, descendants, process_label  # noqa: E402
from support.ros_domain import claim_domain  # noqa: E402

FIXTURE = REPO / "tests" / "fixtures" / "realtime_hosts.yaml"
#: The figures "after start-up" leave out this much of the run (s of the plant's status times):
#: the other processes still start, discover each other and take the CPU then.
STEADY_AFTER_S = 10.0
#: The control loop's nodes, (package, executable): they get `--priorities`.
LOOP_EXECUTABLES = {("bridge_plant", "plant"), ("bridge_controller", "tendon")}


def histogram_bin(counts: np.ndarray, q: float) -> tuple[float, float]:
    """The bin (lower, upper edge, ms) that holds the q-quantile of a command-age histogram."""
    from bridge_plant.command_age import BIN_EDGES_MS

    edges = (0.0, *BIN_EDGES_MS, float("inf"))
    i = int(np.searchsorted(np.cumsum(counts), q * counts.sum()))
    return edges[i], edges[i + 1]


def sample_cpu(
    proc: subprocess.Popen[str], warmup_s: float, timeout_s: float, period_s: float = 2.0
) -> dict[str, float]:
    """Each process of a run (the runner and its descendants), % of one core it used, from
    its CPU time (user + system) between the first sample after warmup_s of wall time and the
    last sample in which every process of that first sample was still alive; waits for the
    run to end (at most timeout_s, then TimeoutExpired)."""
    t0 = time.monotonic()
    first: tuple[float, dict[int, float]] | None = None
    last: tuple[float, dict[int, float]] | None = None
    labels: dict[int, str] = {}
    while proc.poll() is None:
        now = time.monotonic()
        if now - t0 > timeout_s:
            raise subprocess.TimeoutExpired(proc.args, timeout_s)
        if now - t0 >= warmup_s:
            pids = [proc.pid, *descendants(proc.pid)] if first is None else list(first[1])
            times = {p: c for p in pids if (c := cpu_seconds(p)) is not None}
            if first is None:
                first = (now, times)
                labels = {p: process_label(cmdline(p)) for p in times}
            elif len(times) == len(first[1]):
                last = (now, times)
        time.sleep(period_s)
    if first is None or last is None:
        return {}
    span = last[0] - first[0]
    per: dict[str, float] = {}
    for p, c in first[1].items():
        name = labels[p]
        per[name] = per.get(name, 0.0) + 100.0 * (last[1][p] - c) / span
    return per


def after_start(
    series: list[tuple[int, dict[str, str]]], after_s: float
) -> tuple[np.ndarray, int] | None:
    """The command-age histogram and the missed ticks of the run after its first after_s:
    the last status's cumulative figures minus those of the first status at least after_s
    (status times, ns) after the first one; None if the run is not that long or the
    statuses have no histogram."""
    from bridge_plant.command_age import parse_histogram

    if not series:
        return None
    t0 = series[0][0]
    start = next((v for t, v in series if t - t0 >= after_s * 1e9), None)
    if start is None:
        return None
    first, last = parse_histogram(start), parse_histogram(series[-1][1])
    if first is None or last is None:
        return None
    missed = int(series[-1][1].get("missed_steps", "0")) - int(start.get("missed_steps", "0"))
    return last - first, missed


def window_p99s(
    series: list[tuple[int, dict[str, str]]], after_s: float, window_s: float = 10.0
) -> list[float]:
    """The p99 command age (ms) of each window_s of the run after its first after_s, windows
    end to end: from the statuses window_s apart, each giving the plant's rolling percentiles
    of its last window_s (bridge_plant.plant_node.LATENCY_WINDOW_S), the first one's window
    wholly after after_s."""
    from bridge_plant.command_age import parse_percentiles

    if not series:
        return []
    t0 = series[0][0]
    due = t0 + (after_s + window_s) * 1e9
    out = []
    for t, values in series:
        if t >= due - 1e6:  # a status a millisecond early still ends its window
            recent = parse_percentiles(values)
            if recent is not None:
                out.append(recent[1])
                due = t + window_s * 1e9
    return out


def top_bin(counts: np.ndarray) -> tuple[float, float]:
    """The bin (lower, upper edge, ms) of the largest command age of a histogram."""
    from bridge_plant.command_age import BIN_EDGES_MS

    edges = (0.0, *BIN_EDGES_MS, float("inf"))
    i = int(np.flatnonzero(counts)[-1])
    return edges[i], edges[i + 1]


def run_rate(
    rate_hz: float, duration_s: float, root: Path, priority: int = 0, run: int = 0
) -> dict[str, Any]:
    """Run the fixture at this rate, the plant and the tendons at this realtime_priority (0:
    the normal scheduler; `run` numbers its files); the plant's latency figures from its last
    diagnostics."""
    from bridge_graph import realtime
    from bridge_plant.command_age import parse_histogram, parse_percentiles

    data = yaml.safe_load(FIXTURE.read_text())
    for node in data["nodes"].values():
        if (node["package"], node["executable"]) in LOOP_EXECUTABLES:
            node["parameters"] = {**node.get("parameters", {}), realtime.PARAMETER: priority}
    tag = f"{rate_hz:g}_p{priority}_{run}"
    data.update(
        name=f"realtime_{rate_hz:g}hz",
        grouping="processes",
        rate_hz=rate_hz,
        duration_s=duration_s,
        record=True,
        report=False,
        startup_timeout_s=60,
    )
    scenario = root / f"realtime_{tag}.yaml"
    scenario.write_text(yaml.safe_dump(data, sort_keys=False))
    out = root / f"out_{tag}"
    log = root / f"bridge-run_{tag}.log"
    with log.open("w") as sink:
        proc = subprocess.Popen(
            [str(REPO / "ros_ws" / "bin" / "bridge-run"), str(scenario), "--out", str(out),
             "--quiet"],
            stdout=sink, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        try:
            cpu = sample_cpu(proc, warmup_s=max(20.0, 0.1 * duration_s),
                             timeout_s=2 * duration_s + 300)  # fmt: skip
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    if proc.returncode != 0:
        raise RuntimeError(f"bridge-run at {rate_hz:g} Hz: {log.read_text()[-2000:]}")
    (bag,) = out.glob("*/bag")
    series = diagnostics_series(bag, "bridge_plant")
    plant = series[-1][1]
    scheduling = plant.get("scheduling", "")
    if priority and "refused" in scheduling:
        raise RuntimeError(f"realtime_priority {priority} not in effect: {scheduling!r}")
    steady = after_start(series, STEADY_AFTER_S)
    windows = window_p99s(series, STEADY_AFTER_S)
    counts = parse_histogram(plant)
    recent = parse_percentiles(plant)
    if counts is None or recent is None:
        raise RuntimeError(f"{rate_hz:g} Hz: the plant's diagnostics have no command ages")
    return {
        "rate_hz": rate_hz,
        "commands": int(counts.sum()),
        "p50_bin_ms": histogram_bin(counts, 0.50),
        "p99_bin_ms": histogram_bin(counts, 0.99),
        "max_ms": recent[2],
        "last10_p50_ms": recent[0],
        "last10_p99_ms": recent[1],
        "missed": int(plant.get("missed_steps", "0")),
        "ticks": round(rate_hz * duration_s),
        "cpu": cpu,
        "steady": steady,
        "window_p99s": windows,
        "scheduling": scheduling,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_deployed_realtime", description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float, default=600.0, help="s per rate (600)")
    p.add_argument("--rates", default="200,500", help="Hz, comma-separated (200,500)")
    p.add_argument("--pings", type=int, default=2000, help="ping-pong round trips (2000)")
    p.add_argument(
        "--priorities",
        default="50",
        help="the loop's realtime_priority for each run of a rate, comma-separated, in order "
        "(50; 0 = the normal scheduler; e.g. 0,50,50,0 for alternated pairs)",
    )
    a = p.parse_args(argv)
    try:
        priorities = [int(x) for x in a.priorities.split(",") if x.strip()]
    except ValueError:
        p.error(f"--priorities: integers 0-98, comma-separated, got {a.priorities!r}")
    if not priorities or not all(0 <= x <= 98 for x in priorities):
        p.error("--priorities: integers 0-98")
    try:
        rates = [float(r) for r in a.rates.split(",") if r.strip()]
    except ValueError:
        p.error(f"--rates: numbers in Hz, comma-separated, got {a.rates!r}")
    if a.duration <= 0 or not rates or min(rates) <= 0:
        p.error("--duration and every rate must be > 0")
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain())
    print(f"ping-pong, events executor, {a.pings} round trips (load {os.getloadavg()[0]:.1f})")
    pp = bench_graph.Bench(argparse.Namespace()).pingpong("events", a.pings)
    print(f"  p50 {pp['p50_us']:.0f} us, p99 {pp['p99_us']:.0f} us, lost {pp['lost']}")
    print(
        f"{'rate Hz':>7} {'prio':>4} {'commands':>9} {'p50 bin ms':>13} {'p99 bin ms':>13} "
        f"{'max ms':>8} "
        f"{'last 10 s p50/p99 ms':>21} {'missed':>11} {'p99 / ping-pong p99':>20}"
    )
    with tempfile.TemporaryDirectory(prefix="bench_deployed_") as tmp:
        runs = [(r, x) for r in rates for x in priorities]
        for run, (rate, priority) in enumerate(runs):
            print(
                f"{rate:g} Hz, {a.duration:g} s, realtime_priority {priority} "
                f"(load {os.getloadavg()[0]:.1f}) ...",
                flush=True,
            )
            t0 = time.monotonic()
            try:
                r = run_rate(rate, a.duration, Path(tmp), priority, run)
            except (RuntimeError, subprocess.TimeoutExpired) as exc:
                print(f"  {rate:g} Hz failed after {time.monotonic() - t0:.0f} s: {exc}")
                continue
            print(f"  done in {time.monotonic() - t0:.0f} s (load {os.getloadavg()[0]:.1f})")
            lo, hi = r["p99_bin_ms"]
            m_lo, m_hi = r["p50_bin_ms"]
            ratio = f"{1e3 * lo / pp['p99_us']:.1f}-{1e3 * hi / pp['p99_us']:.1f}"
            print(
                f"{r['rate_hz']:7g} {priority:4d} {r['commands']:9d} {m_lo:5.2f}-{m_hi:<7.2f}"
                f" {lo:5.2f}-{hi:<7.2f} {r['max_ms']:8.1f} "
                f"{r['last10_p50_ms']:10.2f}/{r['last10_p99_ms']:<10.2f} "
                f"{r['missed']:5d}/{r['ticks']:<6d} {ratio:>12}",
                flush=True,
            )
            if r["steady"] is not None:
                counts, missed = r["steady"]
                s_lo, s_hi = histogram_bin(counts, 0.50)
                q_lo, q_hi = histogram_bin(counts, 0.99)
                t_lo, t_hi = top_bin(counts)
                print(
                    f"  after the first {STEADY_AFTER_S:g} s: {int(counts.sum())} commands, p50 bin"
                    f" {s_lo:.2f}-{s_hi:.2f} ms, p99 bin {q_lo:.2f}-{q_hi:.2f} ms, largest in"
                    f" {t_lo:.2f}-{t_hi:.2f} ms, missed {missed}",
                    flush=True,
                )
            w = np.asarray(r["window_p99s"])
            if w.size:
                print(
                    f"  p99 of each 10 s after that ({w.size} windows): median "
                    f"{np.median(w):.2f} ms, largest {w.max():.2f} ms, {int((w >= 2.0).sum())} "
                    f"at or over 2 ms",
                    flush=True,
                )
            if priority:
                print(f"  the plant's scheduling at the end: {r['scheduling']}", flush=True)
            if r["cpu"]:
                total = sum(r["cpu"].values())
                print(
                    f"  CPU, % of one core ({os.cpu_count()} cores): total {total:.0f}; "
                    + ", ".join(f"{k} {v:.0f}" for k, v in sorted(r["cpu"].items(),
                                                                 key=lambda kv: -kv[1])),
                    flush=True,
                )  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
