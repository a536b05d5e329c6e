"""The deployed-realtime benchmark's figures after start-up
(tests/benchmarks/bench_deployed_realtime.py): a plant's cumulative histogram and missed ticks
of the last status minus those of the status STEADY_AFTER_S in. Fast; no graph is started."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent / "benchmarks"))
import bench_deployed_realtime as bench  # noqa: E402

from bridge_plant.command_age import BIN_EDGES_MS, HISTOGRAM_KEY, N_BINS  # noqa: E402


def status(counts: list[int], missed: int) -> dict[str, str]:
    return {HISTOGRAM_KEY: ",".join(str(n) for n in counts), "missed_steps": str(missed)}


def test_after_start_leaves_out_the_first_seconds() -> None:
    s = int(1e9)
    series = [
        (0, status([0, 5, 0, 2], 40)),  # start-up: slow commands, missed ticks
        (5 * s, status([0, 9, 0, 3], 60)),
        (10 * s, status([0, 20, 1, 3], 61)),  # the first status 10 s in
        (30 * s, status([0, 70, 4, 3], 62)),
    ]
    counts, missed = bench.after_start(series, 10.0) or (np.zeros(0), -1)
    assert counts.tolist() == [0, 50, 3] + [0] * (N_BINS - 3) and missed == 1
    assert bench.top_bin(counts) == (BIN_EDGES_MS[1], BIN_EDGES_MS[2])  # bin 2: [edge 1, 2)


def test_after_start_of_a_short_run_is_none() -> None:
    assert bench.after_start([(0, status([1], 0)), (int(5e9), status([2], 0))], 10.0) is None
    assert bench.after_start([], 10.0) is None


def percentiles(p99_ms: float) -> dict[str, str]:
    return {
        "command_age_p50_ms": "1.0",
        "command_age_p99_ms": str(p99_ms),
        "command_age_max_ms": "9.0",
    }


def test_window_p99s_are_end_to_end_windows_after_start() -> None:
    s = int(1e9)
    # a status a second, p99 = its second; after 10 s, each 10 s window ends at 20, 30, 40 s
    series = [(t * s, percentiles(float(t))) for t in range(0, 45)]
    assert bench.window_p99s(series, 10.0) == [20.0, 30.0, 40.0]
    assert bench.window_p99s(series[:19], 10.0) == []  # no window wholly after start-up
    late = [(0, percentiles(1.0)), (25 * s - 500_000, percentiles(3.0))]
    assert bench.window_p99s(late, 10.0) == [3.0]  # half a millisecond early counts
