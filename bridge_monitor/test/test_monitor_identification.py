"""SSI-COV identification on known-truth synthetic records: accuracy and honest error bars.

Two modes at Bridge 2's w_g, w_f with known damping, driven by white or low-pass-coloured
noise, exact discretization (monitor_synthetic). 20 minutes at 200 Hz, decimated to 10 Hz:
frequencies within 2 %, damping ratios within 0.005 of the truth.
"""

from __future__ import annotations

import numpy as np
import pytest
from monitor_synthetic import modal_system, simulate

from bridge_monitor import identification as idf
from bridge_monitor import margins

F_B = 3.3653 / (2 * np.pi)
F_T = 5.6863 / (2 * np.pi)
SHAPES = np.array([[1.0, 0.1], [0.05, 1.0]])  # W, B theta channels: slightly mixed modes


def _record(zetas, seed, color_hz=None, duration_s=1200.0, fs=200.0):
    a, b, c = modal_system([F_B, F_T], zetas, SHAPES, color_hz=color_hz)
    return simulate(a, b, c, fs, duration_s, seed=seed)


def _identify(y, fs=200.0, **kw):
    yd = idf.Decimator(fs, idf.decimation_factor(fs, 10.0), y.shape[1]).process(y)
    cfg = idf.SSIConfig(expected_hz={"bending": F_B, "torsion": F_T}, **kw)
    return idf.identify(yd, fs / idf.decimation_factor(fs, 10.0), cfg)


@pytest.mark.parametrize(
    "zetas, color_hz, seed",
    [([0.02, 0.01], None, 11), ([0.03, 0.003], 0.3, 12), ([0.01, 0.02], 0.5, 13)],
)
def test_frequencies_and_damping_within_tolerance(zetas, color_hz, seed):
    res = _identify(_record(zetas, seed, color_hz))
    for kind, f, z in (("bending", F_B, zetas[0]), ("torsion", F_T, zetas[1])):
        m = res.modes[kind]
        assert abs(m.frequency_hz / f - 1) < 0.02, (kind, m)
        assert abs(m.damping_ratio - z) < 0.005, (kind, m)
        assert m.frequency_std_hz > 0 and m.damping_ratio_std > 0
    # the quartic's roots are the identified poles; its margins are stable ones
    assert res.polynomial is not None
    roots = np.sort_complex(np.roots(res.polynomial)[np.roots(res.polynomial).imag > 0])
    want = np.sort_complex(np.array([res.modes["bending"].pole, res.modes["torsion"].pole]))
    np.testing.assert_allclose(roots, want, rtol=1e-8)
    assert res.zw_margin > 0 and res.hurwitz_margin > 0
    assert res.zw_margin == pytest.approx(margins.routh_term_quartic(res.polynomial), rel=1e-9)


def test_jackknife_std_is_an_honest_error_bar():
    # over independent records the error / reported std should be O(1), not >> 1
    zetas = [0.02, 0.01]
    z_err, z_std = [], []
    for seed in range(20, 28):
        m = _identify(_record(zetas, seed, duration_s=600.0))
        z_err.append(m.modes["torsion"].damping_ratio - zetas[1])
        z_std.append(m.modes["torsion"].damping_ratio_std)
    ratio = np.sqrt(np.mean(np.square(z_err))) / np.sqrt(np.mean(np.square(z_std)))
    assert 0.4 < ratio < 2.5, ratio


def test_decimator_streaming_equals_one_shot():
    rng = np.random.default_rng(4)
    x = rng.standard_normal((2003, 2)) + 5.0
    one = idf.Decimator(200.0, 20, 2).process(x)
    d = idf.Decimator(200.0, 20, 2)
    parts = []
    for lo, hi in [(0, 1), (1, 17), (17, 400), (400, 401), (401, 2003)]:
        parts.append(d.process(x[lo:hi]))
    np.testing.assert_allclose(np.vstack(parts), one, rtol=0, atol=1e-12)
    assert one.shape[0] == (2003 + 19) // 20
    # steady-state start: a constant input passes unchanged
    np.testing.assert_allclose(idf.Decimator(200.0, 20, 1).process(np.full(500, 3.0)), 3.0)


def test_deck_channels_separate_bending_and_torsion():
    zl = np.array([1.0, 0.5])
    zr = np.array([1.0, -0.5])
    y = idf.deck_channels(zl, zr)
    np.testing.assert_allclose(y, [[1.0, 0.0], [0.0, 1.0]])


def test_no_mode_reported_when_there_is_none():
    # pure torsion record: no bending pole near the expected frequency is reported as found
    a, b, c = modal_system([F_T], [0.01], np.array([[0.0], [1.0]]))
    y = simulate(a, b, c, 200.0, 600.0, seed=5)
    y = y + 1e-9 * np.random.default_rng(6).standard_normal(y.shape)
    res = _identify(np.column_stack([y[:, 0], y[:, 1]]))
    assert "torsion" in res.modes
    assert "bending" not in res.modes
    assert res.polynomial is None and res.zw_margin is None


def test_streaming_identifier_matches_batch_identify():
    y = _record([0.02, 0.01], 7, duration_s=700.0)
    cfg = idf.SSIConfig(expected_hz={"bending": F_B, "torsion": F_T})
    st = idf.StreamingIdentifier(200.0, cfg, window_s=600.0, target_fs_hz=10.0)
    assert st.update() is None
    for k in range(0, y.shape[0], 200):  # 1 s blocks, as the node would feed them
        st.add(k / 200.0, y[k : k + 200])
    r1 = st.update()
    yd = idf.Decimator(200.0, 20, 2).process(y)[-6000:]
    r2 = idf.identify(yd, 10.0, cfg)
    assert r1 is not None
    assert r1.modes["torsion"].frequency_hz == pytest.approx(r2.modes["torsion"].frequency_hz)
    assert r1.zw_margin == pytest.approx(r2.zw_margin)


