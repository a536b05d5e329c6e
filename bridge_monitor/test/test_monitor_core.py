"""MonitorCore: status fields and diagnostic levels from inputs (issue 6 item 4, plain part)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from monitor_synthetic import modal_system, simulate

from bridge_monitor.monitor_core import ERROR, OK, STALE, WARN, MonitorConfig, MonitorCore
from bridge_monitor.power import CABLES, power_summary

F_B, F_T = 3.3653 / (2 * np.pi), 5.6863 / (2 * np.pi)
FS = 20.0


@pytest.fixture(scope="module")
def fed():
    a, b, c = modal_system([F_B, F_T], [0.02, 0.01], np.eye(2))
    wy = 0.01 * simulate(a, b, c, FS, 400.0, seed=3)
    n = wy.shape[0]
    t = (np.arange(n) + 1) / FS
    zl, zr = wy[:, 0] + 0.5 * wy[:, 1], wy[:, 0] - 0.5 * wy[:, 1]
    rng = np.random.default_rng(4)
    wind = 30.0 + rng.standard_normal(n)
    tension = 2.77e6 + 1e5 * rng.standard_normal((n, 4))
    vel = 1e-3 * rng.standard_normal((n, 4))
    cfg = MonitorConfig(expected_hz={"bending": F_B, "torsion": F_T}, deck_rate_hz=FS,
                        window_s=300.0, identify_period_s=50.0)
    core = MonitorCore(cfg)
    for k in range(n):
        core.add_wind(t[k], wind[k])
        for j, cab in enumerate(CABLES):
            core.add_anchorage(cab, t[k], tension[k, j], False)
        core.add_deck(t[k], zl[k], zr[k])
        for j, cab in enumerate(CABLES):
            core.add_command(cab, t[k], vel[k, j])
    return core, t, zl, zr, wind, tension, vel


def test_status_matches_batch_statistics(fed):
    core, t, zl, zr, wind, tension, vel = fed
    st = core.status()
    sel = t > t[-1] - 300.0
    assert st["sigma_z_left_m"] == pytest.approx(zl[sel].std(), rel=1e-9)
    assert st["sigma_z_right_m"] == pytest.approx(zr[sel].std(), rel=1e-9)
    assert st["mean_wind_mps"] == pytest.approx(wind[sel].mean(), rel=1e-9)
    ps = power_summary(tension[sel], vel[sel])
    assert st["total_mean_power_w"] == pytest.approx(ps.total_mean_w, rel=1e-6)
    np.testing.assert_allclose(st["tendon_peak_power_w"], ps.peak_w, rtol=1e-12)
    assert st["window_filled_s"] == pytest.approx(300.0)
    assert st["mode_names"] == ["bending", "torsion"]
    assert st["mode_frequency_hz"][1] == pytest.approx(F_T, rel=0.02)
    assert len(st["polynomial_coefficients"]) == 5
    assert st["zw_margin"] > 0 and st["hurwitz_margin"] > 0
    assert st["prediction_valid"] is False and math.isnan(st["predicted_flutter_speed_mps"])


def test_diagnostics_levels(fed):
    core = fed[0]
    d = {x.name: x for x in core.diagnostics()}
    assert d["inputs"].level == OK
    assert d["deck motion"].level == OK
    assert d["stays"].level == OK
    assert d["flutter margin"].level == OK and "no prediction" in d["flutter margin"].message
    # stale: the clock moved on without new samples
    d = {x.name: x for x in core.diagnostics(now_s=fed[1][-1] + 10.0)}
    assert d["inputs"].level == STALE


def test_slack_sigma_and_missing_inputs():
    cfg = MonitorConfig(expected_hz={"bending": F_B, "torsion": F_T}, deck_rate_hz=FS,
                        window_s=10.0, sigma_z_warn_m=0.1, sigma_z_error_m=0.5)
    core = MonitorCore(cfg)
    d = {x.name: x for x in core.diagnostics()}
    assert d["inputs"].level == STALE and d["flutter margin"].level == STALE
    for k in range(200):
        t = k / FS
        core.add_deck(t, 0.3 * np.sin(k), -0.3 * np.sin(k))
        core.add_wind(t, 20.0)
        for cab in CABLES:
            core.add_anchorage(cab, t, 1e6, slack=(cab == "a_left" and k == 150))
    d = {x.name: x for x in core.diagnostics()}
    assert d["deck motion"].level == WARN
    assert d["stays"].level == WARN and "a_left" in d["stays"].message  # slack earlier
    assert d["inputs"].level == OK and "command" in d["inputs"].message  # inactive tendons
    core.add_anchorage("b_right", 200 / FS, 1e6, slack=True)
    d = {x.name: x for x in core.diagnostics()}
    assert d["stays"].level == ERROR
    assert core.status()["level"] == ERROR


def test_config_validation():
    with pytest.raises(ValueError, match="sigma_z"):
        MonitorConfig(expected_hz={"bending": 1.0}, sigma_z_warn_m=1.0,
                      sigma_z_error_m=0.5).validate()
