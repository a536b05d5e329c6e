"""The probe dither: lines, patterns, RMS, smooth start, limits and validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_controller.dither import DitherConfig, Multisine, band_lines, fade, gain_band
from bridge_controller.params import config_from_params
from bridge_controller.tendon import TendonController

CFG = DitherConfig(0.003, 0.006, 50.0, (0.48, 0.59), (0.85, 0.96), 10.0)


def test_lines_are_the_harmonics_inside_each_band() -> None:
    np.testing.assert_array_equal(band_lines(50.0, (0.48, 0.59)), np.arange(24, 30))
    m = Multisine(CFG, "a_left")
    np.testing.assert_allclose(m.freqs_hz[:6], np.arange(24, 30) / 50.0)


def test_patterns_and_rms_over_one_period() -> None:
    """Left and right rams share the bending multisine and have opposite torsion ones; each
    has the stated RMS over a whole period."""
    t = np.arange(0.0, 50.0, 0.01)
    left = np.array([Multisine(CFG, "a_left").value(x) for x in t])
    right = np.array([Multisine(CFG, "b_right").value(x) for x in t])
    bending, torsion = 0.5 * (left + right), 0.5 * (left - right)
    assert math.sqrt(np.mean(bending**2)) == pytest.approx(0.003, rel=1e-6)
    assert math.sqrt(np.mean(torsion**2)) == pytest.approx(0.006, rel=1e-6)
    np.testing.assert_allclose(left, [Multisine(CFG, "b_left").value(x) for x in t])


def test_gain_bands_add_their_lines_with_their_own_rms() -> None:
    """Each pattern's gain band adds the harmonics of its band at its own RMS, beside the
    resonance band; the bending and torsion gain bands may share lines (orthogonal patterns)."""
    cfg = DitherConfig(
        0.003,
        0.006,
        50.0,
        (0.48, 0.59),
        (0.85, 0.96),
        10.0,
        0.010,
        0.005,
        (0.97, 1.81),
        (0.97, 1.81),
    )
    t = np.arange(0.0, 50.0, 0.01)
    left = np.array([Multisine(cfg, "a_left").value(x) for x in t])
    right = np.array([Multisine(cfg, "a_right").value(x) for x in t])
    f = np.fft.rfftfreq(t.size, 0.01)
    for x, res, gain in (
        (0.5 * (left + right), (0.48, 0.59), 0.010),
        (0.5 * (left - right), (0.85, 0.96), 0.005),
    ):
        power = 2.0 * np.abs(np.fft.rfft(x) / t.size) ** 2  # mean square per line
        in_gain = (f > 0.97 - 1e-9) & (f < 1.81 + 1e-9)
        in_res = (f > res[0] - 1e-9) & (f < res[1] + 1e-9)
        assert math.sqrt(power[in_gain].sum()) == pytest.approx(gain, rel=1e-6)
        assert power[~(in_gain | in_res)].sum() < 1e-12 * power.sum()
    assert math.sqrt(np.mean((0.5 * (left + right)) ** 2)) == pytest.approx(
        math.hypot(0.003, 0.010), rel=1e-6
    )


def test_gain_band_lies_above_the_torsion_band_up_to_an_octave() -> None:
    lo, hi = gain_band((0.8507, 0.9593), 0.905)
    assert lo == pytest.approx(1.01 * 0.9593) and hi == pytest.approx(1.81)
    assert band_lines(50.0, (lo, hi))[0] / 50.0 > 0.9593


def test_interval_mean_and_velocity_agree_with_the_value() -> None:
    m = Multisine(CFG, "a_right")
    t, dt = 12.345, 0.01
    fine = np.linspace(t, t + dt, 2001)
    assert m.interval_mean(t, dt) == pytest.approx(np.mean([m.value(x) for x in fine]), rel=1e-6)
    assert m.velocity(t) == pytest.approx((m.value(t + 1e-6) - m.value(t - 1e-6)) / 2e-6, rel=1e-5)


def test_held_and_velocity_are_the_separate_calls_bit_for_bit() -> None:
    """The tendon's one call per sample gives exactly interval_mean (or value) and velocity."""
    m = Multisine(CFG, "b_right")
    assert m.freqs_hz.size > 0
    for t in (0.0, 0.37, 12.345, 1e3 + 0.005):
        assert m.held_and_velocity(t, 0.01) == (m.interval_mean(t, 0.01), m.velocity(t))
        assert m.held_and_velocity(t, None) == (m.value(t), m.velocity(t))
        assert m.held_and_velocity(t, 0.0) == (m.value(t), m.velocity(t))
    off = DitherConfig(
        bending_rms_m=0.0, torsion_rms_m=0.0, bending_gain_rms_m=0.0, torsion_gain_rms_m=0.0
    )
    assert Multisine(off, "a_left").held_and_velocity(1.0, 0.01) == (0.0, 0.0)


