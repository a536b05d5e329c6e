#!/usr/bin/env python3
"""The control loop beside the monitor's identification, in one process: a script, not a test
(results: BENCHMARKS.md, "The loop beside the monitor").

    source ros_ws/activate
    python tests/benchmarks/bench_loop_isolation.py            # about 13 min
    python tests/benchmarks/bench_loop_isolation.py --window-s 120 --measure-s 10   # a trial

The realtime plant at `--rate` Hz (Bridge 2 at 45 m/s), the four tendons (the storm's law,
active from the start, on the wall clock, no dither: the monitor's output-only SSI then runs at
every update) and the monitor (the storm scenario's parameters, window `--window-s`, an update
every `--period-s`), all in this process on one EventsExecutor, as a single-process node group
spins them. Five runs, one after the other:

- no monitor (the loop alone: the baseline);
- the monitor with its updates inline (identify_lag_s 0: each holds up the loop's thread);
- the monitor with its updates in a worker thread (identify_lag_s 0.5);
- the monitor with its updates in a worker process (identify_lag_s 0.5; the default);
- the monitor in a process of its own (its updates in its worker), as the processes grouping
  and a deployment run it.

Each run waits for the monitor's first output-only update (half the window filled and 120 s
of samples, the identifier's minimum), two periods more, and then measures for `--measure-s`:
the plant's command ages (sensor-to-ram latency, every one) and missed ticks, the longest
interval between two plant steps, and how many updates the monitor made meanwhile.
Ratios: each run's p99 and max over the no-monitor run's of the same script run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parents[1]))
import bench_graph  # noqa: E402

from support.latency import percentiles_us  # noqa: E402

#: The variants: label -> (monitor's identify_worker or None for no monitor, identify_lag_s,
#: the monitor in a process of its own).
VARIANTS = {
    "no monitor": (None, 0.0, False),
    "monitor, updates inline": ("inline", 0.0, False),
    "monitor, updates in a thread": ("thread", 0.5, False),
    "monitor, updates in a worker process": ("process", 0.5, False),
    "monitor in a process of its own (updates in its worker)": ("process", 0.5, True),
}


def nodes_for(
    rate_hz: float, seconds: float, window_s: float, period_s: float, worker: str | None, lag: float
) -> list[Any]:
    """The storm scenario's plant and tendons (and monitor, unless worker is None) for a run."""
    from bridge_bringup.scenario import load_scenario

    sc = load_scenario("storm")
    keep = {"plant", *(f"tendon_{c}" for c in ("a_left", "a_right", "b_left", "b_right"))}
    if worker is not None:
        keep.add("monitor")
    nodes = [n for n in sc.nodes if n.name in keep]
    for n in nodes:
        if n.name == "plant":
            n.parameters.pop("wind_schedule", None)
            n.parameters.update(
                wind_mps=bench_graph.WIND_MPS,
                rate_hz=float(rate_hz),
                duration_s=seconds,
                startup_wait_s=60.0,
                clock_mode="realtime",
            )
        elif n.name.startswith("tendon_"):
            for k in [k for k in n.parameters if k.startswith("dither_")]:
                n.parameters.pop(k)
            n.parameters.update(auto_activate=True, time_source="clock", use_sim_time=False)
        else:  # the monitor
            n.parameters.update(
                use_sim_time=False,
                window_s=float(window_s),
                identify_period_s=float(period_s),
                identify_worker=worker,
                identify_lag_s=lag,
                deck_rate_hz=float(rate_hz),
            )
    return nodes


def first_update_s(window_s: float) -> float:
    """Sample time (s) until the monitor's first output-only update: half its window filled and
    at least 4 x block_rows x n_blocks decimated samples (StreamingIdentifier.update_args)."""
    from bridge_monitor.identification import SSIConfig
    from bridge_monitor.schema import MONITOR

    c = SSIConfig(expected_hz={})
    need = 4 * c.block_rows * max(1, c.n_blocks) / float(MONITOR.default("target_fs_hz"))
    return max(0.5 * window_s, need)


