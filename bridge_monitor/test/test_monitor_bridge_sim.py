"""Identification on simulated Bridge 2 data against the analysis's exact roots.

The time-domain plant (bridge_plant.simulator, buffeting synthesized from the thesis spectra)
gives 20 minutes of midspan z_left, z_right; the monitor identifies the dominant bending and
torsion modes from them alone and is compared with bridge_plant.flutter.poles, the exact roots
of the characteristic polynomial at the same mean wind (w* = w_f, as in the simulation).

Damping accuracy: 20 minutes of data carry a statistical damping error, bounded below for
any unbiased estimator by the Cramer-Rao bound sqrt(zeta / (w_n T))
(`identification.damping_ratio_crb_std`).
- Torsion (zeta 0.0015-0.013): the bound is 0.0005-0.0014, well below 0.005 (one record in
  ten missed 0.005 at 20 m/s, by 0.00007).
- Bending (zeta 0.019-0.030): the bound is 0.0022-0.0027, so 0.005 is 1.8-2.3 bound-sigmas.
  Even an efficient estimator misses it in 2-7 % of records; SSI-COV (RMS error 1.3-1.6
  times the bound, measured over 30-60 records) misses it in about 10-17 % at 35-43 m/s.
So the per-record bending check allows max(0.005, 3 jackknife std), and a slow ensemble test
checks the RMS error against the bound and the honesty of the error bars.

Rates: uncontrolled runs at the plant's default 200 Hz (block engine, fast); the controlled
run steps the tendon models in Python, so it runs at 100 Hz (the ram's zero-order hold then
lasts 10 ms instead of 5 ms; the theory is continuous); the storm ramp runs at 50 Hz with the
wind quantized to 0.05 m/s for the plant's discretization cache, to keep the suite fast.
"""

from __future__ import annotations

import numpy as np
import pytest

from bridge_monitor import identification as idf  # noqa: E402
from bridge_monitor.identify_cli import Record, analyze_record  # noqa: E402
from bridge_plant import flutter, simulator  # noqa: E402
from bridge_plant.bridge import load_bridge  # noqa: E402
from bridge_plant.derived import mode_frequencies_hz  # noqa: E402
from bridge_plant.wind import WindSchedule  # noqa: E402

U_FLUTTER = 46.02  # Bridge 2, uncontrolled (the thesis's value); the analysis is checked below


@pytest.fixture(scope="module")
def bridge():
    return load_bridge("flexible")


def _expected(b):
    return mode_frequencies_hz(b)


def _theory_modes(b, u, sensor="none", eps=0.0, tau=0.0):
    """Exact (f_n Hz, zeta) of the two complex pole pairs, ordered bending then torsion."""
    fz = flutter.modal_frequency_damping(flutter.poles(b, u, sensor, eps, tau))
    assert len(fz) == 2
    return [(w / (2 * np.pi), z) for w, z in fz]


def _identify_sim(b, u, seed, duration_s=1200.0, rate_hz=200.0, **kw):
    _, rec = simulator.run_simulation(
        b, u, duration_s, seed=seed, rate_hz=rate_hz, record=True, **kw
    )
    y = idf.deck_channels(rec["y"][:, 16], rec["y"][:, 17])
    q = idf.decimation_factor(rate_hz, 10.0)
    yd = idf.Decimator(rate_hz, q, 2).process(y)
    return idf.identify(yd, rate_hz / q, idf.SSIConfig(expected_hz=_expected(b)))


def test_theory_flutter_speed_is_the_design_value(bridge):
    # the prediction test's target comes from the analysis, not typed in
    u = flutter.flutter(bridge, "none", 0.0, 0.0).flutter_speed_mps
    assert u == pytest.approx(U_FLUTTER, rel=1e-3)


def _check_modes(res, theory):
    """Frequencies within 2 %; torsion damping within 0.005; bending damping within 0.005 or
    3 of its own jackknife std (see the module docstring: statistical limit)."""
    for kind, (f, z) in zip(("bending", "torsion"), theory, strict=True):
        m = res.modes[kind]
        assert abs(m.frequency_hz / f - 1) < 0.02, (kind, m, f)
        tol = 0.005 if kind == "torsion" else max(0.005, 3 * m.damping_ratio_std)
        assert abs(m.damping_ratio - z) < min(tol, 0.015), (kind, m, z)


@pytest.mark.parametrize("u_mps, seed", [(20.0, 101), (35.0, 102), (43.0, 103)])
def test_uncontrolled_modes_match_exact_roots(bridge, u_mps, seed):
    res = _identify_sim(bridge, u_mps, seed)
    _check_modes(res, _theory_modes(bridge, u_mps))
    assert res.zw_margin > 0 and res.hurwitz_margin > 0


@pytest.mark.slow
@pytest.mark.parametrize("u_mps", [20.0, 35.0, 43.0])
def test_uncontrolled_damping_error_over_an_ensemble(bridge, u_mps):
    # 10 independent 20-minute records: RMS damping error against the Cramer-Rao bound of
    # the exact roots, and the honesty of the error bars
    theory = _theory_modes(bridge, u_mps)
    err = {"bending": [], "torsion": []}
    std = {"bending": [], "torsion": []}
    for seed in range(10):
        res = _identify_sim(bridge, u_mps, 500 + seed)
        for i, kind in enumerate(("bending", "torsion")):
            err[kind].append(res.modes[kind].damping_ratio - theory[i][1])
            std[kind].append(res.modes[kind].damping_ratio_std)
    for i, kind in enumerate(("bending", "torsion")):
        e = np.asarray(err[kind])
        rms = float(np.sqrt(np.mean(e**2)))
        crb = idf.damping_ratio_crb_std(*theory[i], 1200.0)
        assert rms < 2.0 * crb, (kind, rms, crb)
        ratio = rms / float(np.sqrt(np.mean(np.square(std[kind]))))
        assert 0.3 < ratio < 2.0, (kind, ratio)


