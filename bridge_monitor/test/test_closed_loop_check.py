"""The control-on model cross-checked against output-only identification of the closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_controller.params import dither_parameters
from bridge_monitor.closed_loop_check import compare, remove_periodic
from bridge_monitor.identification import IdentificationResult, Mode
from bridge_monitor.monitor_core import MonitorConfig, MonitorCore
from bridge_monitor.sim_experiment import controlled_record, feed_monitor, theory_modes
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz


def test_the_synchronous_average_takes_out_a_periodic_signal_and_keeps_the_rest() -> None:
    rng = np.random.default_rng(3)
    p, m = 50, 40
    t = np.arange(p * m + 17)  # 17 samples before the newest whole periods
    periodic = np.column_stack([np.sin(2 * np.pi * 3 * t / p), np.cos(2 * np.pi * 7 * t / p)])
    noise = rng.standard_normal((t.size, 2))
    res = remove_periodic(periodic + noise, p)
    assert res.shape == (p * m, 2)
    blocks = noise[17:].reshape(m, p, 2)
    kept = (blocks - blocks.mean(axis=0)).reshape(p * m, 2)  # the noise less its own average
    np.testing.assert_allclose(res, kept, atol=1e-12)
    assert res.std() == pytest.approx(math.sqrt(1 - 1 / m), rel=0.05)
    with pytest.raises(ValueError, match="2 whole periods"):
        remove_periodic(noise[:70], p)


def _result(modes: dict[str, tuple[float, float, float, float]]) -> IdentificationResult:
    return IdentificationResult(
        modes={k: Mode(k, f, z, fs, zs, 6, 0.0) for k, (f, z, fs, zs) in modes.items()},
        polynomial=None,
        zw_margin=None,
        zw_margin_std=None,
        hurwitz_margin=None,
        hurwitz_margin_std=None,
        torsion_decay_rate=None,
        torsion_decay_rate_std=None,
        n_samples=6000,
        fs_hz=10.0,
    )


def test_compare_agrees_differs_or_has_nothing_to_compare() -> None:
    model = [(0.598, 0.032), (0.973, 0.007)]
    near = _result({"bending": (0.597, 0.035, 0.003, 0.01), "torsion": (0.974, 0.01, 0.002, 0.002)})
    assert compare(near, model).agree is True
    far = _result({"torsion": (0.90, 0.004, 0.002, 0.002)})  # 7.5 % off, 37 stds
    chk = compare(far, model)
    assert chk.agree is False and "torsion 0.900 Hz" in chk.message
    assert compare(_result({}), model).agree is None  # no lightly damped closed-loop mode
    assert compare(None, model, "30 s of steady dither, need 150 s").message.startswith("n/a (30 s")


def test_under_velocity_feedback_output_only_sees_the_closed_loop_the_model_predicts() -> None:
    """Bridge 2 at 38 m/s under velocity feedback eps 0.05, tau 3 (the closed loop keeps its
    resonances, 0.60 and 0.97 Hz), 0.1 / 0.2 mm resonance and 0.3 / 0.2 mm gain bands, one
    650 s record (seed 100): output-only SSI of the deck with the dither's periodic response
    taken out finds both closed-loop modes, within 5 % / 0.05 (or 3 std) of the theory's, and
    the cross-check against the identified control-on model says they agree."""
    br = load_bridge("flexible")
    hz = mode_frequencies_hz(br)
    dither = dither_parameters(
        hz["bending"], hz["torsion"], 1e-4, 2e-4, bending_gain_rms_m=3e-4, torsion_gain_rms_m=2e-4
    )
    rec = controlled_record(br, 38.0, 650.0, "velocity", 0.05, 3.0, seed=100, dither=dither)
    core = MonitorCore(
        MonitorConfig(expected_hz=hz, deck_rate_hz=100.0, window_s=600.0, identify_period_s=10.0)
    )
    feed_monitor(core, rec)
    chk = core.closed_check
    assert chk.agree is True, chk
    for kind, (f0, z0) in zip(
        ("bending", "torsion"), theory_modes(br, 38.0, "velocity", 0.05, 3.0), strict=True
    ):
        words = chk.values[f"{kind}_output_only"].replace(",", "").split()
        f, z, z_std = float(words[0]), float(words[5]), float(words[7])
        assert abs(f / f0 - 1.0) < 0.05, (kind, f, f0)
        assert abs(z - z0) <= max(0.05, 3 * z_std), (kind, z, z0)
    diags = {d.name: d for d in core.diagnostics()}
    assert diags["closed-loop cross-check"].level == 0
    assert diags["closed-loop cross-check"].message.startswith("agrees")
