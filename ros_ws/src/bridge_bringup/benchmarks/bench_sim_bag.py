"""Benchmark: cost of `bridge-sim --bag` against the plain in-process run, and of the report.

    python ros_ws/src/bridge_bringup/benchmarks/bench_sim_bag.py [--duration 600] [--rate 200]
        [--sensor acceleration]

Prints, measured in the same run: the simulator alone (step engine, the baseline), the same run
written as a bag without and with /bridge/monitor/status, the ratios to the baseline, the
overhead per sample and per message, the bag size, and bridge-report's time on the bag. Not a
test (no assertions); the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")


def main() -> None:
    from bridge_bringup.sim_bag import run_to_bag
    from bridge_monitor import report_cli
    from bridge_plant.bridge import load_bridge
    from bridge_plant.simulator import run_simulation

    p = argparse.ArgumentParser()
    p.add_argument("--duration", type=float, default=600.0)
    p.add_argument("--rate", type=float, default=200.0)
    p.add_argument("--sensor", default="acceleration")
    p.add_argument("--wind", type=float, default=40.0)
    p.add_argument("--bridge", default="flexible")
    a = p.parse_args()
    b = load_bridge(a.bridge)
    kw = {"sensor": a.sensor, "seed": 1, "rate_hz": a.rate}
    n = int(round(a.duration * a.rate)) + 1
    print(
        f"{a.bridge}, {a.sensor}, {a.duration:g} s at {a.rate:g} Hz = {n} samples; "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    t0 = time.perf_counter()
    run_simulation(b, a.wind, a.duration, engine="step", **kw)
    base = time.perf_counter() - t0
    print(f"{'in-process run (step engine)':42s} {base:8.2f} s   1.00x")
    with tempfile.TemporaryDirectory() as tmp:
        bag = None
        for label, period in (
            ("+ bag, no monitor status", 0.0),
            ("+ bag, monitor status every 1 s", 1.0),
        ):
            bag = Path(tmp) / f"bag{period:g}"
            t0 = time.perf_counter()
            _, rep = run_to_bag(b, a.wind, a.duration, bag, monitor_period_s=period, **kw)
            wall = time.perf_counter() - t0
            extra = wall - base
            print(
                f"{label:42s} {wall:8.2f} s {wall / base:6.2f}x   overhead "
                f"{1e6 * extra / n:6.0f} us/sample, {1e6 * extra / rep.message_count:5.1f} "
                f"us/message; {rep.message_count} messages, {rep.size_bytes / 1e6:.0f} MB"
            )
        t0 = time.perf_counter()
        report_cli.make_report(bag, str(Path(tmp) / "report"))
        wall = time.perf_counter() - t0
        print(f"{'bridge-report on the last bag':42s} {wall:8.2f} s {wall / base:6.2f}x")


if __name__ == "__main__":
    main()
