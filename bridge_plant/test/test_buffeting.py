"""Tests of the buffeting synthesis (bridge_plant.buffeting) against the analysis's spectra.

Statistical tolerances: for a zero-mean Gaussian process with two-sided PSD S(w) (per rad/s)
the sample variance over a record of length T has variance (2/T) int R(tau)^2 dtau =
(4 pi / T) int_-inf^inf S(w)^2 dw (Parseval), computed here from the target spectrum itself.
Checks use 4 standard deviations (a false alarm about once in 16 000 runs per check).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from bridge_plant.bridge import load_bridge
from bridge_plant.buffeting import BuffetingSynthesizer, channel_psd, target_variances
from bridge_plant.wind import WindSchedule, buffeting_psd

RATE = 20.0  # Hz: Nyquist 62.8 rad/s, above the deck modes (3.4 to 8.6 rad/s)
NAMES = ("F", "M", "u'", "w'")


def _var_of_var(bridge, u: float, T_s: float) -> np.ndarray:
    """Variance of the sample variance per channel: (4 pi / T) int S^2 dw (two-sided)."""
    w = np.linspace(0.0, math.pi * RATE, 200001)
    s = channel_psd(bridge, u, w)
    return 4.0 * math.pi / T_s * 2.0 * np.trapezoid(s**2, w, axis=1)


@pytest.mark.parametrize("name", ["sitka", "flexible"])
@pytest.mark.parametrize("u", [25.0, 45.0])
def test_filter_variance_equals_target_integral(name, u):
    """sum(h^2) of the FIR equals 2 int_0^Nyquist S dw of wind.buffeting_psd (0.2 %)."""
    b = load_bridge(name)
    syn = BuffetingSynthesizer(b, RATE, 0, u)
    np.testing.assert_allclose(
        syn.synthesized_variances(u), target_variances(b, u, RATE), rtol=2e-3
    )
    # the channels' spectra ARE the analysis's functions
    w = np.array([0.5, 5.0, 9.0])
    sff, smm = buffeting_psd(b, u, w)
    np.testing.assert_array_equal(channel_psd(b, u, w)[:2], np.vstack([sff, smm]))


@pytest.mark.parametrize("u", [25.0, 45.0])
def test_sample_variances_within_statistical_error(u):
    b = load_bridge("sitka")
    n = 2**19  # 26 214 s at 20 Hz
    syn = BuffetingSynthesizer(b, RATE, 11, u)
    x = syn.take_many(n)
    target = target_variances(b, u, RATE)
    sd = np.sqrt(_var_of_var(b, u, n / RATE))
    err = x.var(axis=0) - target
    for i, nm in enumerate(NAMES):
        rel, rsd = err[i] / target[i], sd[i] / target[i]
        assert abs(err[i]) < 4.0 * sd[i], f"{nm}: {rel:+.3%} vs sd {rsd:.3%}"
    # relative precision reached (so the test can fail): a few per cent at most
    assert np.all(sd / target < 0.05)


def test_welch_spectra_match_targets():
    """Welch estimates of F and M vs S_FF, S_MM in 16-bin groups over 0.2..40 rad/s."""
    b = load_bridge("flexible")
    u = 40.0
    n = 2**19
    x = BuffetingSynthesizer(b, RATE, 5, u).take_many(n)
    nper = 2048
    f_hz, p = scipy.signal.welch(x.T, fs=RATE, nperseg=nper, axis=-1)
    w = 2 * math.pi * f_hz
    s_two = p / (4.0 * math.pi)  # one-sided per Hz -> two-sided per rad/s
    target = channel_psd(b, u, w)
    band = np.flatnonzero((w > 0.2) & (w < 40.0))
    group = 16
    k_segments = n // nper  # non-overlapping count: conservative for 50 % overlap
    sd = 1.0 / math.sqrt(k_segments * group / 2.0)  # Hann neighbours are correlated
    for ch in range(4):
        ratios = s_two[ch, band] / target[ch, band]
        g = ratios[: ratios.size // group * group].reshape(-1, group).mean(axis=1)
        assert np.all(np.abs(g - 1.0) < 4.0 * sd), (NAMES[ch], g.min(), g.max(), sd)


def test_time_varying_wind_follows_local_spectrum():
    """Plateau 20 m/s, ramp, plateau 40 m/s: variances on each plateau match its target."""
    b = load_bridge("sitka")
    sched = WindSchedule((0.0, 6000.0, 6200.0), (20.0, 20.0, 40.0))
    syn = BuffetingSynthesizer(b, RATE, 2, sched)
    x = syn.take_many(int(13000 * RATE))
    for (t1, t2), u in (((300.0, 5800.0), 20.0), ((6500.0, 13000.0), 40.0)):
        seg = x[int(t1 * RATE) : int(t2 * RATE)]
        target = target_variances(b, u, RATE)
        sd = np.sqrt(_var_of_var(b, u, t2 - t1))
        assert np.all(np.abs(seg.var(axis=0) - target) < 4.0 * sd)
    # the 40 m/s loads are much larger than the 20 m/s ones: the change is real
    assert x[int(7000 * RATE) :, 0].var() > 4.0 * x[: int(5000 * RATE), 0].var()


def test_seeded_unbounded_and_independent_channels():
    b = load_bridge("sitka")
    a = BuffetingSynthesizer(b, RATE, 3, 45.0)
    c = BuffetingSynthesizer(b, RATE, 3, 45.0)
    d = BuffetingSynthesizer(b, RATE, 4, 45.0)
    rows = np.array([a.take() for _ in range(3000)])  # take() == take_many()
    np.testing.assert_array_equal(rows, c.take_many(3000))
    assert not np.allclose(rows, d.take_many(3000))
    # long records: no periodicity (a block-periodic synthesis would repeat exactly)
    x = a.take_many(200000)
    L = a.block
    assert not np.allclose(x[:L], x[L : 2 * L])
    # F and M are independent (S_FM = 0): correlation within its sampling error
    r = np.corrcoef(x[:, 0], x[:, 1])[0, 1]
    n_eff = x.shape[0] / (RATE * 5.0)  # correlation time of the loads a few seconds
    assert abs(r) < 4.0 / math.sqrt(n_eff)


def test_zero_wind_gives_zero_loads():
    b = load_bridge("sitka")
    syn = BuffetingSynthesizer(b, RATE, 1, 0.0)
    assert not np.any(syn.take_many(5000))
