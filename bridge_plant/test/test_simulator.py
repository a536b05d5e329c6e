"""The in-process simulator against the frequency-domain theory (sigma_Z, the sampled-data
loop's roots), its engines, its tendon protocol, ram work and divergence.

sigma_Z tolerance (derived, not tuned): for a zero-mean Gaussian response with two-sided PSD
S_Z(w) the sample variance over T seconds has Var = (4 pi / T) int_-inf^inf S_Z^2 dw, so the
relative standard deviation of sigma_Z-hat is r = sqrt((4 pi/T) int S_Z^2 dw) / (2 sigma^2).
S_Z is the theory's own spectrum (response.transfer_matrix with wind.buffeting_psd, eqs 94,
100), integrated on response.frequency_grid. Each case simulates the record length T that
makes r = 1.5 % (for a narrow-band process r ~ 1/(2 sqrt(zeta_eff w T)): long near flutter)
after a warm-up of 10 / min|Re(root)| (the start-up transient decays by e^-20 in variance),
and asserts |sigma_sim / sigma_theory - 1| < 4 r.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_plant import response
from bridge_plant.bridge import load_bridge
from bridge_plant.flutter import poles
from bridge_plant.simulator import (
    IdealServoTendon,
    PassiveTendon,
    TendonModel,
    make_tendons,
    run_simulation,
)
from bridge_plant.timedomain import Plant
from bridge_plant.wind import buffeting_psd

RATE = 100.0  # Hz; exact discretization, the load ZOH changes S near 8.6 rad/s by < 0.1 %
TARGET_REL_SD = 0.015


def _sz1_spectrum(bridge, u: float, w: np.ndarray) -> np.ndarray:
    """Two-sided PSD of Z1 = W + B/2 theta at midspan (eq 100), m^2 per rad/s."""
    H = response.transfer_matrix(bridge, u, w)
    sff, smm = buffeting_psd(bridge, u, w)
    s_gg = np.abs(H[:, 0, 0]) ** 2 * sff + np.abs(H[:, 0, 1]) ** 2 * smm
    s_ff = np.abs(H[:, 1, 0]) ** 2 * sff + np.abs(H[:, 1, 1]) ** 2 * smm
    s_gf = (H[:, 0, 0] * np.conj(H[:, 1, 0]) * sff + H[:, 0, 1] * np.conj(H[:, 1, 1]) * smm).real
    B = bridge.width_m
    return s_gg + B**2 / 4.0 * s_ff + B * s_gf


@pytest.mark.parametrize(
    "name,u", [("sitka", 30.0), ("sitka", 45.0), ("flexible", 30.0), ("flexible", 40.0)]
)
def test_sigma_z_matches_theory_within_statistical_error(name, u):
    b = load_bridge(name)
    theory = response.response(b, u)
    pl = poles(b, u)
    nodes, weights = response.frequency_grid(pl)
    s = _sz1_spectrum(b, u, nodes)
    var = 2.0 * float(np.dot(weights, s))
    np.testing.assert_allclose(math.sqrt(var), theory.sigma_z1_m, rtol=1e-9)
    int_s2 = 2.0 * float(np.dot(weights, s * s))
    rel_sd_at_1s = math.sqrt(4.0 * math.pi * int_s2) / (2.0 * var)
    T = (rel_sd_at_1s / TARGET_REL_SD) ** 2
    warm = 10.0 / float(np.min(np.abs(pl.real)))
    res, _ = run_simulation(b, u, warm + T, rate_hz=RATE, warmup_s=warm, seed=2024)
    assert not res.diverged
    rel_sd = rel_sd_at_1s / math.sqrt(res.window_s)
    err = res.sigma_z_left_m / theory.sigma_z1_m - 1.0
    assert abs(err) < 4.0 * rel_sd, (
        f"{name} {u} m/s: sim {res.sigma_z_left_m:.5g} theory {theory.sigma_z1_m:.5g} "
        f"({err:+.2%}; T = {res.window_s:.0f} s, sd {rel_sd:.2%})"
    )
    assert abs(res.sigma_z_right_m / theory.sigma_z2_m - 1.0) < 4.0 * rel_sd


def test_block_and_step_engines_agree():
    b = load_bridge("sitka")
    r1, rec1 = run_simulation(b, 40.0, 60.0, seed=3, engine="step", record=True)
    r2, rec2 = run_simulation(b, 40.0, 60.0, seed=3, engine="block", record=True)
    assert r1.steps == r2.steps == 12000
    scale = np.max(np.abs(rec1["y"]), axis=0)
    assert np.max(np.abs(rec1["y"] - rec2["y"]) / scale) < 1e-9
    assert r1.sigma_z_m == pytest.approx(r2.sigma_z_m, rel=1e-9)


# ---- the sampled-data control loop converges to the thesis's closed loop ----------------
def _closed_loop_matrix(bridge, u, sensor, eps, tau, rate):
    """One simulator sample (plant + 4 ideal servos) as a linear map of the 12-state vector
    [x (4), servo S (4), ram held (4)], built column by column with the real code paths."""
    M = np.zeros((12, 12))
    for i in range(12):
        z = np.zeros(12)
        z[i] = 1e-3
        p = Plant(bridge, rate_hz=rate, wind=u, buffeting=False, initial_state=z[:4])
        p._xu[4:8] = z[8:12]  # ram in effect at sample 0
        p.y = p._disc.CD @ p._xu
        tl = [IdealServoTendon(sensor, eps, tau, bridge.omega_f_radps, 1 / rate) for _ in range(4)]
        for c in range(4):
            tl[c].s_m = z[4 + c]
        y = p.y.tolist()
        s = np.array(
            [tl[c].update(0.0, y[c], y[4 + c], y[8 + c], p.t0_n + y[12 + c]) for c in range(4)]
        )
        p.step(s)
        M[:, i] = np.concatenate([p.x, [t.s_m for t in tl], p.ram]) / 1e-3
    return M


@pytest.mark.parametrize(
    "sensor,eps,tau",
    [("acceleration", 0.1, 10.0), ("velocity", 0.5, 8.0), ("displacement", 1.0, -15.0)],
)
def test_closed_loop_converges_to_theory_polynomial(sensor, eps, tau):
    """Discrete closed-loop roots -> the 6 roots of eq 46 at first order in dt; the two
    remaining servo patterns (a-b antisymmetric: no mode-1 content) sit exactly at -R1.

    The gap at 200 Hz (coefficients off by ~22 % for acceleration, ~4 % velocity, ~1.5 %
    displacement) is the sampled-data loop: the acceleration of sample k contains the ram
    force of the command held before t_k, so the servo's strong direct path R0 * d(nu'')/dS
    acts one sample late. It is a property of any per-sample controller, not of the plant."""
    b = load_bridge("sitka")
    u = 45.0
    theory = np.poly(poles(b, u, sensor, eps, tau)).real
    r1 = eps * b.omega_f_radps
    errs = []
    for rate in (200.0, 400.0, 800.0):
        lam = np.linalg.eigvals(_closed_loop_matrix(b, u, sensor, eps, tau, rate)).astype(complex)
        lam = lam[np.abs(lam) > 1e-12]  # the held-ram states without dynamics map to 0
        s = np.log(lam) * rate
        # the one-sample loop delay adds fast parasitic roots (|s| ~ rate) that leave to -inf
        # as dt -> 0; the physical roots are slower than rate/2 here
        s = s[np.abs(s) < 0.5 * rate]
        order = np.argsort(np.abs(s + r1))
        np.testing.assert_allclose(s[order[:2]].real, -r1, rtol=1e-9)
        kept = s[order[2:]]
        assert kept.size == 6
        errs.append(float(np.max(np.abs(np.poly(kept).real - theory) / np.abs(theory))))
    assert errs[1] < 0.55 * errs[0] and errs[2] < 0.55 * errs[1], errs
    assert errs[2] < 0.05, errs


# ---- tendon models, power, divergence, CLI ---------------------------------------------
def test_tendon_protocol_and_power_sign():
    b = load_bridge("sitka")
    for kind in ("ideal", "controller"):
        tl = make_tendons(b, "acceleration", 0.1, 10.0, 200.0, kind)
        assert len(tl) == 4 and all(isinstance(t, TendonModel) for t in tl)
    assert isinstance(make_tendons(b, "none", 0, 0, 200.0)[0], PassiveTendon)
    res, _ = run_simulation(
        b,
        45.0,
        200.0,
        sensor="acceleration",
        eps=0.1,
        tau=10.0,
        warmup_s=50.0,
        seed=1,
        tendon_kind="ideal",
    )
    theory = response.response(b, 45.0, "acceleration", 0.1, 10.0)
    assert res.mean_power_w > 0 and theory.mean_power_w > 0  # eq 132's sign
    assert res.sigma_z_m < 0.7 * response.response(b, 45.0).sigma_z_m  # control works
    passive, _ = run_simulation(b, 45.0, 50.0, seed=1)
    assert passive.mean_power_w == 0.0 and passive.tendon == "passive"


def test_ram_work_is_exact_for_a_ram_step():
    """A single ram step dS at fixed nu costs -(T0 dS + k dS^2 / 2) exactly."""
    b = load_bridge("sitka")
    p = Plant(b, buffeting=False)
    ds = 0.003
    p.step({"a_left": ds})
    k = b.stay_stiffness_npm
    assert p.energy_j == pytest.approx(-(b.dead_load_tension_n * ds + 0.5 * k * ds * ds), rel=1e-12)


def test_divergence_is_reported_with_time_and_wind():
    res, _ = run_simulation(load_bridge("flexible"), 55.0, 3000.0, seed=4, rate_hz=50.0)
    assert res.diverged and res.divergence_wind_mps == 55.0
    assert 0 < res.divergence_t_s < 3000.0 and res.steps < 150000
    assert math.isfinite(res.sigma_z_m)
