"""Benchmark: cost of one monitor identification update (BENCHMARKS.md, "Monitor identification").

Window 600 s of midspan z_left, z_right at the plant's default 200 Hz (Bridge 2 simulated at
35 m/s when bridge_plant is importable, else a synthetic two-mode record). Prints, in ms per
update and as % of one core at a 1 Hz update rate:

- baseline: decimate the whole raw window from scratch, then identify (a naive update);
- streaming: feed 1 s of new samples to StreamingIdentifier (decimator state kept), then
  identify over the decimated ring buffer (what the monitor node does each second);
- its parts: Hankel block sums (the covariance step), one SVD + pole extraction over the
  orders, the whole jackknife (n_blocks + 1 SSI runs);
- running window statistics (sigma_Z, mean wind): cost per input sample and % of a core at
  200 Hz;
- MonitorCore's input path (what the node does per deck sample with its ten messages).

Goal: 1 Hz updates under 10 % of one core (< 100 ms per update).

BLAS threads: the matrices here are small (60 x 60); a multi-threaded OpenBLAS on a loaded
machine spends several times longer synchronizing threads than computing (measured here:
about 7x slower per update with the default thread count on 2 busy cores). The benchmark
therefore pins OPENBLAS_NUM_THREADS (and OMP/MKL) to --blas-threads (default 1) before numpy
is imported, and the monitor node should be started with OPENBLAS_NUM_THREADS=1. Run with
--blas-threads 0 to keep the environment's setting and compare. Run:

    PYTHONPATH=bridge_plant:bridge_controller:bridge_monitor python \\
        bridge_monitor/benchmarks/bench_identification.py [--repeat 20]
"""

from __future__ import annotations

import argparse
import os
import time

import blas_threads  # noqa: E402, F401  (pins BLAS threads before numpy is imported)
import numpy as np  # noqa: E402

from bridge_graph.contract import CABLES  # noqa: E402
from bridge_monitor import identification as idf  # noqa: E402
from bridge_monitor.monitor_core import MonitorConfig, MonitorCore  # noqa: E402
from bridge_monitor.running_stats import SlidingWindowStats  # noqa: E402

FS = 200.0
WINDOW_S = 600.0


def _record(duration_s: float) -> tuple[np.ndarray, dict[str, float], str]:
    try:
        from bridge_plant.bridge import load_bridge
        from bridge_plant.derived import mode_frequencies_hz
        from bridge_plant.modal import ROW_Z
        from bridge_plant.simulator import run_simulation

        b = load_bridge("flexible")
        _, rec = run_simulation(b, 35.0, duration_s, seed=7, rate_hz=FS, record=True)
        y = idf.deck_channels(*rec["y"][:, ROW_Z].T)
        exp = mode_frequencies_hz(b)
        return y, exp, "Bridge 2 simulated at 35 m/s"
    except ImportError:
        rng = np.random.default_rng(7)
        n = int(duration_s * FS)
        t = np.arange(n) / FS
        y = np.column_stack(
            [np.sin(2 * np.pi * 0.5356 * t), np.sin(2 * np.pi * 0.905 * t)]
        ) + 0.1 * rng.standard_normal((n, 2))
        return y, {"bending": 0.5356, "torsion": 0.905}, "synthetic sines + noise"