def test_broad_bending_peak_is_found_when_its_frequency_wanders_with_the_order(bridge):
    # a record (43 m/s) whose bending pole moves by 1.2 % between model orders and has a
    # spurious, negatively damped pole nearer the expected frequency: the bending mode is
    # still reported (stability tolerance max(1 %, zeta/2); strongest pole picked)
    res = _identify_sim(bridge, 43.0, 2059)
    _check_modes(res, _theory_modes(bridge, 43.0))


def test_margin_sign_and_trend_follow_the_wind(bridge):
    # both margins fall toward zero as the wind approaches the flutter speed
    zw, hz = [], []
    for u, seed in ((20.0, 201), (35.0, 202), (43.0, 203)):
        r = _identify_sim(bridge, u, seed, duration_s=900.0)
        zw.append(r.zw_margin)
        hz.append(r.hurwitz_margin)
    assert all(v > 0 for v in zw) and all(v > 0 for v in hz)
    assert zw[0] > zw[1] > zw[2] and hz[0] > hz[1] > hz[2]


def test_controlled_modes_match_exact_roots(bridge):
    # velocity feedback eps = 0.05, tau = 3 at 35 m/s: it raises the flutter speed from 46.0 to
    # 54.8 m/s and both frequencies by 7.5 % (the legend gains damp the modes to zeta ~
    # 0.5-0.6: no resonant peaks left to identify from the output alone)
    u, sensor, eps, tau = 35.0, "velocity", 0.05, 3.0
    theory = _theory_modes(bridge, u, sensor, eps, tau)
    res = _identify_sim(bridge, u, 301, rate_hz=100.0, sensor=sensor, eps=eps, tau=tau)
    _check_modes(res, theory)
    # the identification sees the control: the uncontrolled frequencies are > 5 % away
    for kind, (f0, _) in zip(("bending", "torsion"), _theory_modes(bridge, u), strict=True):
        assert res.modes[kind].frequency_hz / f0 - 1 > 0.05, (kind, res.modes[kind], f0)


def _storm(bridge, seed):
    uf = flutter.flutter(bridge, "none", 0.0, 0.0).flutter_speed_mps
    t_end = 3600.0
    sched = WindSchedule((0.0, t_end), (20.0, 0.9 * uf))
    rate = 50.0
    _, rec = simulator.run_simulation(
        bridge,
        sched,
        t_end,
        seed=seed,
        rate_hz=rate,
        record=True,
        plant_kwargs={"wind_quantum_mps": 0.05},
    )
    t = rec["t_s"]
    wind = np.interp(t, sched.times_s, sched.speeds_mps)
    out = analyze_record(
        Record(t, rec["y"][:, 16], rec["y"][:, 17], wind), _expected(bridge), 600.0, 600.0
    )
    return uf, sched, out


def test_storm_ramp_predicts_flutter_speed(bridge):
    uf, sched, out = _storm(bridge, seed=1)
    last = out["windows"][-1]
    assert sched(last["t_end_s"]) == pytest.approx(0.9 * uf)  # wind has reached 90 %
    assert last["predicted_flutter_speed_mps"] is not None, last["prediction_reason"]
    assert abs(last["predicted_flutter_speed_mps"] / uf - 1) < 0.10
    # early in the storm there are too few windows: explicit "no prediction"
    assert out["windows"][0]["predicted_flutter_speed_mps"] is None
    assert out["windows"][0]["prediction_reason"].startswith("need")
    # the torsional damping falls as the storm builds
    zt = [
        next(m for m in w["modes"] if m["kind"] == "torsion")["damping_ratio"]
        for w in out["windows"]
    ]
    assert zt[-1] < zt[0]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 3, 4])
def test_storm_ramp_predicts_flutter_speed_more_seeds(bridge, seed):
    uf, _, out = _storm(bridge, seed=seed)
    last = out["windows"][-1]
    assert last["predicted_flutter_speed_mps"] is not None, last["prediction_reason"]
    assert abs(last["predicted_flutter_speed_mps"] / uf - 1) < 0.10


@pytest.mark.slow
def test_storm_ramp_through_the_streaming_monitor(bridge):
    # the node's path: samples one by one into MonitorCore (running statistics, streaming
    # decimator and identifier, predictor), identification every 60 s of sample time
    from bridge_monitor.monitor_core import MonitorConfig, MonitorCore

    uf, sched, out = _storm(bridge, seed=1)
    rate = 50.0
    _, rec = simulator.run_simulation(
        bridge,
        sched,
        3600.0,
        seed=1,
        rate_hz=rate,
        record=True,
        plant_kwargs={"wind_quantum_mps": 0.05},
    )
    core = MonitorCore(
        MonitorConfig(
            expected_hz=_expected(bridge), deck_rate_hz=rate, window_s=600.0, identify_period_s=60.0
        )
    )
    t = rec["t_s"]
    z = rec["y"][:, 16:18]
    wind = np.interp(t, sched.times_s, sched.speeds_mps)
    for k in range(t.size):
        core.add_wind(t[k], wind[k])
        core.add_deck(t[k], z[k, 0], z[k, 1])
    st = core.status()
    assert st["prediction_valid"], core.prediction.reason
    assert abs(st["predicted_flutter_speed_mps"] / uf - 1) < 0.10
    # the streaming window at the end equals the offline analysis's last window
    last = out["windows"][-1]
    f_t = next(m for m in last["modes"] if m["kind"] == "torsion")["frequency_hz"]
    assert core.ident.update().modes["torsion"].frequency_hz == pytest.approx(f_t, rel=1e-9)