@pytest.mark.parametrize("zeta", [0.03, 0.005])
def test_damping_crb_closed_form_equals_whittle_information(zeta):
    # I = T/(4 pi) int (d ln S / d zeta)^2 dw over the real line, S = 1/|D(w)|^2
    from scipy import integrate

    wn, t = 2 * np.pi * F_B, 1200.0

    def dlns(w):
        d = wn**2 - w**2 + 2j * zeta * wn * w
        return -2.0 * np.real(2j * wn * w / d)

    pts = [wn * (1 - 5 * zeta), wn, wn * (1 + 5 * zeta)]
    half, _ = integrate.quad(lambda w: dlns(w) ** 2, 0.0, 20 * wn, points=pts, limit=400)
    info = t / (4 * np.pi) * 2 * half  # the integrand is even in w
    assert idf.damping_ratio_crb_std(F_B, zeta, t) == pytest.approx(info**-0.5, rel=0.03)


def test_ssi_damping_error_is_near_the_cramer_rao_bound():
    # known-truth records: the RMS damping error over independent 20-minute records lies
    # between the bound (no estimator is better) and twice it
    zetas = [0.03, 0.005]
    err = {0: [], 1: []}
    for seed in range(40, 52):
        res = _identify(_record(zetas, seed))
        for k, kind in enumerate(("bending", "torsion")):
            err[k].append(res.modes[kind].damping_ratio - zetas[k])
    for k, f in ((0, F_B), (1, F_T)):
        rms = float(np.sqrt(np.mean(np.square(err[k]))))
        crb = idf.damping_ratio_crb_std(f, zetas[k], 1200.0)
        assert 0.6 * crb < rms < 2.0 * crb, (k, rms, crb)


@pytest.mark.parametrize("n, rows, blocks", [(700, 30, 10), (301, 7, 4), (40, 2, 1)])
def test_hankel_block_sums_equal_the_definition(n, rows, blocks):
    # block (r, c) of block b: the sum over t in b of y_{t+1+r} y_{t-c}^T, written out
    y = np.random.default_rng(n).standard_normal((n, 2))
    sums, counts = idf.hankel_block_sums(y, rows, blocks)
    nt = n - 2 * rows + 1
    edges = np.linspace(0, nt, blocks + 1).round().astype(int)
    assert list(counts) == list(np.diff(edges))
    for b in range(blocks):
        want = np.zeros((2 * rows, 2 * rows))
        for t in range(rows - 1 + edges[b], rows - 1 + edges[b + 1]):
            f = np.concatenate([y[t + 1 + r] for r in range(rows)])
            p = np.concatenate([y[t - c] for c in range(rows)])
            want += np.outer(f, p)
        np.testing.assert_allclose(sums[b], want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_a_stack_of_hankel_matrices_gives_each_ones_poles_exactly():
    y = _record([0.02, 0.01], 5, duration_s=300.0)[::20]
    sums, counts = idf.hankel_block_sums(y - y.mean(axis=0), 30, 3)
    stack = sums / counts[:, None, None]
    together = idf.ssi_poles_many(stack, 2, 10.0, (12, 20, 32))
    for k in range(3):
        alone = idf.ssi_poles_many(stack[k : k + 1], 2, 10.0, (12, 20, 32))
        for a, b in zip(together, alone, strict=True):
            assert a.valid[k].sum() >= a.order // 2 - 2  # poles, not just noise
            for name in ("poles", "valid", "shapes", "strength"):
                np.testing.assert_array_equal(getattr(a, name)[k], getattr(b, name)[0])


def test_the_order_statistics_round_as_numpy_does():
    rng = np.random.default_rng(3)
    for n in range(1, 12):
        for _ in range(200):
            x = np.round(rng.standard_normal(n) * rng.choice([1e-3, 1.0]) + 0.9, 6)
            s = sorted(x.tolist())
            assert idf._median_sorted(s) == np.median(x)
            assert idf._quantile_sorted(s, 0.25) == np.percentile(x, 25)
            assert idf._quantile_sorted(s, 0.75) == np.percentile(x, 75)


def test_orders_and_settings_outside_the_model_are_left_out_not_crashed_on():
    y = _record([0.02, 0.01], 6, duration_s=600.0)[::20]
    base = _identify_decimated(y)
    # (i - 1) l = 58 is the highest order the shift invariance allows at 30 block rows
    edge = _identify_decimated(y, orders=(20, 24, 58, 59, 60))
    assert set(edge.modes) == set(base.modes) == {"bending", "torsion"}
    assert all(m.n_orders <= 3 for m in edge.modes.values())
    # no positive expected frequency, or no band: that kind is not found
    odd = idf.identify(y, 10.0, idf.SSIConfig(expected_hz={"bending": 0.0, "torsion": F_T}))
    assert set(odd.modes) == {"torsion"} and odd.polynomial is None
    none = _identify_decimated(y, rel_tol=-1.0)
    assert none.modes == {}


def _identify_decimated(y, **kw):
    return idf.identify(y, 10.0, idf.SSIConfig(expected_hz={"bending": F_B, "torsion": F_T}, **kw))
