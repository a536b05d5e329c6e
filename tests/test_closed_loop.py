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

The comparison holds while the tendons' safety limits do not act. Figure 17's displacement
gains on Bridge 2 have a sigma(dT) so large (0.47 T0) that the deck's own motion takes the
stays past the slack-protection bound (slack_fraction T0) in some 3 % of the samples; the law
then relieves the stays, the protection leaves it alone, and the case is compared like the
others. (A protection that made the ram restore the bound tripled sigma_Z there.)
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


def test_the_slack_protection_does_not_drive_the_deck_into_a_limit_cycle() -> None:
    """Bridge 2 at 43 m/s under velocity feedback (eps 0.05, tau 3), the record where a
    protection that made each ram restore the slack bound against the deck's motion fed a limit
    cycle (sigma_Z 1.61 m, the stays slack nine times as often as with no control): the
    controlled deck moves less than the passive one and its stays go slack less often."""
    bridge = load_bridge("flexible")
    kw = dict(seed=102, rate_hz=100.0)
    passive, _ = run_simulation(bridge, 43.0, 650.0, **kw)
    res, _ = run_simulation(
        bridge, 43.0, 650.0, "velocity", 0.05, 3.0, tendon_kind="controller", **kw
    )
    assert not res.diverged
    assert res.sigma_z_m < passive.sigma_z_m, (res.sigma_z_m, passive.sigma_z_m)
    assert res.slack_events < passive.slack_events, (res.slack_events, passive.slack_events)
