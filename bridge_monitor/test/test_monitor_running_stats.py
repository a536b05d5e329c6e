"""Sliding-window statistics: equal to a batch computation to 1e-9 relative."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_monitor.running_stats import SlidingWindowStats, batch_window_stats


def _check_against_batch(t, x, window_s, checks, rtol=1e-9):
    st = SlidingWindowStats(window_s, x.shape[1])
    for k in range(t.size):
        st.add(t[k], x[k])
        if k in checks:
            m, s, n = batch_window_stats(t[: k + 1], x[: k + 1], t[k], window_s)
            assert st.count == n
            np.testing.assert_allclose(st.mean(), m, rtol=rtol, atol=0)
            np.testing.assert_allclose(st.std(), s, rtol=rtol, atol=0)


def test_long_record_with_large_mean_matches_batch():
    # 5 windows of 60 s at 200 Hz: every sample is evicted about 4 times over; the channels
    # carry large means (1e4 m, -3e3 m) with mm-scale motion and a slow drift of the mean.
    fs, window = 200.0, 60.0
    t = np.arange(int(300 * fs)) / fs
    rng = np.random.default_rng(0)
    x = np.column_stack(
        [
            1e4 + 1e-3 * rng.standard_normal(t.size),
            -3e3 + 0.01 * t + 1e-2 * np.sin(2 * np.pi * 0.9 * t),
            0.2 * rng.standard_normal(t.size),
        ]
    )
    checks = set(range(0, t.size, 997)) | {t.size - 1}
    _check_against_batch(t, x, window, checks)


def test_window_not_full_and_irregular_times():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.001, 0.02, 20000))
    x = 5.0 + rng.standard_normal((t.size, 2))
    _check_against_batch(t, x, 10.0, set(range(0, t.size, 331)))


def test_count_and_span_of_window():
    st = SlidingWindowStats(1.0, 1)
    for k in range(1000):
        st.add(k * 0.01, float(k))
    # window (8.99, 9.99]: samples 900..999
    assert st.count == 100
    assert st.mean()[0] == pytest.approx(949.5, rel=1e-12)
    assert st.span_s() == pytest.approx(0.99)


def test_rejects_time_going_backwards_and_nan():
    st = SlidingWindowStats(1.0, 1)
    st.add(1.0, 0.0)
    with pytest.raises(ValueError, match="backwards"):
        st.add(0.5, 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        st.add(2.0, float("nan"))


def test_empty_window_gives_nan():
    st = SlidingWindowStats(1.0, 2)
    assert np.all(np.isnan(st.mean())) and np.all(np.isnan(st.std()))


@pytest.mark.parametrize("window_s", [0.05, 0.5, 3.0])
def test_add_block_is_bit_for_bit_repeated_add(window_s):
    """add_block against add one by one, blocks of random sizes (0 to 700), repeated stamps,
    windows shorter and longer than a block: sums, shift, buffer and statistics equal
    exactly after every block (through evictions and exact recomputations)."""
    rng = np.random.default_rng(int(window_s * 100))
    one, bulk = SlidingWindowStats(window_s, 3, capacity=16), SlidingWindowStats(window_s, 3, 16)
    t = 0.0
    for _ in range(60):
        m = int(rng.integers(0, 700))
        ts = t + np.cumsum(rng.choice([0.005, 0.0, 0.01], m))
        t = ts[-1] if m else t
        x = 10.0 + rng.standard_normal((m, 3))
        for k in range(m):
            one.add(ts[k], x[k])
        bulk.add_block(ts, x)
        for name in ("_s1", "_s2", "_shift"):
            assert np.array_equal(getattr(one, name), getattr(bulk, name)), name
        assert (one.count, one._updates, one.t_last_s) == (bulk.count, bulk._updates, bulk.t_last_s)
        assert np.array_equal(one.values(), bulk.values())
        assert np.array_equal(one.std(), bulk.std(), equal_nan=True)


def test_add_block_refuses_what_add_refuses():
    s = SlidingWindowStats(1.0, 1)
    s.add(1.0, 0.0)
    with pytest.raises(ValueError, match="backwards"):
        s.add_block(np.array([0.5]), np.array([[1.0]]))
    with pytest.raises(ValueError, match="non-finite"):
        s.add_block(np.array([2.0]), np.array([[np.nan]]))
