"""Flutter-derivative table and eq-35 coefficients."""

from __future__ import annotations

import math

import pytest

from bridge_plant.aero import FlutterDerivatives, aero_coefficients, reduced_velocity
from bridge_plant.bridge import load_bridge


def test_interpolation_and_beyond_data_flag() -> None:
    rows = tuple((i, 0, 0, 0, 0, 2 * i, 0, 0) for i in (0.0, 1.0, 3.0))
    t = FlutterDerivatives((0.0, 2.0, 4.0), rows)
    v = t.at(3.0)
    assert pytest.approx(2.0) == v.H1 and pytest.approx(4.0) == v.A2 and v.within_data
    beyond = t.at(6.0)
    assert not beyond.within_data
    assert pytest.approx(5.0) == beyond.H1  # end segment continued linearly, and flagged
    assert not t.at(-1.0).within_data
    with pytest.raises(ValueError, match="strictly increasing"):
        FlutterDerivatives((0.0, 0.0), ((0,) * 8, (0,) * 8))
    with pytest.raises(ValueError, match="finite"):
        t.at(math.nan)


def test_packaged_table_matches_its_stated_formulas() -> None:
    fd = load_bridge("sitka").flutter_derivatives
    assert fd.ur_min == 0.0 and fd.ur_max == 10.0
    for ur in (0.3, 2.5, 4.449, 7.77, 10.0):
        v = fd.at(ur)
        assert pytest.approx(-1.5 * ur / (2 * math.pi), abs=2e-6) == v.H1
        assert pytest.approx(0.05989 * (ur - 2.5), abs=2e-6) == v.A2
        assert v.H2 == v.H3 == v.A1 == v.A3 == 0.0


def test_a2_star_at_thesis_flutter_point_is_torsional_flutter_value() -> None:
    b = load_bridge("sitka")
    ur = reduced_velocity(69.52, b.width_m, b.omega_f_radps)
    assert ur == pytest.approx(4.449, abs=1e-3)
    assert pytest.approx(b.torsional_flutter_a2_star(), rel=1e-3) == b.flutter_derivatives.at(ur).A2


def test_eq35_coefficients() -> None:
    b = load_bridge("sitka")
    u, w = 30.0, 8.0
    c = aero_coefficients(b, u, w)
    ur = 2 * math.pi * u / (b.width_m * w)
    d = b.flutter_derivatives.at(ur)
    rho, B = b.air_density_kgpm3, b.width_m
    assert c.reduced_velocity == pytest.approx(ur)
    assert pytest.approx(rho * B**2 * w * d.H1 / b.mass_per_length_kgpm) == c.H1
    assert pytest.approx(rho * B**4 * w * d.A2 / b.inertia_per_length_kgm) == c.A2
    assert c.H2 == c.H3 == c.A1 == c.A3 == 0.0
    assert c.within_data
    # Quasi-steady H1: H1 = -rho B u dC_L/dpsi / m, independent of w*.
    assert pytest.approx(-rho * B * u * 1.5 / b.mass_per_length_kgpm, rel=1e-5) == c.H1
    assert not aero_coefficients(b, 200.0, w).within_data
    with pytest.raises(ValueError):
        aero_coefficients(b, 10.0, 0.0)
