"""Frequency-domain response: integrator accuracy, sigma_Z, control power."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from bridge_graph.contract import WATTS_PER_HP
from bridge_plant.bridge import load_bridge
from bridge_plant.flutter import flutter, poles
from bridge_plant.response import (
    cable_transfer,
    integrate_spectrum,
    response,
    transfer_matrix,
)
from bridge_plant.wind import buffeting_psd

FIG15 = (("acceleration", 0.1, 10.0), ("velocity", 0.5, 8.0), ("displacement", 1.0, -15.0))
FIG17 = (("acceleration", 0.1, 10.0), ("velocity", 0.4, 3.64), ("displacement", 1.0, -2.8))


@pytest.fixture(scope="module")
def b1():
    return load_bridge("sitka")


@pytest.fixture(scope="module")
def b2():
    return load_bridge("flexible")


@pytest.mark.parametrize("zeta", (0.05, 1e-3, 1e-5))
def test_integrator_against_sdof_closed_form(zeta) -> None:
    """int_0^inf S0 |H|^2 dw = pi S0 / (4 zeta wn^3 M^2), H = 1/(M(wn^2 - w^2 + 2j zeta wn w))."""
    wn, m, s0 = 5.7, 3.0e5, 2.0e6
    p = complex(-zeta * wn, wn * math.sqrt(1 - zeta**2))

    def f(w):
        return s0 / np.abs(m * (wn**2 - w**2 + 2j * zeta * wn * w)) ** 2

    exact = math.pi * s0 / (4 * zeta * wn**3 * m**2)
    assert integrate_spectrum(f, np.array([p, p.conjugate()])) == pytest.approx(exact, rel=1e-7)


def test_integration_converges_near_flutter(b2) -> None:
    """At 99.9 % of the flutter speed (torsional damping ratio ~2e-5) the grid has converged."""
    u = 0.999 * flutter(b2).flutter_speed_mps
    zeta_min = min(-p.real / abs(p) for p in poles(b2, u))
    assert zeta_min < 3e-5
    coarse = response(b2, u, order=8, refine=1.0)
    fine = response(b2, u, order=16, refine=3.0)
    assert coarse.sigma_z_m == pytest.approx(fine.sigma_z_m, rel=1e-6)
    assert coarse.sigma_theta_rad == pytest.approx(fine.sigma_theta_rad, rel=1e-6)
    # An independent adaptive quadrature of the torsional spectrum agrees.
    wf = b2.omega_f_radps

    def s_ff(w):
        H = transfer_matrix(b2, u, np.atleast_1d(w))
        sff, smm = buffeting_psd(b2, u, np.atleast_1d(w))
        return float((np.abs(H[:, 1, 0]) ** 2 * sff + np.abs(H[:, 1, 1]) ** 2 * smm)[0])

    pts = sorted({abs(p.imag) for p in poles(b2, u) if abs(p.imag) > 0})
    width = max(abs(p.real) for p in poles(b2, u) if abs(abs(p.imag) - wf) < 0.1)
    pieces = [(0, wf - 50 * width), (wf - 50 * width, wf + 50 * width), (wf + 50 * width, 200)]
    ref = sum(
        integrate.quad(
            s_ff,
            a,
            b,
            points=[x for x in pts if a < x < b] or None,
            limit=500,
            epsabs=0,
            epsrel=1e-10,
        )[0]
        for a, b in pieces
    )
    ref_sigma = math.sqrt(2 * ref) * math.sin(math.pi / 2)
    assert fine.sigma_theta_rad == pytest.approx(ref_sigma, rel=1e-4)


def test_transfer_matrix_inverts_eq61(b1) -> None:
    w = np.array([0.5, 5.0, 8.589, 20.0])
    H = transfer_matrix(b1, 40.0, w, "velocity", 0.5, 0.3)
    ct = cable_transfer(b1, 40.0, w, "velocity", 0.5, 0.3)
    assert np.allclose(ct["H"], H)
    # Anchorage a_left vs b_left: same mode-1 amplitude sin(pi/3) = sin(2 pi/3).
    assert np.allclose(ct["nu"][:, 0], ct["nu"][:, 2])
    assert np.allclose(ct["ram"], ct["servo"][:, None, None] * ct["nu"])
    # Uncontrolled and H2* = H3* = A1* = 0: H12 = H21 = 0 (eq 136).
    H0 = transfer_matrix(b1, 40.0, w)
    assert np.allclose(H0[:, 0, 1], 0) and np.allclose(H0[:, 1, 0], 0)


def test_bridge2_responds_more_than_bridge1_at_45(b1, b2) -> None:
    r1, r2 = response(b1, 45.0), response(b2, 45.0)
    assert r1.stable and r2.stable
    assert r2.sigma_z_m > 3 * r1.sigma_z_m
    # S_gf = 0 uncontrolled: both sides alike (eq 138).
    assert r1.sigma_z1_m == pytest.approx(r1.sigma_z2_m, rel=1e-12)
    assert r1.mean_power_w == 0.0 and r1.rms_power_w == 0.0


@pytest.mark.parametrize("name", ("sitka", "flexible"))
def test_control_lowers_sigma_z_and_costs_little_power(name) -> None:
    b = load_bridge(name)
    base = response(b, 45.0).sigma_z_m
    gains = FIG15 if name == "sitka" else FIG17
    for sensor, eps, tau in gains:
        r = response(b, 45.0, sensor, eps, tau)
        assert r.stable
        # Mean power: eq 132 and the Gaussian moment of -T dS/dt agree; positive and small.
        assert r.mean_power_w == pytest.approx(r.mean_power_check_w, rel=1e-9)
        assert 0.0 < r.mean_power_w < 20 * WATTS_PER_HP
        # The instantaneous power is dominated by T0 dS/dt and dwarfs the mean.
        assert r.rms_power_w > 5 * r.mean_power_w
        assert r.quadratic_variance_fraction < 0.5
        assert r.peak_power_w > r.rms_power_w
        if sensor == "displacement" and name == "sitka":
            # Recorded: tau = -15 relaxes the stays so much that w_g^2 + Gamma_g R01 falls
            # from 25.8 to 4.1 (rad/s)^2 and bending grows; the thesis's figure 15 was lost.
            assert r.sigma_z_m > base
        else:
            assert r.sigma_z_m < base, (sensor, eps, tau)


def test_rms_power_t0_term_closed_form(b1) -> None:
    """Var of -T0 sum dS/dt = 12 T0^2 int |jw G|^2 S_gg dw for mode 1 (4 sin^2(pi/3) = 3)."""
    r = response(b1, 45.0, "acceleration", 0.1, 10.0)
    b = b1
    w = np.linspace(1e-4, 60, 400001)
    ct = cable_transfer(b, 45.0, w, "acceleration", 0.1, 10.0)
    sff, smm = buffeting_psd(b, 45.0, w)
    H = ct["H"]
    s_gg = np.abs(H[:, 0, 0]) ** 2 * sff + np.abs(H[:, 0, 1]) ** 2 * smm
    var_lin = 2 * integrate.trapezoid(
        12 * b.dead_load_tension_n**2 * np.abs(1j * w * ct["servo"]) ** 2 * s_gg, w
    )
    expect = math.sqrt(var_lin / (1 - r.quadratic_variance_fraction) + r.mean_power_w**2)
    assert r.rms_power_w == pytest.approx(expect, rel=2e-3)


def test_station_and_above_flutter(b1) -> None:
    mid = response(b1, 30.0)
    quarter = response(b1, 30.0, x_m=b1.span_m / 4)
    assert quarter.sigma_z_m == pytest.approx(mid.sigma_z_m * math.sin(math.pi / 4), rel=1e-12)
    above = response(b1, 75.0)
    assert not above.stable and math.isnan(above.sigma_z_m)
    with pytest.raises(ValueError):
        response(b1, 30.0, x_m=-1.0)


def test_modal_psd_integrates_to_the_response_variances(b1) -> None:
    from bridge_plant.response import frequency_grid, modal_psd

    u = 45.0
    nodes, weights = frequency_grid(poles(b1, u, "velocity", 0.5, 8.0))
    S = modal_psd(b1, u, nodes, "velocity", 0.5, 8.0)
    r = response(b1, u, "velocity", 0.5, 8.0)
    assert math.sqrt(2 * np.dot(weights, S["S_gg"])) == pytest.approx(r.sigma_w_m, rel=1e-12)
    assert math.sqrt(2 * np.dot(weights, S["S_ff"])) == pytest.approx(r.sigma_theta_rad, rel=1e-12)
