"""Control power -T dS/dt per tendon and total, in W and hp."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_graph.contract import WATTS_PER_HP, watts_to_hp
from bridge_monitor.power import PowerMonitor, power_summary


def test_hp_conversion_is_mechanical_horsepower():
    # 550 ft lbf/s with ft = 0.3048 m and lbf = 4.4482216152605 N
    assert pytest.approx(550 * 0.3048 * 4.4482216152605, rel=1e-8) == WATTS_PER_HP
    assert watts_to_hp(745.69987) == pytest.approx(1.0)  # the contract's constant, as published


def test_dead_load_term_averages_out_but_dominates_rms():
    # T = T0 + dT cos, dS/dt = v cos: mean power -dT v/2, RMS ~ T0 v / sqrt(2)
    fs, t_end = 200.0, 100.0
    t = np.arange(int(t_end * fs)) / fs
    w = 2 * np.pi * 0.9
    t0, dt_amp, v = 2.77e6, 1e5, 1e-3
    tension = (t0 + dt_amp * np.cos(w * t))[:, None] * np.ones(4)
    vel = (v * np.cos(w * t))[:, None] * np.ones(4)
    ps = power_summary(tension, vel)
    assert ps.mean_w == pytest.approx(np.full(4, -dt_amp * v / 2), rel=1e-3)
    assert ps.total_mean_w == pytest.approx(-4 * dt_amp * v / 2, rel=1e-3)
    assert ps.rms_w[0] == pytest.approx(t0 * v / np.sqrt(2), rel=2e-3)
    assert ps.peak_w[0] == pytest.approx((t0 + dt_amp) * v, rel=1e-3)
    assert ps.total_mean_hp == pytest.approx(ps.total_mean_w / WATTS_PER_HP)


def test_running_power_matches_batch_over_the_window():
    rng = np.random.default_rng(2)
    n, fs, window = 6000, 200.0, 10.0
    t = np.arange(n) / fs
    tension = 2.77e6 + 1e5 * rng.standard_normal((n, 4))
    vel = 1e-3 * rng.standard_normal((n, 4))
    pm = PowerMonitor(window, 4)
    for k in range(n):
        pm.add(t[k], tension[k], vel[k])
    sel = t > t[-1] - window
    ref = power_summary(tension[sel], vel[sel])
    got = pm.stats()
    assert got.count == ref.count
    np.testing.assert_allclose(got.mean_w, ref.mean_w, rtol=1e-9)
    np.testing.assert_allclose(got.rms_w, ref.rms_w, rtol=1e-9)
    np.testing.assert_allclose(got.peak_w, ref.peak_w, rtol=1e-12)
    assert got.total_mean_w == pytest.approx(ref.total_mean_w, rel=1e-9, abs=1e-9 * ref.total_rms_w)
    assert got.total_peak_w == pytest.approx(ref.total_peak_w, rel=1e-12)


def test_sign_positive_when_ram_pulls_against_tension():
    # shortening the stay side (dS/dt < 0) under tension: the ram delivers power
    ps = power_summary(np.full((10, 4), 1e6), np.full((10, 4), -1e-3))
    assert np.all(ps.mean_w > 0)


def test_add_block_is_bit_for_bit_repeated_add():
    """PowerMonitor.add_block (and SlidingMax.add_block) against add one by one: statistics
    and the peaks' queues equal exactly after every block."""
    from bridge_monitor.power import PowerMonitor

    rng = np.random.default_rng(2)
    for window_s in (0.1, 1.0, 5.0):
        one, bulk = PowerMonitor(window_s, 4), PowerMonitor(window_s, 4)
        t = 0.0
        for blk in range(30):
            m = int(rng.integers(1, 500))
            ts = t + np.cumsum(rng.choice([0.005, 0.01], m))
            t = ts[-1]
            tension = 1e6 + 1e4 * rng.standard_normal((m, 4))
            vel = 1e-3 * rng.standard_normal((m, 4))
            if blk % 7 == 0:
                vel[:, 1] = 0.0
            for k in range(m):
                one.add(ts[k], tension[k], vel[k])
            bulk.add_block(ts, tension, vel)
            a, b = one.stats(), bulk.stats()
            for name in ("mean_w", "rms_w", "peak_w"):
                assert np.array_equal(getattr(a, name), getattr(b, name)), name
            assert (a.total_mean_w, a.total_rms_w, a.total_peak_w, a.count) == (
                b.total_mean_w,
                b.total_rms_w,
                b.total_peak_w,
                b.count,
            )
            assert [list(p._q) for p in one._peaks] == [list(p._q) for p in bulk._peaks]
