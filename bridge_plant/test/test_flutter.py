"""Characteristic polynomial, printed expansions, Routh-Hurwitz, flutter iteration, eq 135."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bridge_controller.servo import servo_transfer
from bridge_plant.aero import FlutterDerivatives, aero_coefficients
from bridge_plant.bridge import load_bridge
from bridge_plant.flutter import (
    characteristic_polynomial,
    flutter,
    hurwitz_determinants,
    poles,
    printed_coefficients,
    rho_coefficients,
    routh_hurwitz_stable,
    servo_gains,
    stability_map,
)

SENSORS = ("displacement", "velocity", "acceleration")


@pytest.fixture(scope="module")
def b1():
    return load_bridge("sitka")


@pytest.fixture(scope="module")
def b2():
    return load_bridge("flexible")


@pytest.fixture(scope="module")
def coupled(b1):
    """Sitka with non-zero H2*, H3*, A1*, A3* so that every coupling term is exercised."""
    ur = (0.0, 10.0)
    rows = ((0.0, 0.3, 0.2, 0, 0.1, -0.15, 0.05, 0), (-2.4, 0.5, 0.4, 0, 0.2, 0.45, 0.1, 0))
    return dataclasses.replace(b1, flutter_derivatives=FlutterDerivatives(ur, rows))


def _q_direct(b, u, s, sensor, eps, tau):
    """D(s) (R1+s)^2 evaluated from eqs 40-44 as rational functions (no expansion)."""
    ae = aero_coefficients(b, u, b.omega_f_radps)
    r1, r0 = servo_gains(b, sensor, eps, tau)
    G = servo_transfer(s, r1, r0, sensor) if sensor != "none" else 0.0
    q11 = s**2 + (2 * b.zeta_g * b.omega_g_radps - ae.H1) * s + b.omega_g_radps**2 + b.gamma_g * G
    q22 = (
        s**2
        + (2 * b.zeta_f * b.omega_f_radps - ae.A2) * s
        + b.omega_f_radps**2
        - ae.A3
        + b.gamma_f * G
    )
    d = q11 * q22 - (-(ae.H2 * s + ae.H3)) * (-ae.A1 * s)
    return d * (r1 + s) ** 2 if sensor != "none" else d


@pytest.mark.parametrize("sensor", ("none", *SENSORS))
def test_product_polynomial_equals_eq44(coupled, sensor) -> None:
    rng = np.random.default_rng(3)
    c = characteristic_polynomial(coupled, 40.0, sensor, 0.7, 2.5)
    assert c.size == (5 if sensor == "none" else 7) and c[0] == 1.0
    for s in rng.normal(size=5) + 1j * rng.normal(scale=8, size=5):
        assert np.polyval(c, s) == pytest.approx(_q_direct(coupled, 40.0, s, sensor, 0.7, 2.5))


def test_printed_expansions_47_to_51(coupled) -> None:
    """Eqs 47-51 as printed agree with the product, except acceleration a3 (recorded)."""
    for sensor in ("none", *SENSORS):
        for u, eps, tau in ((20.0, 0.4, 3.0), (55.0, 1.3, -0.7)):
            prod = characteristic_polynomial(coupled, u, sensor, eps, tau)
            printed = printed_coefficients(coupled, u, sensor, eps, tau)
            diff = ~np.isclose(printed, prod, rtol=1e-12, atol=0.0)
            if sensor == "acceleration":
                # Printed a3 = rho3 + R1(2 rho2 + R1 + D23) + D33: the R1 multiplies 1, where
                # the algebra has R1 * rho1 (as in a4's "R1 rho2"). Only a3 is wrong.
                assert list(np.nonzero(diff)[0]) == [3]
                ae = aero_coefficients(coupled, u, coupled.omega_f_radps)
                p1 = rho_coefficients(coupled, ae.H1, ae.H2, ae.H3, ae.A1, ae.A2, ae.A3)[0]
                r1, _ = servo_gains(coupled, sensor, eps, tau)
                assert printed[3] - r1**2 + r1**2 * p1 == pytest.approx(prod[3], rel=1e-12)
            else:
                assert not diff.any(), (sensor, u, eps, tau)


def test_printed_n1_n2_eqs_71_to_73_against_servo_algebra() -> None:
    """n1 + j n2 = R1 R0 L(jw)/(R1 + jw): eq 71 right; eq 72 n1 and eq 73 n2 misprinted."""
    r1, r0 = 0.8, 1.7
    w = np.array([0.3, 2.0, 9.0])
    den = r1**2 + w**2
    printed = {
        "acceleration": (-r0 * r1**2 * w**2 / den, r0 * r1 * w**3 / den),
        "velocity": (-r0 * r1 * w**2 / den, r0 * r1**2 * w / den),
        "displacement": (r0 * r1**2 / den, r0 * r1**2 * w / den),
    }
    algebra = {s: servo_transfer(1j * w, r1, r0, s) for s in printed}
    assert np.allclose(algebra["acceleration"].real, printed["acceleration"][0])
    assert np.allclose(algebra["acceleration"].imag, printed["acceleration"][1])
    # Eq 72: n2 right, n1's sign wrong (the servo algebra: +R02 R1 w^2/(R1^2 + w^2)).
    assert np.allclose(algebra["velocity"].imag, printed["velocity"][1])
    assert np.allclose(algebra["velocity"].real, -printed["velocity"][0])
    # Eq 73: n1 right, n2 wrong (the servo algebra: -R01 R1 w/(R1^2 + w^2)).
    assert np.allclose(algebra["displacement"].real, printed["displacement"][0])
    assert not np.allclose(algebra["displacement"].imag, printed["displacement"][1])
    assert np.allclose(algebra["displacement"].imag, -r0 * r1 * w / den)


def test_hurwitz_determinants_and_stability() -> None:
    # Quartic: T3 = p1 p2 p3 - p1^2 p4 - p3^2 (eq 60).
    p = np.array([1.0, 0.7, 30.0, 9.0, 150.0])
    t = hurwitz_determinants(p)
    assert t[0] == pytest.approx(0.7)
    assert t[1] == pytest.approx(0.7 * 30.0 - 9.0)
    assert t[2] == pytest.approx(0.7 * 30 * 9 - 0.7**2 * 150 - 9.0**2)
    assert routh_hurwitz_stable(p) == bool(np.all(np.roots(p).real < 0))
    unstable = np.poly([-1.0, -2.0, 0.1 + 3j, 0.1 - 3j, -0.5 + 1j, -0.5 - 1j]).real
    assert not routh_hurwitz_stable(unstable)
    assert hurwitz_determinants(unstable)[-1] < 0


def test_last_hurwitz_determinant_changes_sign_at_flutter(b1) -> None:
    r = flutter(b1, "velocity", 0.5, 0.3)
    w = r.flutter_frequency_radps
    below = characteristic_polynomial(b1, r.flutter_speed_mps * 0.99, "velocity", 0.5, 0.3, w)
    above = characteristic_polynomial(b1, r.flutter_speed_mps * 1.01, "velocity", 0.5, 0.3, w)
    assert hurwitz_determinants(below)[-1] > 0 > hurwitz_determinants(above)[-1]
    at = np.roots(characteristic_polynomial(b1, r.flutter_speed_mps, "velocity", 0.5, 0.3, w))
    crossing = at[np.argmax(at.real)]
    assert abs(crossing.real) < 1e-6 and abs(crossing.imag) == pytest.approx(w, rel=1e-6)


@pytest.mark.parametrize(("name", "u_f"), (("sitka", 69.52), ("flexible", 46.02)))
def test_uncontrolled_flutter_speed_and_frequency(name, u_f) -> None:
    b = load_bridge(name)
    r = flutter(b)
    assert r.converged and r.within_data and r.stable_without_wind
    assert r.flutter_speed_mps == pytest.approx(u_f, abs=0.05)
    assert r.flutter_frequency_radps == pytest.approx(b.omega_f_radps, rel=1e-6)
    assert 2 <= r.iterations <= 10


def test_poles_without_aerodynamics_are_the_structural_modes(b1) -> None:
    zero = FlutterDerivatives((0.0, 10.0), ((0.0,) * 8, (0.0,) * 8))
    b = dataclasses.replace(b1, flutter_derivatives=zero)
    r = poles(b, 30.0)
    expect = []
    for w, z in ((b.omega_g_radps, b.zeta_g), (b.omega_f_radps, b.zeta_f)):
        expect += [complex(-z * w, s * w * np.sqrt(1 - z**2)) for s in (1, -1)]
    assert np.allclose(np.sort_complex(r), np.sort_complex(np.array(expect)))
    # With control the degree is 6 and the extra roots belong to the servo.
    assert poles(b, 30.0, "acceleration", 0.1, 10.0).size == 6


@pytest.mark.parametrize(
    ("sensor", "taus"),
    (
        ("acceleration", (0.0, 0.01, 0.02, 0.04, 0.06)),
        ("velocity", (0.0, 0.05, 0.1, 0.2, 0.3, 0.5)),
    ),
)
def test_flutter_speed_rises_with_tau(b1, b2, sensor, taus) -> None:
    for b in (b1, b2):
        res = [flutter(b, sensor, 0.5, t) for t in taus]
        speeds = [r.flutter_speed_mps for r in res]
        assert all(r.converged for r in res)
        assert all(s2 > s1 for s1, s2 in zip(speeds, speeds[1:], strict=False)), speeds
        freqs = [r.flutter_frequency_radps for r in res]
        if sensor == "acceleration":  # chapter VII: w_f* falls below w_f ...
            assert all(f2 < f1 for f1, f2 in zip(freqs, freqs[1:], strict=False)), freqs
        else:  # ... and rises above it with the velocity sensor
            assert all(f2 > f1 for f1, f2 in zip(freqs, freqs[1:], strict=False)), freqs


def test_beyond_data_is_reported(b1) -> None:
    r = flutter(b1, "acceleration", 0.5, 0.1)
    assert r.flutter_speed_mps is not None and r.reduced_velocity > 10
    assert not r.within_data and "beyond the data" in r.message
    none = flutter(b1, "acceleration", 0.1, 10.0)
    assert none.flutter_speed_mps is None and "no flutter up to" in none.message


@pytest.mark.parametrize("u", (0.0, 30.0))
def test_signs_of_eq_135(b1, b2, u) -> None:
    """Right-sign gains are stable, clearly wrong-sign gains are not.

    Recorded: close to tau = 0 the structural (and, with wind, H1's aerodynamic) damping
    tolerates a small wrong-sign gain (e.g. displacement tau = 2 at eps = 0.1, u = 30 m/s is
    stable), so eq 135 is a practical rule, checked here at |tau| >= 5. Bridge 2's
    displacement region is also bounded below (tau = -5 softens w_g^2 below zero).
    """
    eps = np.array([0.1, 0.5, 1.0, 2.0])
    for b in (b1, b2):
        for sensor in SENSORS:
            good = (-0.5, -0.05) if sensor == "displacement" else (0.05, 0.5, 2.0, 10.0)
            bad = (5.0, 10.0) if sensor == "displacement" else (-5.0, -15.0)
            assert stability_map(b, sensor, eps, np.array(good), u).all(), (b.name, sensor)
            assert not stability_map(b, sensor, eps, np.array(bad), u).any(), (b.name, sensor)
            # A negative loop gain eps makes the servo itself unstable.
            assert not stability_map(b, sensor, np.array([-0.3]), np.array(good), u).any()


def test_gains_outside_eq135_report_instability_without_wind(b2) -> None:
    r = flutter(b2, "displacement", 1.0, -15.0)
    assert r.flutter_speed_mps == 0.0 and not r.stable_without_wind
