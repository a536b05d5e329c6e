"""Benchmark: cost of `bridge-sim --bag` against the same run without a bag, and of the report.

    python ros_ws/src/bridge_bringup/benchmarks/bench_sim_bag.py [--duration 1200] [--rate 200]
        [--sensor none|acceleration|...] [--workers 2,0] [--no-report]

Prints, measured in the same run: the simulator alone (step engine, the engine `--bag` uses:
the baseline; and the block engine `bridge-sim` picks for a passive run without a bag), the
same run written as a bag with /bridge/monitor/status every 1 s (what `bridge-sim --bag`
writes by default), once per --workers entry (the identification's worker processes; 0:
inline), and without the status, each as x real time (simulated s per wall s, the whole
call: simulation, encoding, writing, closing) and as a ratio of its wall time to the
baseline's, the overhead per sample and per message, the bag size, this process's CPU time
(the workers' is not in it) and how many updates were started ahead, and bridge-report's time
on the bag. The load average before and after. Not a test (no assertions); the figures depend on
the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def main() -> None:
    from bridge_bringup.sim_bag import run_to_bag
    from bridge_monitor import report_cli
    from bridge_monitor.offload import PREFETCH_WORKERS
    from bridge_plant.bridge import load_bridge
    from bridge_plant.simulator import run_simulation

    p = argparse.ArgumentParser()
    p.add_argument("--duration", type=float, default=1200.0, help="simulated s")
    p.add_argument("--rate", type=float, default=200.0, help="sample rate, Hz")
    p.add_argument("--sensor", default="none", help="tendon sensor (none: passive)")
    p.add_argument("--wind", type=float, default=40.0, help="mean wind, m/s")
    p.add_argument("--bridge", default="flexible")
    p.add_argument("--no-report", action="store_true", help="leave out bridge-report")
    p.add_argument(
        "--workers",
        type=lambda text: [int(w) for w in text.split(",")],
        default=[PREFETCH_WORKERS, 0],
        help="the --bag-workers to time with the status on, comma-separated (default 2,0)",
    )
    a = p.parse_args()
    b = load_bridge(a.bridge)
    kw = {"sensor": a.sensor, "seed": 1, "rate_hz": a.rate}
    n = int(round(a.duration * a.rate)) + 1
    print(f"{a.bridge}, sensor {a.sensor}, {a.duration:g} s at {a.rate:g} Hz = {n} samples")
    print(f"start: {_load()}")

    def row(label: str, wall: float, base: float | None, extra: str = "") -> None:
        ratio = "" if base is None else f"  wall {wall / base:6.2f}x the baseline's"
        print(f"{label:44s} {wall:8.2f} s {a.duration / wall:8.1f}x real time{ratio}{extra}")

    if a.sensor == "none":
        t0 = time.perf_counter()
        run_simulation(b, a.wind, a.duration, engine="block", **kw)
        row("no bag, block engine (bridge-sim's choice)", time.perf_counter() - t0, None)
    t0 = time.perf_counter()
    run_simulation(b, a.wind, a.duration, engine="step", **kw)
    base = time.perf_counter() - t0
    row("no bag, step engine (the baseline)", base, None)
    with tempfile.TemporaryDirectory() as tmp:
        bag = None
        runs = [
            (f"--bag --bag-workers {w}" + (" (default)" if w == PREFETCH_WORKERS else ""), 1.0, w)
            for w in a.workers
        ]
        runs.append(("--bag --bag-monitor-period 0", 0.0, 0))
        for i, (label, period, workers) in enumerate(runs):
            bag = Path(tmp) / f"bag{i}"
            t0, cpu0 = time.perf_counter(), time.process_time()
            _, rep = run_to_bag(
                b, a.wind, a.duration, bag, monitor_period_s=period, identify_workers=workers, **kw
            )
            wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
            extra = wall - base
            row(
                label,
                wall,
                base,
                f"; overhead {1e6 * extra / n:5.1f} us/sample, "
                f"{1e9 * extra / rep.message_count:5.0f} ns/message; {rep.message_count} "
                f"messages, {rep.size_bytes / 1e6:.0f} MB",
            )
            if period:
                print(
                    f"{'':44s} this process {cpu:6.2f} s of CPU; {rep.identify_updates} updates, "
                    f"{rep.identify_prefetched} of them started ahead on the workers"
                )
        if not a.no_report and bag is not None:
            t0 = time.perf_counter()
            report_cli.make_report(bag, str(Path(tmp) / "report"))
            wall = time.perf_counter() - t0
            print(f"{'bridge-report on the last bag':44s} {wall:8.2f} s")
    print(f"end: {_load()}")


if __name__ == "__main__":
    main()
