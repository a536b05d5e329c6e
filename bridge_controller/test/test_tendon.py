"""TendonController: signs, modes, activation, determinism, simulator adapter, YAML params."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_controller.params import (
    config_from_params,
    default_config_path,
    load_tendon_yaml,
    tendon_configs,
)
from bridge_controller.safety import UnstableGainsError
from bridge_controller.schema import TENDON
from bridge_controller.servo import gains_from_nondimensional
from bridge_controller.tendon import Mode, SimulatorTendon, TendonConfig, TendonController
from bridge_graph.contract import CABLES

W_F = 8.589


def _ctl(**kw) -> TendonController:
    cfg = dict(sensor="velocity", eps=0.5, tau=2.0, omega_f_radps=W_F)
    cfg.update(kw)
    return TendonController(TendonConfig(**cfg))


def test_physical_sign_downward_motion_adds_tension_with_velocity_feedback() -> None:
    """Deck moving DOWN (z_up velocity < 0, stretching the stay): tau > 0 velocity feedback
    commands a positive ram displacement (more tension, pulling the deck back up)."""
    ctl = _ctl()
    ctl.activate()
    cmds = [ctl.update(0.01 * k, -0.001 * k, -0.1, 0.0) for k in range(50)]
    assert all(c.ram_displacement_m > 0.0 for c in cmds[1:])
    assert cmds[1].ram_velocity_mps > 0.0
    # opposite motion, opposite command
    ctl2 = _ctl()
    ctl2.activate()
    up = [ctl2.update(0.01 * k, 0.001 * k, 0.1, 0.0) for k in range(50)]
    assert up[-1].ram_displacement_m == pytest.approx(-cmds[-1].ram_displacement_m)


def test_inactive_until_activated_then_bumpless_start() -> None:
    ctl = _ctl()
    assert ctl.mode == Mode.INACTIVE
    cmds = [ctl.update(0.01 * k, 0.0, math.sin(k / 10), 0.0) for k in range(30)]
    assert all(c.ram_displacement_m == 0.0 and c.mode == Mode.INACTIVE for c in cmds)
    ctl.activate()
    first = ctl.update(0.30, 0.0, math.sin(3.0), 0.0)
    assert first.mode == Mode.ACTIVE and first.ram_displacement_m == 0.0  # starts at neutral
    assert ctl.transitions[-1].reason == "activated"


def test_deactivate_returns_smoothly_to_neutral() -> None:
    ctl = _ctl(velocity_mps=0.05, neutral_ramp_s=0.5)
    ctl.activate()
    for k in range(300):
        cmd = ctl.update(0.01 * k, 0.0, -0.2, 0.0)  # constant downward velocity: S -> +R0 0.2
    s0 = cmd.ram_displacement_m
    assert s0 > 0.005
    ctl.deactivate()
    assert ctl.mode == Mode.INACTIVE
    out = [ctl.update(3.0 + 0.01 * k, 0.0, -0.2, 0.0) for k in range(300)]
    s = np.array([c.ram_displacement_m for c in out])
    assert abs(s[0] - s0) < 0.05 * 0.01 + 1e-12
    assert np.all(np.diff(s) <= 0.0) and s[-1] == 0.0
    assert max(abs(c.ram_velocity_mps) for c in out) <= 0.05 + 1e-12


def test_same_inputs_same_outputs_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    t = np.cumsum(0.005 * (1 + 0.3 * rng.uniform(-1, 1, 500)))
    x = rng.normal(size=(500, 3))

    def run():
        ctl = _ctl(sensor="acceleration", eps=0.1, tau=10.0)
        ctl.activate()
        return [ctl.update(*map(float, (t[k], *x[k]))) for k in range(500)]

    a, b = run(), run()
    assert [(c.ram_displacement_m, c.ram_velocity_mps) for c in a] == [
        (c.ram_displacement_m, c.ram_velocity_mps) for c in b
    ]


def test_simulator_adapter_protocol() -> None:
    ctl = _ctl()
    sim = SimulatorTendon(ctl)
    assert ctl.mode == Mode.ACTIVE
    s = [sim.update(0.01 * k, 0.0, -0.1, 0.0, 2.772e6) for k in range(10)]
    assert isinstance(s[-1], float) and s[-1] == sim.last_command.ram_displacement_m
    assert sim.ram_velocity_mps == sim.last_command.ram_velocity_mps


def test_config_needs_one_gain_form() -> None:
    with pytest.raises(ValueError, match="not both"):
        TendonConfig(eps=0.1, tau=1.0, omega_f_radps=W_F, r1_per_s=1.0, r0=1.0).validate()
    with pytest.raises(ValueError, match="gains missing"):
        TendonConfig().validate()
    with pytest.raises(ValueError, match="hold"):
        TendonConfig(r1_per_s=1.0, r0=1.0, hold="linear").validate()


def test_packaged_yaml_gives_four_valid_tendons() -> None:
    assert default_config_path().is_file()
    per_cable = load_tendon_yaml()
    assert set(per_cable) == set(CABLES)
    assert all(per_cable[c]["cable"] == c for c in CABLES)
    cfgs = tendon_configs()
    r1, r0 = gains_from_nondimensional(0.1, 10.0, 8.589)
    for cfg in cfgs.values():
        assert cfg.gains() == pytest.approx((r1, r0))
        assert cfg.sensor == "acceleration"
    # every key of the file is a declared parameter
    names = set(TENDON.names)
    assert set(per_cable["a_left"]) <= names


def test_overrides_and_validation_messages() -> None:
    cfgs = tendon_configs(overrides={"sensor": "displacement", "eps": 1.0, "tau": -15.0})
    assert cfgs["b_right"].sensor == "displacement"
    with pytest.raises(UnstableGainsError, match="eq 135"):
        tendon_configs(overrides={"sensor": "displacement", "eps": 1.0, "tau": 15.0})
    with pytest.raises(ValueError, match="expected one of"):
        TENDON.check("sensor", "strain")
    with pytest.raises(ValueError, match=r"in \[0, 1000\]"):
        TENDON.check("eps", -1.0)
    direct = config_from_params({"gain_form": "direct", "r1_per_s": 2.0, "r0": 0.5})
    assert direct.gains() == (2.0, 0.5)


def test_simulator_tendons_factory() -> None:
    from bridge_controller.params import simulator_tendons

    tendons = simulator_tendons({"sensor": "velocity", "eps": 0.5, "tau": 0.3})
    assert [t.controller.name for t in tendons] == list(CABLES)
    assert all(t.controller.mode == Mode.ACTIVE and not t.passive for t in tendons)
    assert tendons[0].controller.config.sensor == "velocity"


def test_activated_before_its_first_sample_it_waits_instead_of_faulting() -> None:
    """Activated at receipt time 100 s with no stream yet: 30 s of watchdog checks leave it
    ACTIVE at rest; once samples flow it controls, and when they stop the watchdog faults it at
    a time on the sample clock (not the receipt clock it was activated in)."""
    ctl = _ctl(watchdog_timeout_s=0.5)
    ctl.activate(now_s=100.0)
    assert all(ctl.check(100.0 + 0.1 * k) is None for k in range(300))
    assert ctl.mode == Mode.ACTIVE and ctl.awaiting_first_sample
    for k in range(50):  # samples stamped from t = 0 s, received from 130 s on
        ctl.update(0.01 * k, 0.0, -0.1, 0.0, received_s=130.0 + 0.01 * k)
    assert not ctl.awaiting_first_sample and ctl.mode == Mode.ACTIVE
    ctl.check(131.5)  # 1.01 s after the last sample: watchdog
    assert ctl.mode == Mode.FAULT
    assert ctl.transitions[-1].t_s == pytest.approx(0.49 + 0.5)  # sample clock
