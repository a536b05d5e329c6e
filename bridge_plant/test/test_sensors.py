"""Sensor noise (bridge_plant.sensors): off is the plant as it was, on has the stated statistics.

Checks: with the noise off the measured outputs ARE the true ones (simulator records, tendon
inputs, outputs()); with it on each channel's error has the per-sample std density sqrt(fs/2)
and the mean bias (within sampling error), the measured values lie on the quantization grid,
the step and block engines draw the same noise, the true physics (sigma_Z, power, loads) of a
passive run does not change, active tendons see the noise, and bad values are refused in one
line naming the value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_graph.contract import CABLES, G_MPS2
from bridge_plant.bridge import load_bridge
from bridge_plant.modal import CHANNEL_ROWS
from bridge_plant.sensors import (
    CHANNELS,
    ChannelNoise,
    SensorNoise,
    SensorNoiseConfig,
    SensorNoiseError,
)
from bridge_plant.simulator import make_tendons, run_simulation
from bridge_plant.timedomain import Plant

TYPICAL = SensorNoiseConfig.typical()


@pytest.fixture(scope="module")
def bridge():
    return load_bridge("flexible")


def _row_config(config: SensorNoiseConfig, attr: str) -> np.ndarray:
    """The per-row value of a ChannelNoise attribute (density, bias, quantum)."""
    out = np.zeros(20)
    for ch, sl in CHANNEL_ROWS.items():
        out[sl] = getattr(config.channel(ch), attr)
    return out


def test_noise_off_is_the_true_output(bridge):
    """Off (default or explicit): measured IS true; records, outputs and the run are unchanged."""
    plant = Plant(bridge, rate_hz=100.0, seed=4, wind=40.0)
    assert not plant.noisy and plant.sensor_noise.label == "off"
    for k in range(50):
        assert plant.y_measured is plant.y and plant.y_measured_list is plant.y_list
        o = plant.outputs()
        assert o == plant.outputs(measured=False)
        assert o.anchorage["b_left"].tension_n == plant.t0_n + plant.y_list[14]
        plant.step({"a_left": 1e-3 * math.sin(0.1 * k)})
    Y, Ym = plant.run_passive_measured(30, [0.0, 1e-3, 0.0, 0.0])
    assert Ym is Y and plant.y_measured is plant.y
    for engine, sensor in (("step", "acceleration"), ("block", "none")):
        kw = dict(sensor=sensor, seed=3, rate_hz=100.0, engine=engine, record=True)
        r0, rec0 = run_simulation(bridge, 45.0, 2.0, **kw)
        r1, rec1 = run_simulation(bridge, 45.0, 2.0, sensor_noise=SensorNoiseConfig.off(), **kw)
        assert rec0["y"] is rec0["y_true"]
        assert np.array_equal(rec0["y"], rec1["y"])
        a, b = r0.to_dict(), r1.to_dict()
        a.pop("wall_s")
        b.pop("wall_s")
        assert a == b and a["sensor_noise"] == "off"


def test_step_records_equal_a_plant_stepped_here(bridge):
    """The step engine's record (measured, noise on) and the tendons' inputs are the plant's."""
    rate = 100.0
    _, rec = run_simulation(
        bridge,
        45.0,
        1.0,
        sensor="velocity",
        eps=0.5,
        tau=0.3,
        seed=6,
        rate_hz=rate,
        engine="step",
        tendon_kind="ideal",
        record=True,
        sensor_noise=TYPICAL,
    )
    plant = Plant(bridge, rate_hz=rate, seed=6, wind=45.0, sensor_noise=TYPICAL)
    tendons = make_tendons(bridge, "velocity", 0.5, 0.3, rate, "ideal")
    for k in range(int(rate)):
        y = plant.y_measured_list
        s = [
            t.update(plant.t_s, y[c], y[4 + c], y[8 + c], plant.t0_n + y[12 + c])
            for c, t in enumerate(tendons)
        ]
        assert plant.step(np.array(s))
        assert np.array_equal(rec["y"][k], plant.y_measured)
        assert np.array_equal(rec["y_true"][k], plant.y)


def test_noise_statistics_bias_and_grid(bridge):
    """Error std = density sqrt(fs/2), mean = bias (4 standard errors); values on the grid."""
    rate, n = 100.0, 40_000
    plant = Plant(bridge, rate_hz=rate, seed=1, wind=35.0, sensor_noise=TYPICAL)
    Y, Ym = plant.run_passive_measured(n)
    assert Y.shape == Ym.shape == (n, 20)
    err = Ym - Y
    sigma = _row_config(TYPICAL, "density") * math.sqrt(rate / 2)
    bias = _row_config(TYPICAL, "bias")
    q = _row_config(TYPICAL, "quantum")
    assert np.all(sigma > 0) and np.all(q > 0)
    # quantization adds q^2/12 of variance (< 0.01 % of sigma^2 here)
    expected = np.sqrt(sigma**2 + q**2 / 12)
    np.testing.assert_allclose(err.std(axis=0), expected, rtol=4 / math.sqrt(2 * n))
    assert np.all(np.abs(err.mean(axis=0) - bias) < 4 * sigma / math.sqrt(n))
    steps = Ym / q
    assert np.max(np.abs(steps - np.round(steps))) < 1e-6
    # channels are independent: no two rows' errors correlate
    corr = np.corrcoef(err.T)
    assert np.max(np.abs(corr - np.eye(20))) < 4 / math.sqrt(n)
    # published tension T0 + dT is on the grid of the load cell, T0 included
    o = plant.outputs()
    for c in CABLES:
        t = o.anchorage[c].tension_n / TYPICAL.stay_tension.quantum
        assert abs(t - round(t)) < 1e-6
    assert (
        o.anchorage["a_left"].tension_n
        != plant.outputs(measured=False).anchorage["a_left"].tension_n
    )


