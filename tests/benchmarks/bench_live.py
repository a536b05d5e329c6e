#!/usr/bin/env python3
"""Benchmark of the live view's cost to the control loop: a script, not a test (results:
BENCHMARKS.md, "Live view").

    source ros_ws/activate
    python tests/benchmarks/bench_live.py [--rounds 3] [--seconds 15] [--rate 200]

Sensor-to-ram latency is measured as bench_graph.py measures it (Bench.realtime: the plant in
clock_mode realtime in this process, four tendon processes, the plant's own command-age record
after a warm-up), alternately without and with the live view: `ros2 run bridge_monitor live` in
its own process (default parameters, free ports) and one Foxglove client in another process
(tests/support/foxglove_client) subscribed to every relayed channel of the graph (all but
/diagnostics) and reading all of it. The
runs interleave (off, on, off, on, ...) so that a change in the machine's load hits both alike.
Prints one row per run, then the mean and spread of p50 / p99 per condition, and what the
client received against what the relay offered it (their difference is its dropped count).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1]))  # tests/, for support
sys.path.insert(0, str(HERE.parent))
from bench_graph import Bench, isolate_graph, load, machine  # noqa: E402

from bridge_graph.contract import DIAGNOSTICS_TOPIC  # noqa: E402
from bridge_monitor.live_core import default_topics  # noqa: E402
from support.foxglove_client import start_live  # noqa: E402


def cpu_s(pid: int) -> float:
    """CPU time (user + system, s) a process has used so far (/proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


#: What the client subscribes to: the graph's topics but /diagnostics, which the live node
#: itself goes on publishing after the graph stopped (so offered - received counts losses).
GRAPH_TOPICS = [t for t in default_topics() if t != DIAGNOSTICS_TOPIC]


def with_live(bench: Bench, rate_hz: float, seconds: float, kind: str) -> dict[str, Any]:
    """One realtime run with the live node and one reading client beside the graph."""
    live = start_live()
    client = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "support.foxglove_client",
            "--port",
            str(live.port),
            *GRAPH_TOPICS,
        ],
        cwd=HERE.parents[1],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert client.stdout is not None
        if client.stdout.readline().strip() != "subscribed":
            raise RuntimeError("the Foxglove client did not subscribe")
        pids = (live.proc.pid, client.pid)
        cpu0, t0 = sum(map(cpu_s, pids)), time.monotonic()
        res = bench.realtime(rate_hz, seconds, kind)
        cpu_share = (sum(map(cpu_s, pids)) - cpu0) / (time.monotonic() - t0)
        time.sleep(1.0)
        out, _ = client.communicate("report\n", timeout=60)
        stats = live.get("/api/stats")  # the graph stopped: nothing more is offered
        received = sum(json.loads(out.strip().splitlines()[-1])["received"].values())
        (offered,) = stats["offered_by_client"].values()
        res.update(
            live=True,
            cpu_share=cpu_share,
            relayed=stats["relayed"],
            client_offered=offered,
            client_received=received,
            client_dropped=offered - received,
        )
        return res
    finally:
        if client.poll() is None:
            client.kill()
        live.stop()


def summary(runs: list[dict[str, Any]], key: str) -> str:
    """mean ± sd (median) over runs of a latency figure, ms."""
    a = np.asarray([r[key] for r in runs], dtype=float) / 1000.0
    sd = a.std(ddof=1) if a.size > 1 else 0.0
    return f"{a.mean():.3f} ± {sd:.3f} ({np.median(a):.3f})"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_live", description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=3, help="pairs of runs (off, on) (3)")
    p.add_argument("--seconds", type=float, default=15.0, help="seconds per run (15)")
    p.add_argument("--rate", type=float, default=200.0, help="plant rate, Hz (200)")
    p.add_argument(
        "--executor",
        default="events",
        choices=("events", "single"),
        help="executors of plant and tendons (events, as the main job)",
    )
    args = p.parse_args(argv)
    isolate_graph()
    bench = Bench(argparse.Namespace())
    print(f"machine: {machine()}; load at start {load()}")
    runs: list[dict[str, Any]] = []
    try:
        for i in range(args.rounds):
            for on in (False, True):
                bench.say(f"round {i + 1}/{args.rounds}, live view {'on' if on else 'off'}")
                res = (
                    with_live(bench, args.rate, args.seconds, args.executor)
                    if on
                    else bench.realtime(args.rate, args.seconds, args.executor)
                )
                res.setdefault("live", False)
                runs.append(res)
    finally:
        bench.children.stop()
        bench.children.clean_shm()
    print(f"load at end {load()}\n")
    print(
        f"realtime at {args.rate:g} Hz, {args.executor} executors, {args.seconds:g} s per run: "
        "sensor-to-ram latency (the plant's command age)"
    )
    print(
        "| run | live view | p50 ms | p99 ms | max ms | missed steps | client offered | "
        "received | dropped | live node + client CPU, % of a core |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for k, r in enumerate(runs, 1):
        extra = (
            f"{r['client_offered']} | {r['client_received']} | {r['client_dropped']} | "
            f"{100 * r['cpu_share']:.1f}"
            if r["live"]
            else "- | - | - | -"
        )
        print(
            f"| {k} | {'on' if r['live'] else 'off'} | {r['p50_us'] / 1000:.3f} | "
            f"{r['p99_us'] / 1000:.3f} | {r['max_us'] / 1000:.3f} | {r['missed_steps']} | "
            f"{extra} |"
        )
    off = [r for r in runs if not r["live"]]
    on = [r for r in runs if r["live"]]
    print("\n| live view | runs | p50 ms, mean ± sd (median) | p99 ms, mean ± sd (median) |")
    print("|---|---|---|---|")
    for label, rs in (("off", off), ("on + 1 client", on)):
        print(f"| {label} | {len(rs)} | {summary(rs, 'p50_us')} | {summary(rs, 'p99_us')} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
