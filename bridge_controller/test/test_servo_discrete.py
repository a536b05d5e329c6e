"""The discrete servo is the exact solution of eq 12-15 between irregular stamps, and its
frequency response is the analysis's servo_transfer (eq 38) in the limit dt -> 0."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bridge_controller.servo import (
    DiscreteServo,
    _exp_coefficients,
    discrete_servo_frequency_response,
    gains_from_nondimensional,
    servo_transfer,
)
from bridge_controller.tendon import TendonConfig, TendonController

#: These tests exercise the servo, sensors and limits without the stays' slack protection.
NO_SLACK_LIMIT = {"t0_n": 0.0}

W_F = 8.589  # Bridge 1 torsional frequency, rad/s


def _irregular_stamps(n: int, dt: float, jitter: float, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(dt * (1.0 + jitter * rng.uniform(-1.0, 1.0, n)))


@pytest.mark.parametrize("hold", ["foh", "zoh"])
def test_step_is_exact_solution_for_held_input_on_irregular_stamps(hold: str) -> None:
    """Against an ODE solver integrating dS/dt = R1 (R0 u(t) - S) with the held input."""
    r1, r0 = 3.0, 0.7
    t = _irregular_stamps(60, 0.05, 0.6)
    u = np.sin(2.0 * t) + 0.3 * np.cos(7.0 * t)
    servo = DiscreteServo(r1, r0, hold)
    servo.start(u[0])
    ours = [0.0]
    for k in range(1, len(t)):
        ours.append(servo.step(t[k] - t[k - 1], u[k]))

    def held(tt: float) -> float:
        k = min(np.searchsorted(t, tt, side="right") - 1, len(t) - 2)
        if hold == "zoh":
            return u[k]
        return u[k] + (u[k + 1] - u[k]) * (tt - t[k]) / (t[k + 1] - t[k])

    sol = solve_ivp(
        lambda tt, s: r1 * (r0 * held(tt) - s),
        (t[0], t[-1]),
        [0.0],
        t_eval=t,
        rtol=1e-11,
        atol=1e-13,
        max_step=0.005,
    )
    np.testing.assert_allclose(ours, sol.y[0], atol=2e-8)


def test_small_x_series_joins_closed_form() -> None:
    """The series used for small R1 dt agrees with the closed form where both are accurate."""
    for x in (9.9e-4, 1.01e-3):
        a, b_now, b_prev = _exp_coefficients(x)
        assert b_now + b_prev == pytest.approx(1.0 - a, rel=1e-12)
    lo, hi = _exp_coefficients(0.999999e-3), _exp_coefficients(1.000001e-3)
    np.testing.assert_allclose(lo, hi, rtol=1e-5)
    assert _exp_coefficients(0.0) == (1.0, 0.0, 0.0)


def test_zero_loop_gain_means_no_control_and_bad_dt_raises() -> None:
    servo = DiscreteServo(0.0, 5.0)
    servo.start(1.0)
    assert servo.step(0.1, 3.0) == 0.0
    with pytest.raises(ValueError, match="dt > 0"):
        servo.step(0.0, 1.0)
    with pytest.raises(ValueError, match="hold"):
        DiscreteServo(1.0, 1.0, hold="cubic")


def _steady_state_response(
    sensor: str, r1: float, r0: float, w: float, dt: float, hold: str, output: str = "state"
) -> complex:
    """Drive a TendonController with nu = cos(w t) (REP-103 inputs); fit S = Re(H e^{jwt})."""
    ctl = TendonController(
        TendonConfig(
            **NO_SLACK_LIMIT,
            sensor=sensor,
            r1_per_s=r1,
            r0=r0,
            hold=hold,
            stroke_m=1e3,
            velocity_mps=1e3,
            ram_output=output,
        )
    )
    ctl.activate()
    n_settle = int(math.ceil(30.0 / r1 / dt))
    n = n_settle + int(math.ceil(6 * 2 * math.pi / w / dt))
    t = np.arange(n) * dt
    nu = np.cos(w * t)
    dnu = -w * np.sin(w * t)
    ddnu = -(w**2) * np.cos(w * t)
    s = np.array([ctl.update(t[k], -nu[k], -dnu[k], -ddnu[k]).ram_displacement_m for k in range(n)])
    tt, ss = t[n_settle:], s[n_settle:]
    basis = np.column_stack([np.cos(w * tt), -np.sin(w * tt)])
    (re, im), *_ = np.linalg.lstsq(basis, ss, rcond=None)
    return complex(re, im)


@pytest.mark.parametrize("sensor", ["acceleration", "velocity", "displacement"])
def test_controller_frequency_response_is_exact_discrete_servo(sensor: str) -> None:
    eps, tau = (0.5, 2.0) if sensor != "displacement" else (1.0, -15.0)
    r1, r0 = gains_from_nondimensional(eps, tau, W_F)
    w, dt = 0.9 * W_F, 0.02
    measured = _steady_state_response(sensor, r1, r0, w, dt, "foh")
    k = {"displacement": 0, "velocity": 1, "acceleration": 2}[sensor]
    h = discrete_servo_frequency_response(np.array([w]), dt, r1, r0, "foh")[0]
    expected = h * (1j * w) ** k
    assert abs(measured - expected) < 1e-8 * abs(expected)


@pytest.mark.parametrize(("hold", "order"), [("foh", 2), ("zoh", 1)])
def test_frequency_response_converges_to_servo_transfer(hold: str, order: int) -> None:
    """|H_dt(jw) - G(jw)| shrinks like dt**order: FOH second order, ZOH first order."""
    r1, r0 = gains_from_nondimensional(0.5, 2.0, W_F)
    w = W_F
    g = servo_transfer(1j * w, r1, r0, "acceleration")
    errors = [
        abs(_steady_state_response("acceleration", r1, r0, w, dt, hold) - g) / abs(g)
        for dt in (0.02, 0.01)
    ]
    assert errors[1] < (w * 0.01) ** order  # half-sample lag (zoh), interpolation (foh)
    ratio = errors[0] / errors[1]
    assert 2**order * 0.85 < ratio < 2**order * 1.15, (errors, ratio)


def test_formula_response_approaches_transfer_over_band() -> None:
    r1, r0 = gains_from_nondimensional(0.1, 10.0, W_F)
    w = np.linspace(0.5, 30.0, 50)
    g = servo_transfer(1j * w, r1, r0, "acceleration")
    for dt, tol in ((0.01, 1e-2), (0.001, 1e-4)):
        h = discrete_servo_frequency_response(w, dt, r1, r0, "foh") * (1j * w) ** 2
        assert np.max(np.abs(h - g) / np.abs(g)) < tol


@pytest.mark.parametrize(("output", "order"), [("interval_mean", 2), ("state", 1)])
def test_held_command_through_a_zoh_ram_converges_to_servo_transfer(output: str, order: int):
    """The plant holds each command over its interval (zero-order hold), whose fundamental
    response is (1 - e^{-jw dt})/(jw dt). Held value times that factor -> G(jw): second order
    for the interval mean (the default), first order (half-sample lag) for the end value S_k."""
    r1, r0 = gains_from_nondimensional(0.5, 2.0, W_F)
    w = W_F
    g = servo_transfer(1j * w, r1, r0, "acceleration")
    errors = []
    for dt in (0.02, 0.01):
        zoh = (1.0 - np.exp(-1j * w * dt)) / (1j * w * dt)
        h = _steady_state_response("acceleration", r1, r0, w, dt, "foh", output)
        errors.append(abs(h * zoh - g) / abs(g))
    ratio = errors[0] / errors[1]
    assert 2**order * 0.8 < ratio < 2**order * 1.2, (errors, ratio)
    assert errors[1] < (w * 0.01) ** order
