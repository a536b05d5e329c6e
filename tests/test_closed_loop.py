"""Closed loop in process: plant + four bridge_controller tendons against the analysis at
45 m/s with the gains of the thesis's figures 15-18, and above the uncontrolled flutter speed.

Tolerances are the statistics of a finite record, computed from the theory's own spectra:
- sigma_Z: the sample variance over T s of a Gaussian process with two-sided PSD S_Z has
  Var = (4 pi / T) int S_Z^2 dw, so sigma-hat has relative sd r = sqrt(that) / (2 sigma^2).
- mean power (sum over cables of -T dS/dt): the product part sum_c dT_c dS_c/dt averages with
  Var = (2 pi / T) sum_cd int [S_TcTd conj(S_ScSd') + S_TcSd' conj(S_ScTd')] dw (Isserlis),
  and the dead-load part T0 sum_c dS_c/dt averages to T0 sum_c (S_c(T) - S_c(0)) / T, of
  variance 2 (T0 / T)^2 var(sum_c S_c).
Each case must land within 4 of its standard deviations; the record length is chosen for r of
about 2.5 % (capped to keep CI short, in which case r is larger and so is the tolerance).

The linear analysis holds only while the stays stay taut and the tendons' safety limits do not
act. Where the theory's own sigma(dT) is so large that 4 sigma(dT) reaches the slack-protection
bound (slack_fraction T0), the comparison is not made; the test checks instead that the
protection acted and that it cost response (figure 17's displacement gains on Bridge 2).
"""

from __future__ import annotations

import math

import pytest

from bridge_controller.params import simulator_tendons
from bridge_plant import response
from bridge_plant.bridge import load_bridge
from bridge_plant.figures import FIG15_GAINS
from bridge_plant.flutter import poles
from bridge_plant.response import estimator_spreads as statistics
from bridge_plant.simulator import run_simulation

U = 45.0
RATE = 200.0
TARGET_REL_SD = 0.025
MAX_RECORD_S = 900.0
CASES = [(name, *gains) for name in ("sitka", "flexible") for gains in FIG15_GAINS[name]]


@pytest.mark.parametrize("name,sensor,eps,tau", CASES)
def test_controlled_sigma_and_power_match_the_analysis(name, sensor, eps, tau) -> None:
    bridge = load_bridge(name)
    st = statistics(bridge, U, sensor, eps, tau)
    record = min(MAX_RECORD_S, (st["rel_sd_sigma_1s"] / TARGET_REL_SD) ** 2)
    warm = min(200.0, 10.0 / st["slowest_decay"])
    tendons = simulator_tendons(
        {
            "sensor": sensor,
            "eps": eps,
            "tau": tau,
            "omega_f_radps": bridge.omega_f_radps,
            "t0_n": bridge.dead_load_tension_n,
            "stay_stiffness_npm": bridge.stay_stiffness_npm,
            "sin_phi": math.sin(bridge.stay_angle_rad),
        }
    )
    res, _ = run_simulation(
        bridge,
        U,
        warm + record,
        sensor,
        eps,
        tau,
        seed=11,
        rate_hz=RATE,
        warmup_s=warm,
        tendons=tendons,
    )
    assert not res.diverged
    slack_fraction = tendons[0].controller.config.slack_fraction
    clamped = sum(t.controller.stats.limited["slack"] for t in tendons)
    if 4 * st["sigma_dT_over_T0"] >= slack_fraction:
        assert clamped > 0.01 * 4 * res.steps, "the slack protection should have acted"
        assert res.sigma_z_left_m > st["sigma_z_m"]
        return
    T = res.window_s
    rel_sd = st["rel_sd_sigma_1s"] / math.sqrt(T)
    err = res.sigma_z_left_m / st["sigma_z_m"] - 1.0
    assert abs(err) < 4 * rel_sd, (
        f"{name} {sensor}: sigma_Z {res.sigma_z_left_m:.5g} vs "
        f"{st['sigma_z_m']:.5g} ({err:+.2%}, sd {rel_sd:.2%})"
    )
    t0 = bridge.dead_load_tension_n
    power_sd = response.power_sd_w(st, t0, T)
    perr = res.mean_power_w - st["mean_power_w"]
    assert abs(perr) < 4 * power_sd, (
        f"{name} {sensor}: power {res.mean_power_w:.1f} W vs "
        f"{st['mean_power_w']:.1f} W (sd {power_sd:.1f} W)"
    )


def test_control_is_stable_above_the_uncontrolled_flutter_speed() -> None:
    """Bridge 2 at 55 m/s: unstable without control, stable with acceleration feedback."""
    bridge = load_bridge("flexible")
    assert max(poles(bridge, 55.0).real) > 0
    assert max(poles(bridge, 55.0, "acceleration", 0.1, 10.0).real) < 0
    passive, _ = run_simulation(bridge, 55.0, 600.0, seed=5, rate_hz=RATE)
    assert passive.diverged
    res, _ = run_simulation(
        bridge,
        55.0,
        300.0,
        "acceleration",
        0.1,
        10.0,
        seed=5,
        rate_hz=RATE,
        warmup_s=60.0,
        tendon_kind="controller",
    )
    assert not res.diverged
    theory = response.response(bridge, 55.0, "acceleration", 0.1, 10.0)
    assert res.sigma_z_left_m == pytest.approx(theory.sigma_z1_m, rel=0.25)
