"""Flutter margins: ZW margin = Routh term of the quartic; normalized Hurwitz determinant."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_monitor import margins


def _quartic(b1, w1, b2, w2):
    return margins.characteristic_polynomial(np.array([-b1 + 1j * w1, -b2 + 1j * w2]))


def test_zw_margin_equals_routh_term_of_the_quartic():
    rng = np.random.default_rng(3)
    for _ in range(200):
        b1, b2 = rng.uniform(-0.3, 1.0, 2)
        if abs(b1 + b2) < 1e-3:
            continue
        w1, w2 = rng.uniform(0.5, 10.0, 2)
        f = margins.zw_margin(b1, w1, b2, w2)
        r = margins.routh_term_quartic(_quartic(b1, w1, b2, w2))
        assert f == pytest.approx(r, rel=1e-9, abs=1e-9 * (w1**4 + w2**4))


def test_zw_margin_is_t3_over_a3_squared():
    c = _quartic(0.05, 3.36, 0.06, 5.68)
    t = margins.hurwitz_determinants(c)
    assert margins.zw_margin(0.05, 3.36, 0.06, 5.68) == pytest.approx(t[2] / c[1] ** 2, rel=1e-9)


def test_zw_margin_vanishes_with_either_decay_rate_and_changes_sign():
    assert margins.zw_margin(0.05, 3.3, 0.0, 5.7) == pytest.approx(0.0, abs=1e-9)
    assert margins.zw_margin(0.0, 3.3, 0.05, 5.7) == pytest.approx(0.0, abs=1e-9)
    assert margins.zw_margin(0.05, 3.3, 0.01, 5.7) > 0
    assert margins.zw_margin(0.05, 3.3, -0.01, 5.7) < 0


def test_hurwitz_matrix_layout_matches_thesis_eq_60():
    r1, r2, r3, r4 = 0.4, 45.0, 6.0, 360.0
    h = margins.hurwitz_matrix(np.array([1.0, r1, r2, r3, r4]))
    t3 = np.linalg.det(np.array([[r1, 1, 0], [r3, r2, r1], [0, r4, r3]]))
    assert np.linalg.det(h[:3, :3]) == pytest.approx(t3, rel=1e-12)
    assert h[3, 3] == r4


def test_normalized_hurwitz_sign_follows_the_roots_and_is_scale_free():
    for beta_t in (0.02, 1e-4, -1e-4, -0.02):
        c = _quartic(0.1, 3.3, beta_t, 5.7)
        nh = margins.normalized_last_hurwitz(c)
        assert np.sign(nh) == np.sign(beta_t)
        assert margins.is_hurwitz_stable(c) == (beta_t > 0)
        # s -> 3 s scales root i by 3: coefficient k by 3**k; quotient unchanged
        c3 = c * 3.0 ** np.arange(5)
        assert margins.normalized_last_hurwitz(c3) == pytest.approx(nh, rel=1e-9)


def test_normalized_hurwitz_sextic_detects_the_crossing_pair():
    p = np.array([-0.2 + 3.0j, -0.3 + 6.0j, -4.0 + 0.0j])
    for beta in (0.01, -0.01):
        poles = np.array([-0.2 + 3.0j, -beta + 6.0j])
        c = np.real(np.poly(np.concatenate([poles, poles.conj(), [p[2].real, -5.0]])))
        assert np.sign(margins.normalized_last_hurwitz(c)) == np.sign(beta)


def test_modal_pole_roundtrip():
    p = margins.poles_from_modes(0.9, 0.01)
    f, z = margins.modal_from_pole(complex(p))
    assert f == pytest.approx(0.9) and z == pytest.approx(0.01)
