"""MonitorCore: status fields and diagnostic levels from inputs, without ROS."""

from __future__ import annotations

import math

import numpy as np
import pytest
from monitor_synthetic import modal_system, simulate

from bridge_graph.contract import CABLES, NS_PER_S, stamp_to_s
from bridge_monitor.monitor_core import ERROR, OK, STALE, WARN, MonitorConfig, MonitorCore
from bridge_monitor.power import power_summary

F_B, F_T = 3.3653 / (2 * np.pi), 5.6863 / (2 * np.pi)
FS = 20.0


@pytest.fixture(scope="module")
def fed():
    a, b, c = modal_system([F_B, F_T], [0.02, 0.01], np.eye(2))
    wy = 0.01 * simulate(a, b, c, FS, 400.0, seed=3)
    n = wy.shape[0]
    t = (np.arange(n) + 1) / FS
    zl, zr = wy[:, 0] + 0.5 * wy[:, 1], wy[:, 0] - 0.5 * wy[:, 1]
    rng = np.random.default_rng(4)
    wind = 30.0 + rng.standard_normal(n)
    tension = 2.77e6 + 1e5 * rng.standard_normal((n, 4))
    vel = 1e-3 * rng.standard_normal((n, 4))
    cfg = MonitorConfig(
        expected_hz={"bending": F_B, "torsion": F_T},
        deck_rate_hz=FS,
        window_s=300.0,
        identify_period_s=50.0,
    )
    core = MonitorCore(cfg)
    for k in range(n):
        core.add_wind(t[k], wind[k])
        for j, cab in enumerate(CABLES):
            core.add_anchorage(cab, t[k], tension[k, j], False)
        core.add_deck(t[k], zl[k], zr[k])
        for j, cab in enumerate(CABLES):
            core.add_command(cab, t[k], vel[k, j])
    return core, t, zl, zr, wind, tension, vel


def test_status_matches_batch_statistics(fed):
    core, t, zl, zr, wind, tension, vel = fed
    st = core.status()
    sel = t > t[-1] - 300.0
    assert st["sigma_z_left_m"] == pytest.approx(zl[sel].std(), rel=1e-9)
    assert st["sigma_z_right_m"] == pytest.approx(zr[sel].std(), rel=1e-9)
    assert st["mean_wind_mps"] == pytest.approx(wind[sel].mean(), rel=1e-9)
    ps = power_summary(tension[sel], vel[sel])
    assert st["total_mean_power_w"] == pytest.approx(ps.total_mean_w, rel=1e-6)
    np.testing.assert_allclose(st["tendon_peak_power_w"], ps.peak_w, rtol=1e-12)
    assert st["window_filled_s"] == pytest.approx(300.0)
    assert st["mode_names"] == ["bending", "torsion"]
    assert st["mode_frequency_hz"][1] == pytest.approx(F_T, rel=0.02)
    assert len(st["polynomial_coefficients"]) == 5
    assert st["zw_margin"] > 0 and st["hurwitz_margin"] > 0
    # the jackknife's stds, the same in the control-lost view while no tendon is active
    assert 0 < st["zw_margin_std"] < math.inf and 0 < st["hurwitz_margin_std"] < math.inf
    assert st["control_lost_hurwitz_margin"] == st["hurwitz_margin"]
    assert st["control_lost_hurwitz_margin_std"] == st["hurwitz_margin_std"]
    assert st["prediction_valid"] is False and math.isnan(st["predicted_flutter_speed_mps"])


def test_diagnostics_levels(fed):
    core = fed[0]
    d = {x.name: x for x in core.diagnostics()}
    assert d["inputs"].level == OK
    assert d["deck motion"].level == OK
    assert d["stays"].level == OK
    assert d["flutter margin"].level == OK and "no prediction" in d["flutter margin"].message
    # stale: the clock moved on without new samples
    d = {x.name: x for x in core.diagnostics(now_s=fed[1][-1] + 10.0)}
    assert d["inputs"].level == STALE