def test_quantization_alone_rounds_to_the_nearest_step():
    cfg = SensorNoiseConfig(deck_displacement=ChannelNoise(quantum=1e-3))
    noise = SensorNoise(cfg, 100.0, 0, CHANNEL_ROWS, 20)
    y = np.linspace(-0.0123, 0.0177, 20 * 7).reshape(7, 20)
    m = noise.measure(y)
    assert np.array_equal(m[:, :16], y[:, :16]) and np.array_equal(m[:, 18:], y[:, 18:])
    np.testing.assert_allclose(m[:, 16:18], np.round(y[:, 16:18] * 1e3) / 1e3, rtol=0, atol=1e-15)
    assert np.all(np.abs(m[:, 16:18] - y[:, 16:18]) <= 0.5e-3 + 1e-15)


def test_step_and_block_draw_the_same_noise(bridge):
    """Per-sample stepping and run_passive give the same measured values (to rounding)."""
    p1 = Plant(bridge, rate_hz=100.0, seed=9, wind=40.0, sensor_noise=TYPICAL)
    p2 = Plant(bridge, rate_hz=100.0, seed=9, wind=40.0, sensor_noise=TYPICAL)
    assert np.array_equal(p1.y_measured, p2.y_measured)  # sample 0
    rows = []
    for _ in range(500):
        p1.step()
        rows.append(p1.y_measured)
    _, Ym = p2.run_passive_measured(500)
    # the true outputs agree to ~1e-12: a value may round to the neighbouring step
    np.testing.assert_allclose(
        Ym, np.array(rows), rtol=0, atol=1.0001 * _row_config(TYPICAL, "quantum").max()
    )
    assert np.mean(Ym == np.array(rows)) > 0.99
    assert np.array_equal(p1.y_measured_list, p1.y_measured.tolist())


def test_true_physics_unchanged_and_tendons_see_the_noise(bridge):
    """Passive: sigma_Z, loads and true outputs are the same with the noise on (same seed)."""
    kw = dict(seed=5, rate_hz=100.0, record=True)
    for engine in ("block", "step"):
        off, rec_off = run_simulation(bridge, 42.0, 10.0, engine=engine, **kw)
        on, rec_on = run_simulation(bridge, 42.0, 10.0, engine=engine, sensor_noise=TYPICAL, **kw)
        assert on.sigma_z_m == off.sigma_z_m and on.sensor_noise == "typical"
        assert np.array_equal(rec_on["y_true"], rec_off["y"])
        assert not np.array_equal(rec_on["y"], rec_on["y_true"])
    # active tendons answer the measured values: the run changes (but stays close)
    kw = dict(sensor="acceleration", eps=0.1, tau=10.0, seed=5, rate_hz=100.0, tendon_kind="ideal")
    off, _ = run_simulation(bridge, 42.0, 10.0, **kw)
    on, _ = run_simulation(bridge, 42.0, 10.0, sensor_noise=TYPICAL, **kw)
    assert on.sigma_z_m != off.sigma_z_m
    assert on.sigma_z_m == pytest.approx(off.sigma_z_m, rel=0.05)


@pytest.mark.parametrize(
    "values, needle",
    [
        ({("anchorage_acceleration", "density"): -1.0}, "anchorage_acceleration.density"),
        ({("stay_tension", "bias"): math.inf}, "stay_tension.bias"),
        ({("deck_velocity", "quantum"): math.nan}, "deck_velocity.quantum"),
        ({("deck_displacement", "quantum"): -1e-3}, "deck_displacement.quantum"),
        ({("deck_displacement", "gain"): 1.0}, "gain"),
        ({("wind", "bias"): 1.0}, "wind"),
    ],
)
def test_bad_values_are_refused_in_one_line(values, needle):
    with pytest.raises(SensorNoiseError) as exc:
        TYPICAL.with_values(values)
    msg = str(exc.value)
    assert needle in msg and "\n" not in msg


def test_bad_config_and_preset_are_refused():
    with pytest.raises(SensorNoiseError, match="anchorage_velocity.density"):
        SensorNoiseConfig(anchorage_velocity=ChannelNoise(density=-1.0))
    with pytest.raises(SensorNoiseError, match="sensor noise must be one of off, typical"):
        SensorNoiseConfig.preset("loud")


def test_presets_and_labels():
    assert SensorNoiseConfig.preset("off").is_off and SensorNoiseConfig().label == "off"
    assert SensorNoiseConfig.preset("typical") == TYPICAL and TYPICAL.label == "typical"
    assert all(not TYPICAL.channel(ch).is_off for ch in CHANNELS)
    # negative bias is allowed; one override makes it custom
    custom = TYPICAL.with_values({("stay_tension", "bias"): -2e3})
    assert custom.stay_tension == ChannelNoise(300.0, -2e3, 100.0) and custom.label == "custom"
    assert custom.anchorage_acceleration == TYPICAL.anchorage_acceleration
    # 50 ug/sqrt(Hz), 24 bits over +-2 g
    assert TYPICAL.anchorage_acceleration.density == pytest.approx(50e-6 * G_MPS2)
    assert TYPICAL.anchorage_acceleration.quantum == pytest.approx(4 * G_MPS2 / 2**24)
