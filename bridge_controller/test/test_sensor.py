"""Sensor operators: the measured quantity is used as is; a filtered derivative only on request."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_controller.sensor import DerivativeFilter, SensorOperator, thesis_sign
from bridge_controller.servo import derivative_filter_transfer, loop_transfer, servo_transfer
from bridge_controller.tendon import TendonConfig, TendonController

#: These tests exercise the servo, sensors and limits without the stays' slack protection.
NO_SLACK_LIMIT = {"t0_n": 0.0}


def test_thesis_sign_is_down_positive() -> None:
    assert thesis_sign(0.2) == -0.2
    assert thesis_sign(None) is None


def test_accelerometer_value_used_as_is_not_differentiated() -> None:
    """With an acceleration sensor, S depends only on the acceleration channel."""
    cfg = dict(sensor="acceleration", eps=0.5, tau=2.0, omega_f_radps=8.589)
    a = TendonController(TendonConfig(**{**NO_SLACK_LIMIT, **cfg}))
    b = TendonController(TendonConfig(**{**NO_SLACK_LIMIT, **cfg}))
    a.activate()
    b.activate()
    rng = np.random.default_rng(1)
    for k in range(200):
        t = 0.01 * k
        acc = float(np.sin(5 * t))
        ca = a.update(t, float(rng.normal()), float(rng.normal()), acc)  # garbage disp/vel
        cb = b.update(t, None, None, acc)  # an IMU gives only acceleration
        assert ca.ram_displacement_m == cb.ram_displacement_m
        assert ca.ram_velocity_mps == cb.ram_velocity_mps


def test_missing_required_quantity_is_rejected_not_derived() -> None:
    ctl = TendonController(
        TendonConfig(**NO_SLACK_LIMIT, sensor="velocity", eps=0.5, tau=2.0, omega_f_radps=8.589)
    )
    ctl.activate()
    cmd = ctl.update(0.0, 0.1, None, 3.0)
    assert not cmd.accepted and cmd.reject_reason == "missing"
    assert ctl.counters.missing == 1


def test_derive_from_must_be_a_lower_quantity() -> None:
    with pytest.raises(ValueError, match="lower quantity"):
        SensorOperator("velocity", derive_from="acceleration")
    with pytest.raises(ValueError, match="lower quantity"):
        SensorOperator("displacement", derive_from="displacement")
    assert SensorOperator("acceleration", derive_from="displacement").derivative_order == 2


def test_derivative_filter_frequency_response() -> None:
    """y/x of the discrete filtered derivative equals jw/(1 + jw Tf) up to the FOH error."""
    tf, w, dt = 0.05, 6.0, 0.001
    f = DerivativeFilter(tf)
    t = np.arange(int(2.0 / dt)) * dt
    y = np.array([f.update(None if k == 0 else dt, math.cos(w * tk)) for k, tk in enumerate(t)])
    sel = t > 1.0  # 20 time constants
    basis = np.column_stack([np.cos(w * t[sel]), -np.sin(w * t[sel])])
    (re, im), *_ = np.linalg.lstsq(basis, y[sel], rcond=None)
    expected = 1j * w * derivative_filter_transfer(1j * w, tf, 1)
    assert abs(complex(re, im) - expected) < 1e-3 * abs(expected)


def test_derived_velocity_sensor_matches_loop_transfer() -> None:
    """A velocity sensor fed displacement only: S/nu -> servo_transfer / (1 + jw Tf)."""
    tf, w, dt = 0.02, 8.0, 0.001
    cfg = TendonConfig(
        **NO_SLACK_LIMIT,
        sensor="velocity",
        r1_per_s=4.0,
        r0=0.3,
        derive_from="displacement",
        derivative_filter_s=tf,
        stroke_m=1e3,
        velocity_mps=1e3,
        ram_output="state",
    )
    ctl = TendonController(cfg)
    ctl.activate()
    t = np.arange(int(8.0 / dt)) * dt
    s = np.array([ctl.update(tk, -math.cos(w * tk), None, None).ram_displacement_m for tk in t])
    sel = t > 5.0
    basis = np.column_stack([np.cos(w * t[sel]), -np.sin(w * t[sel])])
    (re, im), *_ = np.linalg.lstsq(basis, s[sel], rcond=None)
    expected = loop_transfer(1j * w, 4.0, 0.3, "velocity", tf, 1)
    assert abs(complex(re, im) - expected) < 1e-3 * abs(expected)
    # ... and the filter's lag is visible: without it the answer would be off by > 5 %
    assert abs(servo_transfer(1j * w, 4.0, 0.3, "velocity") - expected) > 0.05 * abs(expected)