def test_slack_sigma_and_missing_inputs():
    cfg = MonitorConfig(
        expected_hz={"bending": F_B, "torsion": F_T},
        deck_rate_hz=FS,
        window_s=10.0,
        sigma_z_warn_m=0.1,
        sigma_z_error_m=0.5,
    )
    core = MonitorCore(cfg)
    d = {x.name: x for x in core.diagnostics()}
    assert d["inputs"].level == STALE and d["flutter margin"].level == STALE
    for k in range(200):
        t = k / FS
        core.add_deck(t, 0.3 * np.sin(k), -0.3 * np.sin(k))
        core.add_wind(t, 20.0)
        for cab in CABLES:
            core.add_anchorage(cab, t, 1e6, slack=(cab == "a_left" and k == 150))
    d = {x.name: x for x in core.diagnostics()}
    assert d["deck motion"].level == WARN
    assert d["stays"].level == WARN and "a_left" in d["stays"].message  # slack earlier
    assert d["inputs"].level == OK and "command" in d["inputs"].message  # inactive tendons
    core.add_anchorage("b_right", 200 / FS, 1e6, slack=True)
    d = {x.name: x for x in core.diagnostics()}
    assert d["stays"].level == ERROR
    assert core.status()["level"] == ERROR


def test_config_validation():
    with pytest.raises(ValueError, match="sigma_z"):
        MonitorConfig(
            expected_hz={"bending": 1.0}, sigma_z_warn_m=1.0, sigma_z_error_m=0.5
        ).validate()


def test_a_sample_stamped_before_what_was_applied_is_dropped_and_counted():
    """A stale or repeated stamp on any input (later than the reorder lag allows) is dropped
    and counted in `late`, where applying it raised inside the node's callback ("time went
    backwards" from the deck, wind or power windows); the statuses are those of the stream
    without it."""
    from bridge_monitor.monitor_core import StampOrderedFeed

    cfg = MonitorConfig(
        expected_hz={"bending": F_B, "torsion": F_T}, deck_rate_hz=FS, window_s=20.0
    )
    rng = np.random.default_rng(3)
    t_ns = [(k + 1) * 50_000_000 for k in range(200)]  # 20 Hz, 10 s

    def group(k: int) -> list[tuple[str, int, tuple[float, ...], str | None]]:
        g: list[tuple[str, int, tuple[float, ...], str | None]] = [
            ("wind", t_ns[k], (30.0 + rng.standard_normal(),), None),
            ("deck", t_ns[k], (0.01 * rng.standard_normal(), 0.01 * rng.standard_normal()), None),
        ]
        g += [("anchorage", t_ns[k], (2.7e6, False), c) for c in CABLES]
        g += [("command", t_ns[k], (1e-3 * rng.standard_normal(),), c) for c in CABLES]
        return g

    stream = [s for k in range(len(t_ns)) for s in group(k)]
    stale = [s for s in stream if s[1] == t_ns[40]]  # every input again, 8 s later

    def run(samples):
        feed = StampOrderedFeed(MonitorCore(cfg), 1.0, reorder_lag_s=0.2)
        out = []
        for kind, stamp, values, cable in samples:
            out += feed.add(kind, stamp, values, cable)
        return out + feed.flush(), feed.late

    reference, late0 = run(stream)
    cut = 10 * 160
    got, late1 = run(stream[:cut] + stale + stream[cut:])
    assert late0 == 0 and late1 == len(stale) == 10
    assert [s[0] for s in got] == [s[0] for s in reference] and len(got) == 10
    for (_, a), (_, b) in zip(got, reference, strict=True):
        assert a.keys() == b.keys()
        assert all(a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]) for k in a)  # NaN alike


