"""Cost of the monitor's closed-loop identification: one update per second on a 600 s window.

A 650 s record of Bridge 2 at 40 m/s under the main job's law with the default dither (in
process, typical sensor noise) feeds a ClosedLoopIdentifier as MonitorCore does: each second,
`add` of that second's samples (per-period DFTs at the dither lines), then `update` (the fit of
both modes over the window's whole periods; it refits only when a period is complete, so the
maximum is the refit). Prints the median, maximum and mean per update (ms) and the mean share
of one core at 1 Hz, for dither periods of 50 s and 100 s, beside the
output-only SSI update measured in the same run (bridge_monitor.identification, 600 s window,
the monitor's settings). A measurement, not a test. Run:

    source ros_ws/activate
    python bridge_monitor/benchmarks/bench_closed_loop.py
"""

from __future__ import annotations

import argparse
import os
import time

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np

from bridge_controller.params import dither_parameters
from bridge_graph.contract import CABLES
from bridge_monitor.closed_loop_id import ClosedLoopIdentifier
from bridge_monitor.identification import SSIConfig, StreamingIdentifier, deck_channels
from bridge_monitor.sim_experiment import controlled_record
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz

RATE_HZ = 100.0


def time_closed_loop(rec, hz, window_s: float, n_updates: int) -> np.ndarray:
    ident = ClosedLoopIdentifier(CABLES, RATE_HZ, window_s, hz)
    ident.set_dither(rec.dither)
    per_s = int(RATE_HZ)
    n_fill = int(window_s * RATE_HZ)
    ident.add_many(rec.t_s[:n_fill], rec.rams_m[:n_fill], rec.anchorage_m[:n_fill])
    out = []
    for k in range(n_updates):
        lo = n_fill + k * per_s
        t0 = time.perf_counter()
        for j in range(lo, lo + per_s):  # sample by sample, as the monitor feeds it
            ident.add(float(rec.t_s[j]), rec.rams_m[j], rec.anchorage_m[j])
        ident.update()
        out.append(time.perf_counter() - t0)
    return np.array(out)


def time_output_only(rec, hz, window_s: float, n_updates: int) -> np.ndarray:
    ident = StreamingIdentifier(
        RATE_HZ, SSIConfig(expected_hz=dict(hz)), window_s=window_s, target_fs_hz=10.0
    )
    y = deck_channels(rec.anchorage_m[:, 0], rec.anchorage_m[:, 1])
    n_fill = int(window_s * RATE_HZ)
    ident.add(float(rec.t_s[0]), y[:n_fill])
    out = []
    for k in range(n_updates):
        lo = n_fill + k * int(RATE_HZ)
        t0 = time.perf_counter()
        ident.add(float(rec.t_s[lo]), y[lo : lo + int(RATE_HZ)])
        ident.update()
        out.append(time.perf_counter() - t0)
    return np.array(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--updates", type=int, default=120, help="updates timed per case")
    p.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (0: keep)")
    args = p.parse_args()
    b = load_bridge("flexible")
    hz = mode_frequencies_hz(b)
    print(f"load average at start: {os.getloadavg()[0]:.1f}")
    rows = []
    for period in (50.0, 100.0):
        d = dither_parameters(hz["bending"], hz["torsion"], period_s=period)
        rec = controlled_record(
            b, 40.0, 600.0 + args.updates + 5, "acceleration", 0.1, 10.0, seed=1, dither=d
        )
        rows.append(
            (f"closed loop, {period:.0f} s period", time_closed_loop(rec, hz, 600.0, args.updates))
        )
        if period == 50.0:
            rows.append(
                ("output-only SSI (same record)", time_output_only(rec, hz, 600.0, args.updates))
            )
    print(
        f"{'update (600 s window, 100 Hz)':34} {'median ms':>9} {'max ms':>7} "
        f"{'mean ms':>7} {'% core at 1 Hz':>14}"
    )
    for label, t in rows:
        print(
            f"{label:34} {1e3 * np.median(t):9.1f} {1e3 * np.max(t):7.1f} "
            f"{1e3 * np.mean(t):7.2f} {100 * np.mean(t):14.2f}"
        )
    print(f"load average at end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