def one_run(label: str, args: argparse.Namespace) -> dict[str, Any]:
    import rclpy

    worker, lag, apart = VARIANTS[label]
    fill_s = first_update_s(args.window_s) + 2.0 * args.period_s  # identification under way
    seconds = fill_s + args.measure_s
    print(f"[bench] {time.strftime('%H:%M:%S')} {label}: {seconds:g} s", flush=True)
    nodes = nodes_for(args.rate, seconds, args.window_s, args.period_s, worker, lag)
    children = bench_graph.Children()
    if apart:
        from bridge_bringup.runner import executable_path

        (mon,) = [n for n in nodes if n.name == "monitor"]
        nodes.remove(mon)
        log = Path(tempfile.mkdtemp(prefix="bench_loop_isolation_")) / "monitor.log"
        children.start([str(executable_path(mon.package, mon.executable)), *mon.ros_args()], log)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = bench_graph.make_executor("events", ctx)
    built: dict[str, Any] = {}
    try:
        bench_graph.build_group(nodes, ctx, ex, built)
        plant = built["plant"]
        if not bench_graph.spin_until(ex, plant._tendons_connected, 60.0, 0.05):
            raise RuntimeError("the tendons did not connect in 60 s")
        if apart and not bench_graph.spin_until(
            ex, lambda: ("monitor", "/") in plant.get_node_names_and_namespaces(), 60.0, 0.05
        ):
            raise RuntimeError("the monitor process did not join in 60 s")
        ages: list[float] = []
        plant.latency_record = ages
        steps_at: list[float] = []
        plant.start()
        fill_k = int(round(fill_s * args.rate))
        bench_graph.spin_until(ex, lambda: plant.plant.k >= fill_k, seconds * 3 + 60, 0.0)
        monitor = built.get("monitor")
        n0, missed0 = len(ages), plant.missed_steps
        updates0 = monitor.offload.submitted if monitor is not None else 0
        k_last = plant.plant.k
        while not plant.finished:  # the step intervals: read between callbacks
            ex.spin_once(timeout_sec=0.01)
            if plant.plant.k != k_last:
                k_last = plant.plant.k
                steps_at.append(time.monotonic())
        lat = np.asarray(ages[n0:])
        gaps = np.diff(np.asarray(steps_at)) if len(steps_at) > 1 else np.zeros(1)
        res = {
            "label": label,
            "measured_s": args.measure_s,
            "commands": int(lat.size),
            "missed_ticks": plant.missed_steps - missed0,
            "longest_step_interval_ms": float(gaps.max() * 1e3),
            "updates": (monitor.offload.submitted - updates0) if monitor is not None else None,
            "worker_broken": monitor.offload.broken if monitor is not None else None,
            **percentiles_us(lat),
        }
    finally:
        bench_graph.end_group(ctx, ex, built.values())
        children.stop()
    return res


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_loop_isolation", description=__doc__.split("\n")[0])
    p.add_argument("--rate", type=float, default=200.0, help="plant rate, Hz (200)")
    p.add_argument("--window-s", type=float, default=150.0, help="monitor window, s (150)")
    p.add_argument("--period-s", type=float, default=1.0, help="monitor update period, s (1)")
    p.add_argument("--measure-s", type=float, default=30.0, help="measured span, s (30)")
    p.add_argument("--json", type=Path, help="also write the results as JSON here")
    args = p.parse_args(argv)
    if (
        first_update_s(args.window_s) > args.window_s
        or min(args.measure_s, args.period_s, args.rate) <= 0
    ):
        need = first_update_s(0.0)
        print(
            f"bench_loop_isolation: error: --window-s >= {need:g} (the monitor's first update "
            "needs that much), --measure-s, --period-s and --rate > 0",
            file=sys.stderr,
        )
        return 2
    bench_graph.isolate_graph()
    load0 = os.getloadavg()
    runs = []
    for label in VARIANTS:
        try:
            runs.append(one_run(label, args))
        except Exception as exc:  # one failed run must not lose the others' figures
            print(f"[bench] {label} failed: {exc!r}", flush=True)
            runs.append({"label": label, "error": str(exc)[:200]})
    load1 = os.getloadavg()
    base = runs[0]
    print(
        f"\n{bench_graph.machine_line(bench_graph.machine())}\nload average (1/5/15 min): start "
        f"{' '.join(f'{x:.2f}' for x in load0)}, end {' '.join(f'{x:.2f}' for x in load1)}\n"
    )
    print(
        f"realtime {args.rate:g} Hz in one process (EventsExecutor), monitor window "
        f"{args.window_s:g} s, update every {args.period_s:g} s; {args.measure_s:g} s measured "
        "after the window half filled; sensor-to-ram latency = the plant's command age, ms"
    )
    print(
        "| run | commands | p50 | p99 | max | missed ticks | longest step interval ms | "
        "monitor updates | p99 / no monitor | max / no monitor |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        if "error" in r:
            print(f"| {r['label']} | failed: {r['error']} |")
            continue
        ratio99 = r["p99_us"] / base["p99_us"] if "p99_us" in base else float("nan")
        ratiomax = r["max_us"] / base["max_us"] if "max_us" in base else float("nan")
        print(
            f"| {r['label']} | {r['commands']} | {r['p50_us'] / 1e3:.2f} | "
            f"{r['p99_us'] / 1e3:.2f} | {r['max_us'] / 1e3:.1f} | {r['missed_ticks']} | "
            f"{r['longest_step_interval_ms']:.1f} | "
            f"{'-' if r['updates'] is None else r['updates']} | {ratio99:.2f} | "
            f"{ratiomax:.2f} |"
        )
    broken = [r for r in runs if r.get("worker_broken")]
    for r in broken:
        print(f"note: {r['label']}: {r['worker_broken']}")
    if args.json:
        args.json.write_text(json.dumps({"runs": runs, "load": [load0, load1]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
