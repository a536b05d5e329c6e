"""Flutter-speed prediction from the decay-rate trend, and its explicit "no prediction"."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_monitor.prediction import FlutterPredictor, fit_zero_crossing


def _beta(u, uf=46.0, beta0=0.12):
    """A decay rate linear in wind speed, zero at uf (1/s)."""
    return beta0 * (1 - u / uf)


def test_exact_line_gives_exact_zero():
    u = np.array([20.0, 25.0, 30.0, 35.0])
    fit = fit_zero_crossing(u, _beta(u), np.full(4, 0.01))
    assert fit.x0 == pytest.approx(46.0, rel=1e-12)
    # no scatter: the std comes from the stated errors alone (delta method), and scales with them
    fit2 = fit_zero_crossing(u, _beta(u), np.full(4, 0.02))
    assert fit.x0_std > 0 and fit2.x0_std == pytest.approx(2 * fit.x0_std, rel=1e-9)


def test_noisy_points_give_calibrated_prediction():
    # over many storms the error / reported std is about standard normal
    rng = np.random.default_rng(0)
    z = []
    for _ in range(400):
        u = np.linspace(20, 40, 6)
        sig = np.full(6, 0.008)
        p = FlutterPredictor(min_spacing_s=1.0)
        for k, uk in enumerate(u):
            p.add(float(k), float(uk), float(_beta(uk) + sig[k] * rng.standard_normal()), 0.008)
        r = p.predict()
        if r.available:
            z.append((r.speed_mps - 46.0) / r.speed_std_mps)
    z = np.array(z)
    assert z.size > 300
    assert abs(np.median(z)) < 0.2
    assert 0.7 < np.std(np.clip(z, -5, 5)) < 1.4


def test_no_prediction_reasons():
    p = FlutterPredictor(min_spacing_s=600.0)
    assert not p.predict().available
    assert p.predict().reason.startswith("need")
    # overlapping windows are kept but not fitted together: the fit anchors at the newest
    assert p.add(600.0, 20.0, _beta(20.0), 0.005)
    assert p.add(900.0, 21.0, _beta(21.0), 0.005)
    assert p.n_points == 1
    assert not p.add(900.0, 21.0, _beta(21.0), 0.005)  # not newer than the last
    for k, u in enumerate((21.0, 21.5, 22.0)):
        p.add(1200.0 + 600 * k, u, _beta(u), 0.005)
    assert p.predict().reason == "wind range too narrow"
    # flat damping: no trend toward flutter
    q = FlutterPredictor(min_spacing_s=1.0)
    for k, u in enumerate((20.0, 25.0, 30.0, 35.0)):
        q.add(float(k), u, 0.1, 0.005)
    assert q.predict().reason == "damping not falling with wind"
    # slow fall: zero far beyond the observed winds
    r = FlutterPredictor(min_spacing_s=1.0)
    for k, u in enumerate((20.0, 25.0, 30.0, 35.0)):
        r.add(float(k), u, _beta(u, uf=200.0), 1e-4)
    assert r.predict().reason == "extrapolation too far"
    # large error bars: too uncertain (even though the points lie on the line)
    s = FlutterPredictor(min_spacing_s=1.0, min_slope_sigmas=0.0)
    for k, u in enumerate((20.0, 24.0, 28.0, 32.0)):
        s.add(float(k), u, _beta(u), 0.03)
    assert s.predict().reason == "prediction too uncertain"
    s2 = FlutterPredictor(min_spacing_s=1.0, min_slope_sigmas=0.0)
    for k, u in enumerate((20.0, 24.0, 28.0, 32.0)):
        s2.add(float(k), u, _beta(u), 0.003)
    assert s2.predict().speed_mps == pytest.approx(46.0)


def test_non_finite_points_are_refused():
    p = FlutterPredictor()
    assert not p.add(0.0, 20.0, float("nan"), 0.01)
    assert not p.add(0.0, 20.0, 0.1, float("nan"))
    assert p.n_points == 0


def test_fit_uses_non_overlapping_windows_back_from_the_newest():
    # results every 60 s of 600 s windows: the fitted points are the newest window and those
    # ending 600 s or more before the previous fitted one, so every update uses the newest data
    p = FlutterPredictor(min_spacing_s=600.0)
    for k in range(40):
        t = 300.0 + 60.0 * k
        u = 20.0 + 0.01 * t
        p.add(t, u, _beta(u), 0.002)
        pts = p.points()
        assert pts[-1, 0] == t
        assert np.all(np.diff(pts[:, 0]) >= 600.0)
        # no window that could be added without overlapping was left out
        assert pts[0, 0] < 300.0 + 600.0
    assert p.n_points == 4  # 2640, 2040, 1440, 840
    np.testing.assert_allclose(p.points()[:, 0], [840.0, 1440.0, 2040.0, 2640.0])
    assert p.predict().speed_mps == pytest.approx(46.0)


def test_trend_decay_rate_at_a_wind_is_the_line_and_its_std():
    # four independent windows on an exact line: the line's value anywhere, and its std is the
    # delta method's, smallest near the points' weighted mean wind
    p = FlutterPredictor(min_spacing_s=1.0)
    for k, u in enumerate((20.0, 26.0, 32.0, 38.0)):
        p.add(float(k), u, _beta(u), 0.01)
    r = p.predict()
    for u in (30.0, 46.0, 50.0):
        b, s = r.decay_rate_at(u)
        assert b == pytest.approx(_beta(u), abs=1e-12)
        va, cab, vb = r.cov
        assert s == pytest.approx(np.sqrt(va + u * u * vb + 2 * u * cab), rel=1e-12)
    assert r.decay_rate_at(29.0)[1] < r.decay_rate_at(46.0)[1] < r.decay_rate_at(50.0)[1]
    # near the data the line is surer than one window (0.01)
    assert r.decay_rate_at(29.0)[1] < 0.01
    assert FlutterPredictor().predict().decay_rate_at(30.0) is None
    h = p.history()
    assert h.shape == (4, 4) and h[-1, 1] == 38.0 and h[-1, 2] == pytest.approx(_beta(38.0))
