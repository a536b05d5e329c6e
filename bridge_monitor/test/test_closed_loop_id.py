"""Closed-loop identification: the ZOH model, closing the loop, and one seeded record."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from bridge_controller.params import dither_parameters
from bridge_controller.servo import gains_from_nondimensional
from bridge_graph.contract import CABLES
from bridge_monitor import margins
from bridge_monitor.closed_loop_id import (
    DitherSpec,
    TendonLaw,
    closed_loop_poles,
    modal_weights,
    sdof_zoh_response,
)
from bridge_monitor.monitor_core import MonitorConfig, MonitorCore
from bridge_monitor.sim_experiment import (
    controlled_record,
    exact_open_loop,
    feed_monitor,
    identify_record,
    theory_laws,
    theory_modes,
)
from bridge_plant import flutter
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz


def test_modal_weights_separate_bending_and_torsion() -> None:
    w = modal_weights(CABLES)
    np.testing.assert_allclose(w @ np.ones(4), [1.0, 0.0])
    np.testing.assert_allclose(w @ np.array([1.0, -1.0, 1.0, -1.0]), [0.0, 1.0])


def test_zoh_response_equals_scipy_discretization() -> None:
    wn, zeta, c, dt = 5.7, 0.02, 190.0, 0.01
    sysd = signal.cont2discrete(([c], [1.0, 2 * zeta * wn, wn * wn]), dt, method="zoh")
    w = 2 * np.pi * np.array([0.5, 0.9, 1.3])
    _, h = signal.freqz(np.ravel(sysd[0]), sysd[1], worN=w * dt)
    np.testing.assert_allclose(sdof_zoh_response(wn, zeta, c, w, dt), h, rtol=1e-9)


@pytest.mark.parametrize(
    ("sensor", "eps", "tau"), [("acceleration", 0.1, 10.0), ("velocity", 0.05, 3.0)]
)
def test_closing_the_open_loop_gives_the_thesis_characteristic_roots(sensor, eps, tau) -> None:
    """The exact open loop (theory poles, the thesis's Gamma gains) closed with the law has the
    roots of D(s)(R1 + s)^2 (eqs 40-44), an independent formulation."""
    br = load_bridge("flexible")
    u = 40.0
    modes = exact_open_loop(br, u)
    r1 = gains_from_nondimensional(eps, tau, br.omega_f_radps)[0]
    laws = theory_laws(br, sensor, eps, tau)
    got = closed_loop_poles(modes, laws, CABLES)
    theory = flutter.poles(br, u, sensor, eps, tau)
    for p in theory:
        assert np.min(np.abs(got - p)) < 1e-6 * max(1.0, abs(p)), (p, got)
    # the two ram patterns that move mode 2 (opposite at the stations) only decay at -R1
    extra = [g for g in got if np.min(np.abs(theory - g)) > 1e-6 * max(1.0, abs(g))]
    np.testing.assert_allclose(extra, [-r1, -r1], rtol=1e-9)


def test_an_inactive_tendon_takes_no_part_in_the_loop() -> None:
    modes = {"bending": (3.4, 0.03, 100.0), "torsion": (5.7, 0.002, 190.0)}
    laws = {c: TendonLaw("acceleration", 0.57, 0.31, active=False) for c in CABLES}
    got = closed_loop_poles(modes, laws, CABLES)
    assert got.size == 4  # only the deck's own poles
    np.testing.assert_allclose(sorted(abs(got)), [3.4, 3.4, 5.7, 5.7], rtol=1e-12)


def test_open_loop_torsion_identified_under_the_main_jobs_control() -> None:
    """Bridge 2 at 43 m/s (93 % of the flutter speed) under acceleration feedback eps 0.1,
    tau 10 with the default dither, one 650 s record (seed 3): the open-loop torsion mode is
    found within 2 % in frequency and max(0.005, 2 std) in damping of the theory's roots."""
    br = load_bridge("flexible")
    rec = controlled_record(br, 43.0, 650.0, "acceleration", 0.1, 10.0, seed=3)
    result = identify_record(rec, br, 600.0)
    assert result.n_periods >= 12
    t = result.modes["torsion"]
    f_th, zeta_th = theory_modes(br, 43.0)[1]
    assert abs(t.frequency_hz / f_th - 1.0) < 0.02
    assert abs(t.damping_ratio - zeta_th) <= max(0.005, 2 * t.damping_ratio_std)
    assert 0.0 < t.damping_ratio_std < 0.02


def test_dither_spec_lines_are_both_bands_in_order() -> None:
    spec = DitherSpec(50.0, 0.003, 0.0, (0.48, 0.53), (0.85, 0.96), 0.01, 0.0, (0.5, 0.6), (1, 2))
    np.testing.assert_allclose(spec.lines_hz("bending"), np.arange(24, 31) / 50.0)
    assert spec.lines_hz("torsion").size == 0  # both its bands are off


def test_closed_loop_poles_identified_under_the_main_jobs_control() -> None:
    """Bridge 2 at 38 m/s under acceleration feedback eps 0.1, tau 10 with the default dither
    (resonance and gain bands), one 650 s record (seed 104): the identified open loop closed
    with the law has the theory's closed-loop poles within 5 % in frequency and 0.05 in damping
    ratio, and the bending frequency is within 2 %. Without the gain bands the slow poles'
    frequency std is about 19 % here (BENCHMARKS.md)."""
    br = load_bridge("flexible")
    rec = controlled_record(br, 38.0, 650.0, "acceleration", 0.1, 10.0, seed=104)
    result = identify_record(rec, br, 600.0)
    g = {
        k: (2 * math.pi * m.frequency_hz, m.damping_ratio, m.gain) for k, m in result.modes.items()
    }
    assert set(g) == {"bending", "torsion"}, result.reason
    got = [
        margins.modal_from_pole(complex(q))
        for q in closed_loop_poles(g, rec.laws, CABLES)
        if q.imag > 1e-9
    ]
    for f0, z0 in theory_modes(br, 38.0, "acceleration", 0.1, 10.0):
        f, z = min(got, key=lambda fz: abs(fz[0] - f0))
        assert abs(f / f0 - 1.0) < 0.05 and abs(z - z0) < 0.05, (f0, z0, got)
    f_b = theory_modes(br, 38.0)[0][0]
    assert abs(result.modes["bending"].frequency_hz / f_b - 1.0) < 0.02


def test_open_loop_torsion_identified_under_velocity_feedback() -> None:
    """Bridge 2 at 38 m/s under velocity feedback eps 0.05, tau 3 (the closed loop keeps its
    resonances, so the loop does not cancel the dither: 0.1 / 0.2 mm RMS, 1/30 of the main
    job's, cost the same sigma_Z), one 650 s record (seed 300): torsion within 2 % and
    max(0.005, 2 std) of the theory's open-loop root."""
    br = load_bridge("flexible")
    hz = mode_frequencies_hz(br)
    rec = controlled_record(
        br,
        38.0,
        650.0,
        "velocity",
        0.05,
        3.0,
        seed=300,
        dither=dither_parameters(hz["bending"], hz["torsion"], 1e-4, 2e-4, 50.0, 0.0, 0.0),
    )
    t = identify_record(rec, br, 600.0).modes["torsion"]
    f_th, zeta_th = theory_modes(br, 38.0)[1]
    assert abs(t.frequency_hz / f_th - 1.0) < 0.02
    assert abs(t.damping_ratio - zeta_th) <= max(0.005, 2 * t.damping_ratio_std)


def test_monitor_core_reports_both_margins_under_control() -> None:
    """MonitorCore fed as the node feeds it, 40 m/s under the main job's law: the control-lost
    and control-on fields are computed, the closed loop is stable, nothing is NaN."""
    br = load_bridge("flexible")
    rec = controlled_record(br, 40.0, 360.0, "acceleration", 0.1, 10.0, seed=2)
    expected = mode_frequencies_hz(br)
    core = MonitorCore(
        MonitorConfig(
            expected_hz=expected, deck_rate_hz=100.0, window_s=300.0, identify_period_s=10.0
        )
    )
    feed_monitor(core, rec)
    st = core.status()
    assert st["control_lost_source"].startswith("closed-loop identification")
    assert st["open_loop_mode_names"] == ["bending", "torsion"], st["control_lost_reason"]
    f_t = st["open_loop_mode_frequency_hz"][1]
    assert abs(f_t / expected["torsion"] - 1.0) < 0.05
    assert math.isfinite(st["control_lost_hurwitz_margin"])
    assert st["control_on_hurwitz_margin"] > 0.0
    assert st["control_on_zw_margin"] > 0.0
    for side in ("lost", "on"):  # each margin with its std
        for m in ("zw", "hurwitz"):
            assert 0.0 < st[f"control_{side}_{m}_margin_std"] < math.inf, (side, m)
    assert st["control_on_reason"]  # a reason, since one window cannot give a trend
    diags = {d.name: d for d in core.diagnostics()}
    assert "control-lost margin" in diags
    on = diags["control-on margin"]
    assert on.level == 0 and on.values["hurwitz_margin_std"] != "nan", on
    # under this law the closed loop has no lightly damped mode near the deck's (0.09-0.12 Hz,
    # damping ratios 0.5-0.64): output-only of the dither-free residual finds none either
    chk = diags["closed-loop cross-check"]
    assert chk.level == 0 and chk.message.startswith("nothing to compare"), chk
    # the dither's lines would pass for lightly damped modes: output-only is off meanwhile
    assert math.isnan(st["zw_margin"]) and st["mode_names"] == []
    assert diags["flutter margin"].level == 0 and "dither" in diags["flutter margin"].message


def test_the_closed_loop_fit_takes_only_steady_dither() -> None:
    """The rams' periods enter the closed-loop fit only from one whole dither period after all
    four tendons control the deck: not while they are inactive (no dither), not over the
    fade-in after activation."""
    br = load_bridge("flexible")
    rec = controlled_record(br, 40.0, 400.0, "acceleration", 0.1, 10.0, seed=3)
    assert rec.dither is not None
    period = rec.dither.period_s
    core = MonitorCore(
        MonitorConfig(
            expected_hz=mode_frequencies_hz(br), deck_rate_hz=100.0, window_s=400.0,
            identify_period_s=1e3,
        )
    )  # fmt: skip
    for c in CABLES:
        core.set_law(c, rec.laws[c], rec.dither)

    def mode_at(t: float) -> int:  # inactive, then active from 60 s
        return 0 if t < 60.0 else 1

    held: dict[float, int] = {}
    for k, t in enumerate(rec.t_s):
        for j, c in enumerate(CABLES):
            core.add_anchorage(c, t, 2.77e6, False, rec.anchorage_m[k][j])
        for j, c in enumerate(CABLES):
            core.add_command(c, t, 0.0, rec.rams_m[k][j], mode_at(t))
        if k % 100 == 0:
            core.cl_ident.update()
            held[round(t)] = core.cl_ident.n_periods
    # periods [p P, (p+1) P): the first one taken starts at or after 60 s + P
    first = math.ceil((60.0 + period) / period) * period
    for t, n in held.items():
        assert n == max(0, int((t - first) // period)), (t, n, first)
    assert held[max(held)] >= 3