def test_stamp_ordered_feed_is_independent_of_arrival_order():
    """Samples of a stamp arriving in any order (skew < reorder lag) give the same statuses,
    equal to the core fed in stamp order and read at each new publish period."""
    from bridge_monitor.monitor_core import StampOrderedFeed

    cfg = MonitorConfig(
        expected_hz={"bending": F_B, "torsion": F_T},
        deck_rate_hz=FS,
        window_s=130.0,
        identify_period_s=20.0,
    )  # 1200 decimated samples
    rng = np.random.default_rng(7)
    a, b, c = modal_system([F_B, F_T], [0.02, 0.01], np.eye(2))
    wy = 0.01 * simulate(a, b, c, FS, 150.0, seed=5)
    n = wy.shape[0]
    t_ns = [(k + 1) * 50_000_000 for k in range(n)]  # 20 Hz
    samples = []
    for k in range(n):
        zl, zr = wy[k, 0] + 0.5 * wy[k, 1], wy[k, 0] - 0.5 * wy[k, 1]
        samples.append(("wind", t_ns[k], (30.0 + rng.standard_normal(),), None))
        for cab in CABLES:
            samples.append(
                ("anchorage", t_ns[k], (2.7e6 + 1e4 * rng.standard_normal(), False), cab)
            )
        samples.append(("deck", t_ns[k], (zl, zr), None))
        for cab in CABLES:
            samples.append(("command", t_ns[k], (1e-3 * rng.standard_normal(),), cab))
    # reference: the core fed in stamp order (ranked), status at each new 1 s period
    ref_core, ref = MonitorCore(cfg), []
    rank = {"anchorage": 0, "deck": 1, "wind": 2, "command": 3}
    for k in range(n):
        group = sorted(
            (s for s in samples[10 * k : 10 * k + 10]),
            key=lambda s: (rank[s[0]], CABLES.index(s[3]) if s[3] else -1),
        )
        for kind, ts, vals, cab in group:
            getattr(ref_core, f"add_{kind}")(*((cab,) if cab else ()), stamp_to_s(ts), *vals)
        if k and t_ns[k] // (5 * NS_PER_S) > t_ns[k - 1] // (5 * NS_PER_S):
            ref.append((t_ns[k], ref_core.status()))

    def run(order):
        feed = StampOrderedFeed(MonitorCore(cfg), 5.0, reorder_lag_s=0.2)
        out = []
        for i in order:
            out += feed.add(samples[i][0], samples[i][1], samples[i][2], samples[i][3])
        return out + feed.flush(), feed.late

    in_order, late0 = run(range(len(samples)))
    # shuffled within blocks of three stamps (skew up to 0.15 s < the 0.2 s lag)
    order = []
    for b in range(0, len(samples), 30):
        block = list(range(b, min(b + 30, len(samples))))
        rng.shuffle(block)
        order += block
    shuffled, late1 = run(order)
    assert late0 == late1 == 0
    assert len(in_order) == len(ref) == 30
    assert [s[0] for s in in_order] == [s[0] for s in ref]
    for (_, a), (_, b), (_, c) in zip(in_order, shuffled, ref, strict=True):
        assert a.keys() == c.keys()
        for key in a:
            np.testing.assert_equal(a[key], b[key], err_msg=key)
            np.testing.assert_equal(a[key], c[key], err_msg=key)
    last = in_order[-1][1]
    assert last["total_mean_power_w"] != 0.0 and last["sigma_z_left_m"] > 0.0
    assert last["mode_names"] and math.isfinite(last["hurwitz_margin"])  # identification ran


def _control_lost_core(window_zeta, window_std, trend_points, sigmas=2.0):
    """A core whose latest control-lost view has the given window torsion damping (with a
    negative margin) and a trend fitted through trend_points (U, decay rate 1/s, std), mean
    wind 48 m/s."""
    from bridge_monitor.control_margins import ControlView

    core = MonitorCore(
        MonitorConfig(
            expected_hz={"bending": F_B, "torsion": F_T}, control_lost_error_sigmas=sigmas
        )
    )
    core.add_wind(0.0, 48.0)
    for k, (u, beta, s) in enumerate(trend_points):
        core.ol_predictor.add(float(k), u, beta, s)
    core.ol_predictor.min_spacing_s = 1.0
    view = ControlView(source="test", lost_reason="ok")
    view.modes = {
        "bending": (0.54, 0.03, 0.01, 0.005),
        "torsion": (0.9, window_zeta, 0.01, window_std),
    }
    view.lost_hurwitz, view.lost_zw = -0.01, -0.001
    view.lost_prediction = core.ol_predictor.predict()
    core.control = view
    return next(d for d in core.diagnostics() if d.name == "control-lost margin")