def test_fade_is_smooth_from_zero_to_one() -> None:
    assert fade(0.0, 10.0) == 0.0 and fade(10.0, 10.0) == 1.0
    assert fade(5.0, 10.0) == pytest.approx(0.5)
    assert fade(0.01, 10.0) < 1e-5  # zero slope at the start


@pytest.mark.parametrize(
    ("cfg", "text"),
    [
        (DitherConfig(-0.001, 0.0), "bending_rms_m"),
        (DitherConfig(0.001, 0.0, 10.0, (0.51, 0.55)), "no harmonic"),
        (DitherConfig(torsion_gain_rms_m=-0.001), "torsion_gain_rms_m"),
        (
            DitherConfig(0.0, 0.0, 10.0, bending_gain_rms_m=0.001, bending_gain_band_hz=(1.2, 1.1)),
            "bending gain band must",
        ),
    ],
)
def test_bad_settings_are_refused_naming_what_is_wrong(cfg, text) -> None:
    with pytest.raises(ValueError, match=text):
        cfg.validate()


def test_the_dither_rides_on_the_servo_and_stays_inside_the_limits() -> None:
    """With a zero input the command is the dither alone; a tight stroke clamps it and the
    dither field reports what was applied; the velocity limit holds between commands."""
    params = {
        "sensor": "acceleration",
        "eps": 0.3,
        "tau": 5.0,
        "t0_n": 0.0,
        "dither_bending_rms_m": 0.003,
        "dither_torsion_rms_m": 0.006,
        "dither_fade_s": 0.0,
        "dither_period_s": 50.0,
    }
    c = TendonController(config_from_params(params), "a_left")
    c.activate()
    cmds = [c.update(k * 0.01, 0.0, 0.0, 0.0) for k in range(3000)]
    s = np.array([x.ram_displacement_m for x in cmds[1:]])
    d = np.array([x.dither_m for x in cmds[1:]])
    np.testing.assert_allclose(s, d, atol=1e-12)
    assert 0.004 < np.std(d) < 0.009
    tight = TendonController(
        config_from_params({**params, "stroke_m": 0.005, "velocity_mps": 0.05}), "a_left"
    )
    tight.activate()
    cmds = [tight.update(k * 0.01, 0.0, 0.0, 0.0) for k in range(3000)]
    s = np.array([x.ram_displacement_m for x in cmds])
    assert np.max(np.abs(s)) <= 0.005 + 1e-12
    assert np.max(np.abs(np.diff(s))) <= 0.05 * 0.01 + 1e-12
    np.testing.assert_allclose(s, [x.dither_m for x in cmds], atol=1e-12)


def test_no_dither_while_inactive() -> None:
    params = {"dither_bending_rms_m": 0.003, "dither_torsion_rms_m": 0.006}
    c = TendonController(config_from_params(params), "a_left")
    cmds = [c.update(k * 0.01, 0.0, 0.0, 0.0) for k in range(200)]
    assert all(x.dither_m == 0.0 and x.ram_displacement_m == 0.0 for x in cmds)
