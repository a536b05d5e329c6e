"""Buffeting spectra: eq 86 closed form, variances of eq 92, conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from bridge_plant.bridge import load_bridge
from bridge_plant.wind import (
    admittance_sq,
    buffeting_psd,
    joint_acceptance_sq,
    point_load_psd_plus,
    reference_wind_mps,
    su_plus,
    sw_plus,
)


@pytest.fixture(scope="module")
def bridge():
    return load_bridge("sitka")


def test_reference_wind_power_law(bridge) -> None:
    u1 = reference_wind_mps(bridge, 45.0)
    assert pytest.approx(u1 * (bridge.deck_height_m / 10.0) ** (1 / 7)) == 45.0


def test_gust_variances(bridge) -> None:
    u = 45.0
    u1 = reference_wind_mps(bridge, u)
    K = bridge.surface_drag_k
    var_u = integrate.quad(lambda w: su_plus(bridge, u, w), 0, np.inf, limit=200)[0]
    var_w = integrate.quad(lambda w: sw_plus(bridge, u, w), 0, np.inf, limit=200)[0]
    # von Karman with K1 = 0.4751 ~ 4/sqrt(70.8): variance 6 K u1^2 (to the 4-digit K1).
    assert var_u == pytest.approx(6 * K * u1**2, rel=2e-3)
    assert var_w == pytest.approx(1.5 * K * u1**2, rel=1e-6)


def test_joint_acceptance_closed_form_against_double_integral(bridge) -> None:
    u = 30.0
    l_span = bridge.span_m
    k = math.pi / l_span
    for w in (0.5, 3.0, 20.0):
        lam = 7.0 * w / (2 * math.pi * u)

        def inner(x1, lam=lam):
            f = lambda x2: math.sin(k * x2) * math.exp(-lam * abs(x1 - x2))  # noqa: E731
            return integrate.quad(f, 0, l_span, points=[x1], limit=200)[0] * math.sin(k * x1)

        num = integrate.quad(inner, 0, l_span, limit=200)[0]
        assert joint_acceptance_sq(bridge, u, w) == pytest.approx(num, rel=1e-9)
    assert joint_acceptance_sq(bridge, u, 0.0) == pytest.approx((2 * l_span / math.pi) ** 2)


def test_admittance_limits(bridge) -> None:
    g = admittance_sq(bridge, 30.0, np.array([0.0, 1e-9, 1e-3, 1.0, 1e3]))
    assert g[0] == pytest.approx(1.0) and g[1] == pytest.approx(1.0)
    assert np.all(np.diff(g) < 0) and np.all(g > 0)
    x = 7.0 * 1.0 / (2 * math.pi * 30.0) * bridge.width_m
    assert g[3] == pytest.approx(2 * (x - 1 + math.exp(-x)) / x**2)


def test_buffeting_psd_is_even_two_sided_and_scales(bridge) -> None:
    w = np.array([-3.0, -0.5, 0.0, 0.5, 3.0])
    sff, smm = buffeting_psd(bridge, 45.0, w)
    assert np.allclose(sff, sff[::-1]) and np.allclose(smm, smm[::-1])
    sf_plus, sm_plus = point_load_psd_plus(bridge, 45.0, w)
    assert np.allclose(sff, 0.5 * sf_plus * joint_acceptance_sq(bridge, 45.0, w))
    # L0 = 0, psi = 0: the lift comes from the vertical gusts alone.
    rho, B = bridge.air_density_kgpm3, bridge.width_m
    expect = (rho * 45.0 * B * 1.5) ** 2 * admittance_sq(bridge, 45.0, w) * sw_plus(bridge, 45.0, w)
    assert np.allclose(sf_plus, expect)
    assert np.all(smm > 0)
    z1, z2 = buffeting_psd(bridge, 0.0, w)
    assert not z1.any() and not z2.any()
