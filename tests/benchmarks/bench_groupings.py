#!/usr/bin/env python3
"""The main job in each grouping: how fast the lockstep graph runs and whether its bag is
complete. A script, not a test (results: BENCHMARKS.md, "The main job in each grouping").

    source ros_ws/activate
    python tests/benchmarks/bench_groupings.py                  # about 10 min
    python tests/benchmarks/bench_groupings.py --duration 60    # a trial

The shipped `storm` scenario (the main job: Bridge 2 at 100 Hz under the storm's wind, the
supervisor, four tendons with acceleration feedback and dither, the monitor and the recorder),
run by `bridge-run` with its grouping replaced by each of single_process, loop_and_observers and
processes, `--duration` simulated seconds (the scenario's 300 by default), no report. For each
run: the wall time from "graph connected" to the end of the run (the graph's own work; start-up
and the closing of the bag apart), the simulated seconds per wall second over it, the start-up
time, the machine's speed just before (`reference_s`), and the bag's per-topic message counts
against the plant's steps (complete: every sample topic and every command topic has one
message per step). Ratios: each grouping's speed over single_process's of the same script run.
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

import yaml

HERE = Path(__file__).resolve()
REPO = HERE.parents[2]
sys.path.insert(0, str(HERE.parents[1]))

from support.graph_digests import bag_digests  # noqa: E402
from support.ros_domain import claim_domain  # noqa: E402

GROUPINGS = ("single_process", "loop_and_observers", "processes")


def reference_s() -> float:
    """Wall time of a fixed pure-Python loop (best of 3, s): this machine's speed just then.
    It moved by up to a factor of two within minutes here, and the graph's work is Python, so
    each run's speed is printed beside the reference taken before it."""
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        total = 0
        for i in range(3_000_000):
            total += i * i
        best = min(best, time.perf_counter() - start)
    return best


def run_grouping(grouping: str, duration_s: float | None, root: Path) -> dict[str, Any]:
    """Run the storm scenario in this grouping; its timings and the bag's completeness."""
    from bridge_bringup.scenario import load_scenario

    storm = load_scenario("storm")
    assert storm.path is not None
    data = yaml.safe_load(storm.path.read_text())
    data["grouping"] = grouping
    data["name"] = f"storm_{grouping}"
    data["report"] = False
    if duration_s is not None:
        data["duration_s"] = duration_s
    scenario = root / f"storm_{grouping}.yaml"
    scenario.write_text(yaml.safe_dump(data, sort_keys=False))
    out = root / f"out_{grouping}"
    argv = [str(REPO / "ros_ws" / "bin" / "bridge-run"), str(scenario), "--out", str(out)]
    start = time.monotonic()
    connected = None
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if "graph connected" in line and connected is None:
            connected = time.monotonic()
    proc.wait()
    end = time.monotonic()
    if proc.returncode != 0 or connected is None:
        raise RuntimeError(
            f"{grouping}: bridge-run ended with {proc.returncode}:\n{''.join(lines[-20:])}"
        )
    (bag,) = out.glob("*/bag")
    counts = {t: int(d["count"]) for t, d in bag_digests(bag).items()}
    steps = counts["/bridge/deck/midspan"]
    per_step = [t for t in counts if t.startswith(("/bridge/anchorage/", "/bridge/tendon/"))]
    per_step = [t for t in per_step if not t.endswith("/law")] + ["/bridge/wind"]
    short = {t: counts[t] for t in per_step if counts[t] != steps}
    sim_s = float(data["duration_s"])
    graph_wall = end - connected
    return {
        "grouping": grouping,
        "startup_s": connected - start,
        "graph_wall_s": graph_wall,
        "x_real_time": sim_s / graph_wall,
        "steps": steps,
        "incomplete_topics": short,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_groupings", description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=None, help="simulated s (default: 300)")
    p.add_argument("--only", default=",".join(GROUPINGS), help="groupings, comma-separated")
    a = p.parse_args(argv)
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain())
    chosen = [g.strip() for g in a.only.split(",") if g.strip()]
    bad = [g for g in chosen if g not in GROUPINGS]
    if bad:
        p.error(f"unknown grouping(s) {bad}: choose from {', '.join(GROUPINGS)}")
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_groupings_") as tmp:
        for g in chosen:
            ref = reference_s()
            print(
                f"running {g} (load {os.getloadavg()[0]:.1f}, reference {ref:.3f} s) ...",
                flush=True,
            )
            results.append(run_grouping(g, a.duration, Path(tmp)) | {"reference_s": ref})
            print(f"  done (load {os.getloadavg()[0]:.1f})", flush=True)
    base = next((r for r in results if r["grouping"] == "single_process"), results[0])
    print(
        f"{'grouping':20s} {'start-up s':>10s} {'graph wall s':>12s} {'x real time':>11s} "
        f"{'/ single_process':>16s} {'reference s':>11s} {'steps':>7s}  bag"
    )
    for r in results:
        ratio = r["x_real_time"] / base["x_real_time"]
        bag = "complete" if not r["incomplete_topics"] else f"short: {r['incomplete_topics']}"
        print(
            f"{r['grouping']:20s} {r['startup_s']:10.1f} {r['graph_wall_s']:12.1f} "
            f"{r['x_real_time']:11.2f} {ratio:16.2f} {r['reference_s']:11.3f} {r['steps']:7d}  "
            f"{bag}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