def _best(fn, repeat: int) -> float:
    """Median wall time of fn() in s over `repeat` runs (after one warm-up)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20, help="timed repetitions (median)")
    ap.add_argument(
        "--blas-threads", type=int, default=1, help="BLAS threads (0: keep the environment's)"
    )
    args = ap.parse_args()
    y, exp, what = _record(WINDOW_S + 60.0)
    cfg = idf.SSIConfig(expected_hz=exp)
    n_win = int(WINDOW_S * FS)
    raw_window = y[-n_win:]
    q = idf.decimation_factor(FS, 10.0)

    def baseline() -> None:
        yd = idf.Decimator(FS, q, 2).process(raw_window)
        idf.identify(yd, FS / q, cfg)

    st = idf.StreamingIdentifier(FS, cfg, window_s=WINDOW_S, target_fs_hz=10.0)
    st.add(0.0, y[:n_win])
    pos = [n_win]

    def streaming() -> None:
        k = pos[0] % (y.shape[0] - 200)
        st.add(k / FS, y[k : k + 200])
        pos[0] += 200
        st.update()

    yd = st.window_values()
    yd = yd - yd.mean(axis=0)

    def hankel() -> None:
        idf.hankel_block_sums(yd, cfg.block_rows, cfg.n_blocks)

    sums, counts = idf.hankel_block_sums(yd, cfg.block_rows, cfg.n_blocks)
    h = sums.sum(axis=0) / counts.sum()

    def one_ssi() -> None:
        idf._pick(idf.ssi_poles_many(h[None], 2, st.fs_hz, cfg.orders), cfg)

    def jackknife() -> None:
        idf.identify(yd, st.fs_hz, cfg)

    stats = SlidingWindowStats(WINDOW_S, 3)
    t_s = np.arange(n_win) / FS
    x3 = np.column_stack([raw_window, np.full(n_win, 35.0)])
    for k in range(n_win):
        stats.add(t_s[k], x3[k])
    n_add = 2000

    def stats_add() -> None:
        t1 = stats.t_last_s
        for k in range(n_add):
            stats.add(t1 + (k + 1) / FS, x3[k])
        stats.std()

    core = MonitorCore(
        MonitorConfig(expected_hz=exp, deck_rate_hz=FS, window_s=WINDOW_S, identify_period_s=1e9)
    )  # inputs only, no identification
    k_core = [0]

    def core_inputs() -> None:
        for _ in range(n_add):
            k = k_core[0]
            t = k / FS
            zl, zr = raw_window[k % n_win]
            core.add_wind(t, 35.0)
            for cab in CABLES:
                core.add_anchorage(cab, t, 2.77e6, False)
            core.add_deck(t, zl, zr)
            for cab in CABLES:
                core.add_command(cab, t, 1e-3)
            k_core[0] += 1

    t_base = _best(baseline, args.repeat)
    t_stream = _best(streaming, args.repeat)
    t_hank = _best(hankel, args.repeat)
    t_ssi = _best(one_ssi, args.repeat)
    t_jack = _best(jackknife, args.repeat)
    t_stats = _best(stats_add, max(3, args.repeat // 4)) / n_add
    t_core = _best(core_inputs, max(3, args.repeat // 4)) / n_add

    print(f"BLAS threads: {os.environ.get('OPENBLAS_NUM_THREADS', 'default')}")
    print(
        f"record: {what}; window {WINDOW_S:.0f} s at {FS:.0f} Hz -> {st.fs_hz:.0f} Hz "
        f"({yd.shape[0]} decimated samples, 2 channels), block rows {cfg.block_rows}, "
        f"orders {list(cfg.orders)}, jackknife blocks {cfg.n_blocks}"
    )
    print(
        f"baseline (decimate whole window + identify): {1e3 * t_base:8.2f} ms/update "
        f"= {100 * t_base:5.1f} % of a core at 1 Hz"
    )
    print(
        f"streaming update (1 s of input + identify):  {1e3 * t_stream:8.2f} ms/update "
        f"= {100 * t_stream:5.1f} % of a core at 1 Hz  ({t_base / t_stream:.2f}x faster)"
    )
    print(
        f"  Hankel block sums (covariances):           {1e3 * t_hank:8.2f} ms "
        f"({100 * t_hank / t_stream:4.1f} % of the update)"
    )
    print(f"  one SSI over all orders + pick:            {1e3 * t_ssi:8.2f} ms")
    print(f"  identify with jackknife ({cfg.n_blocks + 1} SSI runs):       {1e3 * t_jack:8.2f} ms")
    print(
        f"running statistics: {1e6 * t_stats:.2f} us/sample = {100 * t_stats * FS:.2f} % of "
        f"a core at {FS:.0f} Hz"
    )
    print(
        f"monitor inputs per deck sample (deck, wind, 4 anchorages, 4 commands): "
        f"{1e6 * t_core:.1f} us = {100 * t_core * FS:.2f} % of a core at {FS:.0f} Hz"
    )
    goal = "met" if t_stream < 0.1 else "NOT met"
    print(f"goal (1 Hz updates < 10 % of one core): {goal}")


if __name__ == "__main__":
    main()