def test_control_lost_error_threshold_and_the_trend_beside_it():
    # the window's -0.015 +- 0.007 (2.1 std below zero, margin negative): ERROR at the default
    # 2 std, naming the mean wind; WARN at 3 std
    line = [(u, 0.14 * (1 - u / 42.0), 0.004) for u in np.linspace(26.0, 47.0, 8)]
    d = _control_lost_core(-0.015, 0.007, line)
    assert d.level == ERROR and "48.0 m/s" in d.message
    assert _control_lost_core(-0.015, 0.007, line, sigmas=3.0).level == WARN
    # the trend's decay rate at the mean wind is shown (the line crosses zero at 42 m/s:
    # -0.020 at 48 m/s, std 0.0028 from the eight windows), but does not raise the ERROR
    d = _control_lost_core(-0.001, 0.007, line)
    assert d.level == WARN
    assert d.values["trend_decay_rate_per_s"] == "-0.02 +- 0.0028"
    assert "trend_decay_rate_per_s" not in _control_lost_core(-0.001, 0.007, []).values
    with pytest.raises(ValueError, match="control_lost_error_sigmas"):
        MonitorConfig(expected_hz={"bending": 1.0}, control_lost_error_sigmas=0.0).validate()


def _same(a, b) -> bool:
    """Equal, NaN equal to NaN, bit for bit (floats compared exactly)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return bool(a == b) and type(a) is type(b)


def test_add_samples_leaves_the_state_of_the_one_by_one_calls_bit_for_bit():
    """MonitorCore.add_samples (what bridge-sim --bag feeds) against the calls one by one in
    the simulator's order, in blocks of uneven sizes: every status field and diagnostic equal
    exactly, through window evictions, exact recomputations, identifications, slack samples
    and a tension without a load cell (NaN: no power)."""
    from bridge_monitor.monitor_core import SampleBlock

    a_, b_, c_ = modal_system([F_B, F_T], [0.02, 0.01], np.eye(2))
    fs, dur = 20.0, 300.0
    wy = 0.01 * simulate(a_, b_, c_, fs, dur, seed=5)
    n = wy.shape[0]
    rng = np.random.default_rng(6)
    t = np.arange(n) / fs
    z = np.column_stack([wy[:, 0] + 0.5 * wy[:, 1], wy[:, 0] - 0.5 * wy[:, 1]])
    block = SampleBlock(
        t_s=t,
        tension_n=2.77e6 + 1e5 * rng.standard_normal((n, 4)),
        slack=rng.random((n, 4)) < 0.002,
        displacement_m=1e-3 * rng.standard_normal((n, 4)),
        z_m=z,
        wind_mps=30.0 + rng.standard_normal(n),
        ram_velocity_mps=1e-3 * rng.standard_normal((n, 4)),
        ram_displacement_m=1e-3 * rng.standard_normal((n, 4)),
        mode=np.ones((n, 4), dtype=np.int64),
    )
    block.tension_n[1000:1100, 2] = math.nan
    cfg = dict(
        expected_hz={"bending": F_B, "torsion": F_T},
        deck_rate_hz=fs,
        window_s=170.0,
        identify_period_s=15.0,
    )
    one, bulk = MonitorCore(MonitorConfig(**cfg)), MonitorCore(MonitorConfig(**cfg))
    a = 0
    while a < n:
        b = min(n, a + int(rng.integers(1, 700)))
        for i in range(a, b):
            one._add_one(block, i)
        bulk.add_samples(block.rows(a, b))
        assert _same(one.status(), bulk.status()), (a, b)
        assert _same(
            [(d.name, d.level, d.message, d.values) for d in one.diagnostics()],
            [(d.name, d.level, d.message, d.values) for d in bulk.diagnostics()],
        )
        a = b
    assert one.result is not None and one.status()["mode_names"]  # it identified
