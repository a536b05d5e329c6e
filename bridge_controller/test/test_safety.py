"""Each safety function with the fault that triggers it injected."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_controller.safety import NeutralRamp, UnstableGainsError, check_gains_stable
from bridge_controller.tendon import Mode, TendonConfig, TendonController

#: These tests exercise the servo, sensors and limits without the stays' slack protection.
NO_SLACK_LIMIT = {"t0_n": 0.0}

W_F = 8.589
K_STAY = 1.586e11 * 1.045e-2 / 54.95  # E0 A0 / l0 of Bridge 1, N/m
T0 = 2.77e6
SIN_PHI = math.sin(math.radians(33.69))


def _controller(**kw) -> TendonController:
    cfg = dict(sensor="velocity", eps=0.5, tau=2.0, omega_f_radps=W_F)
    cfg.update(kw)
    ctl = TendonController(TendonConfig(**{**NO_SLACK_LIMIT, **cfg}))
    ctl.activate()
    return ctl


def _drive(ctl, t, z, v, a, tension=None):
    out = []
    for k in range(len(t)):
        ten = None if tension is None else tension[k]
        out.append(ctl.update(float(t[k]), float(z[k]), float(v[k]), float(a[k]), ten))
    return out


# -- eq 135 ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("sensor", "eps", "tau", "ok"),
    [
        ("acceleration", 0.1, 10.0, True),
        ("acceleration", 0.1, -1.0, False),
        ("acceleration", -0.1, 1.0, False),
        ("velocity", 0.5, 0.3, True),
        ("velocity", 0.5, -0.3, False),
        ("displacement", 1.0, -15.0, True),
        ("displacement", 1.0, 15.0, False),
        ("displacement", -1.0, -15.0, False),
    ],
)
def test_gains_outside_eq135_refused_at_construction(sensor, eps, tau, ok) -> None:
    cfg = TendonConfig(**NO_SLACK_LIMIT, sensor=sensor, eps=eps, tau=tau, omega_f_radps=W_F)
    if ok:
        TendonController(cfg)
    else:
        with pytest.raises(UnstableGainsError, match="eq 135") as err:
            TendonController(cfg)
        assert isinstance(err.value, ValueError)
        assert sensor in str(err.value)


def test_gains_outside_eq135_refused_on_change_and_old_gains_kept() -> None:
    ctl = _controller(sensor="acceleration", eps=0.1, tau=10.0)
    before = ctl.gains
    with pytest.raises(UnstableGainsError, match="tau >= 0"):
        ctl.set_nondimensional_gains(0.1, -10.0, W_F)
    with pytest.raises(UnstableGainsError, match="eps >= 0"):
        ctl.set_gains(-1.0, 0.1)
    assert ctl.gains == before
    ctl.set_nondimensional_gains(0.2, 5.0, W_F)
    assert ctl.gains == pytest.approx((0.2 * W_F, 5.0 / W_F**2))


def test_nonfinite_gains_refused() -> None:
    with pytest.raises(UnstableGainsError, match="finite"):
        check_gains_stable("velocity", math.nan, 1.0)


# -- stroke, velocity, anti-windup ----------------------------------------------------------
def test_stroke_limit_with_anti_windup() -> None:
    """A long saturating input keeps |S| at the stroke; on reversal the ram leaves it at once."""
    ctl = _controller(
        sensor="displacement",
        r1_per_s=5.0,
        r0=-2.0,
        eps=None,
        tau=None,
        stroke_m=0.05,
        velocity_mps=10.0,
    )
    dt = 0.01
    t = np.arange(400) * dt
    z = np.where(t < 2.0, 0.2, -0.2)  # nu = -z: -0.2 then +0.2; S target R0 nu = +0.4 / -0.4
    cmds = _drive(ctl, t, z, np.zeros_like(t), np.zeros_like(t))
    s = np.array([c.ram_displacement_m for c in cmds])
    assert np.max(np.abs(s)) <= 0.05 + 1e-15
    assert s[199] == pytest.approx(0.05)
    assert "stroke" in cmds[150].limited
    # no windup: one sample after the reversal the ram already moves off the stop
    assert s[201] < s[199]
    # and it reaches the other stop within the servo's own time constant scale
    assert s[260] == pytest.approx(-0.05)
    assert ctl.stats.limited["stroke"] > 100


def test_velocity_limit() -> None:
    ctl = _controller(
        sensor="displacement",
        r1_per_s=50.0,
        r0=-1.0,
        eps=None,
        tau=None,
        stroke_m=1.0,
        velocity_mps=0.1,
    )
    dt = 0.01
    t = np.arange(400) * dt
    z = np.where(t < 0.2, 0.0, -0.3)  # step: nu = 0.3 m, target S = -0.3 m
    cmds = _drive(ctl, t, z, np.zeros_like(t), np.zeros_like(t))
    s = np.array([c.ram_displacement_m for c in cmds])
    v = np.array([c.ram_velocity_mps for c in cmds])
    assert np.max(np.abs(np.diff(s))) <= 0.1 * dt + 1e-15
    assert np.max(np.abs(v)) <= 0.1
    assert any("velocity" in c.limited for c in cmds)
    assert s[-1] == pytest.approx(-0.3, abs=1e-6)  # gets there, just slower


# -- stay slack ------------------------------------------------------------------------------
def _slack_controller(fraction: float) -> TendonController:
    return _controller(
        sensor="displacement",
        r1_per_s=20.0,
        r0=-3.0,
        eps=None,
        tau=None,
        stroke_m=0.5,
        velocity_mps=5.0,
        t0_n=T0,
        stay_stiffness_npm=K_STAY,
        sin_phi=SIN_PHI,
        slack_fraction=fraction,
    )


def test_slack_protection_from_measured_tension() -> None:
    """The stay is near slack (measured dT = -0.45 T0) and the servo wants to unload it more."""
    ctl = _slack_controller(0.5)
    dt = 0.01
    t = np.arange(200) * dt
    z = np.full_like(t, -0.02)  # nu = +0.02 -> servo target S = -0.06 m: unloads the stay
    s_prev = 0.0
    for k in range(len(t)):
        tension = T0 - 0.45 * T0 + K_STAY * s_prev  # the measured tension follows the ram
        cmd = ctl.update(float(t[k]), float(z[k]), 0.0, 0.0, tension)
        s_prev = cmd.ram_displacement_m
        dT_next = -0.45 * T0 + K_STAY * s_prev
        assert abs(dT_next) <= 0.5 * T0 * (1 + 1e-12)
    assert "slack" in cmd.limited
    assert s_prev == pytest.approx(-0.05 * T0 / K_STAY, rel=1e-9)
    # without the protection the servo would go much further
    free = _controller(sensor="displacement", r1_per_s=20.0, r0=-3.0, eps=None, tau=None)
    for k in range(len(t)):
        free_cmd = free.update(float(t[k]), float(z[k]), 0.0, 0.0)
    assert K_STAY * free_cmd.ram_displacement_m - 0.45 * T0 < -0.5 * T0


def test_slack_protection_from_stay_model() -> None:
    """No load cell (NaN -> node passes None): dT from k (nu sin(phi) + S)."""
    ctl = _slack_controller(0.2)
    nu = 0.01  # the servo target S = -0.03 m would give dT = k (nu sin(phi) + S) = -0.27 T0
    assert K_STAY * (nu * SIN_PHI - 3.0 * nu) < -0.2 * T0
    cmds = [ctl.update(0.01 * k, -nu, 0.0, 0.0, None) for k in range(100)]
    last = cmds[-1]
    dT = K_STAY * (nu * SIN_PHI + last.ram_displacement_m)
    assert dT == pytest.approx(-0.2 * T0, rel=1e-9)
    assert last.tension_delta_n == pytest.approx(-0.2 * T0, rel=1e-9)
    assert "slack" in last.limited


def test_slack_warning_when_motion_alone_exceeds_fraction() -> None:
    """Inactive ram, anchorage far up: the stay is near slack; the command says so."""
    ctl = _slack_controller(0.3)
    ctl.deactivate()
    nu = -0.35 * T0 / (K_STAY * SIN_PHI)
    cmd = ctl.update(0.0, -nu, 0.0, 0.0, None)
    assert cmd.slack_warning and ctl.stats.slack_warnings == 1
    assert cmd.tension_delta_n == pytest.approx(-0.35 * T0)
    ok = ctl.update(0.01, 0.0, 0.0, 0.0, None)
    assert not ok.slack_warning


@pytest.mark.parametrize("nu", [0.02, -0.001], ids=["law-unloads-further", "law-loads-less"])
def test_slack_protection_never_drives_the_ram_against_its_law(nu: float) -> None:
    """The deck alone has the stay past the bound (measured dT = -0.35 T0 with the ram at
    neutral, bound 0.3 T0). The protection does not make the ram fight the deck to restore the
    bound (that fed a limit cycle under velocity feedback): a law that would unload the stay
    further is held at neutral, and one that loads it, even by less than the bound asks, runs
    as it would without the protection."""
    ctl = _slack_controller(0.3)
    free = _controller(sensor="displacement", r1_per_s=20.0, r0=-3.0, eps=None, tau=None)
    s_prev = 0.0
    for k in range(100):
        tension = T0 - 0.35 * T0 + K_STAY * s_prev  # the measured tension follows the ram
        cmd = ctl.update(0.01 * k, -nu, 0.0, 0.0, tension)
        s_prev = cmd.ram_displacement_m
        free_cmd = free.update(0.01 * k, -nu, 0.0, 0.0)
        assert cmd.slack_warning
    if nu > 0:
        assert free_cmd.ram_displacement_m < -0.01  # the law would unload the stay
        assert cmd.ram_displacement_m == pytest.approx(0.0, abs=1e-12)
        assert "slack" in cmd.limited
    else:
        assert 0.0 < free_cmd.ram_displacement_m < 0.05 * T0 / K_STAY  # less than the bound asks
        assert cmd.ram_displacement_m == pytest.approx(free_cmd.ram_displacement_m, rel=1e-12)
        assert "slack" not in cmd.limited


# -- sample validation -----------------------------------------------------------------------
def test_nonfinite_out_of_order_duplicate_rejected_and_counted() -> None:
    ctl = _controller()
    c0 = ctl.update(0.00, 0.0, 0.01, 0.0)
    c1 = ctl.update(0.01, 0.0, 0.02, 0.0)
    bad = [
        ctl.update(0.02, 0.0, math.nan, 0.0),  # nonfinite quantity the sensor uses
        ctl.update(0.03, 0.0, math.inf, 0.0),
        ctl.update(math.nan, 0.0, 0.01, 0.0),  # nonfinite stamp
        ctl.update(0.04, 0.0, 0.01, 0.0, math.inf),  # nonfinite tension
        ctl.update(0.01, 0.0, 0.03, 0.0),  # duplicate stamp
        ctl.update(0.005, 0.0, 0.03, 0.0),  # out of order
    ]
    assert c0.accepted and c1.accepted
    assert [b.reject_reason for b in bad] == [
        "nonfinite",
        "nonfinite",
        "nonfinite",
        "nonfinite",
        "duplicate",
        "out_of_order",
    ]
    assert ctl.mode == Mode.HOLD
    assert all(b.ram_velocity_mps == 0.0 for b in bad[:2])
    assert all(b.ram_displacement_m == c1.ram_displacement_m for b in bad)
    c = ctl.counters
    assert (c.accepted, c.nonfinite, c.duplicate, c.out_of_order) == (2, 4, 1, 1)
    assert c.rejected == 6
    good = ctl.update(0.05, 0.0, 0.02, 0.0)
    assert good.accepted and ctl.mode == Mode.ACTIVE
    assert all(math.isfinite(x.ram_displacement_m) for x in [*bad, good])


def test_unused_channel_may_be_nan() -> None:
    """A NaN in a quantity the sensor does not use (e.g. tension: NaN = no load cell) is ignored
    by the validator only if the caller passes None; the node does that for stay_tension_n."""
    ctl = _controller(sensor="acceleration", eps=0.1, tau=10.0)
    assert ctl.update(0.0, math.nan, math.nan, 0.1).accepted


# -- watchdog --------------------------------------------------------------------------------
def test_watchdog_fault_smooth_return_and_recovery() -> None:
    ctl = _controller(
        sensor="displacement",
        r1_per_s=5.0,
        r0=-1.0,
        eps=None,
        tau=None,
        velocity_mps=0.05,
        watchdog_timeout_s=0.2,
        neutral_ramp_s=0.5,
        recovery_samples=3,
    )
    dt = 0.01
    for k in range(400):
        cmd = ctl.update(k * dt, -0.1, 0.0, 0.0)  # nu = 0.1 -> S -> -0.1
    s_last = cmd.ram_displacement_m
    assert s_last == pytest.approx(-0.1, rel=1e-3) and ctl.mode == Mode.ACTIVE
    t_last = 399 * dt
    assert ctl.check(t_last + 0.1) is None  # within the timeout
    now = np.arange(t_last + 0.21, t_last + 10.0, dt)
    answers = [ctl.check(float(x)) for x in now]
    assert ctl.mode == Mode.FAULT and ctl.stats.faults == 1
    ramp = [c for c in answers if c is not None]
    n = len(ramp)
    assert all(c is not None for c in answers[:n]) and all(c is None for c in answers[n:])
    assert n < len(answers)  # once at neutral, the watchdog stops publishing
    assert ctl.transitions[-1].new == Mode.FAULT and "watchdog" in ctl.transitions[-1].reason
    s = np.array([c.ram_displacement_m for c in ramp])
    v = np.array([c.ram_velocity_mps for c in ramp])
    assert all(c.mode == Mode.FAULT for c in ramp)
    assert np.all(np.diff(np.abs(s)) <= 1e-15)  # monotone towards neutral
    assert np.max(np.abs(v)) <= 0.05 + 1e-12  # within the velocity limit
    assert abs(s[0] - s_last) < 0.05 * 0.02  # no jump at the start of the ramp
    assert s[-1] == 0.0 and v[-1] == 0.0  # reaches neutral exactly
    # valid data again: FAULT for recovery_samples - 1 samples, then ACTIVE from neutral
    t0 = t_last + 10.0
    rec = [ctl.update(t0 + k * dt, -0.1, 0.0, 0.0) for k in range(5)]
    assert [c.mode for c in rec[:2]] == [Mode.FAULT, Mode.FAULT]
    assert rec[2].mode == Mode.ACTIVE and rec[2].ram_displacement_m == 0.0
    assert rec[4].ram_displacement_m < 0.0  # control resumes


def test_gap_between_samples_faults_without_check() -> None:
    """If nobody called check() during a gap longer than the timeout, update() faults."""
    ctl = _controller(watchdog_timeout_s=0.2, recovery_samples=2)
    ctl.update(0.0, 0.0, 0.0, 0.0)
    ctl.update(0.01, 0.0, -0.01, 0.0)
    cmd = ctl.update(1.0, 0.0, -0.01, 0.0)
    assert cmd.mode == Mode.FAULT
    assert ctl.update(1.01, 0.0, -0.01, 0.0).mode == Mode.ACTIVE


def test_rejected_samples_do_not_feed_the_watchdog() -> None:
    ctl = _controller(watchdog_timeout_s=0.2)
    ctl.update(0.0, 0.0, 0.01, 0.0)
    cmds = [ctl.update(0.01 * k, 0.0, math.nan, 0.0) for k in range(1, 40)]
    assert cmds[5].mode == Mode.HOLD
    assert cmds[-1].mode == Mode.FAULT


def test_neutral_ramp_shape() -> None:
    r = NeutralRamp(1.0, 0.2, velocity_limit_mps=0.1, min_duration_s=0.5)
    assert r.duration_s == pytest.approx(math.pi * 0.2 / 0.2)
    assert r(1.0) == (0.2, -0.0)
    t = np.linspace(1.0, 1.0 + r.duration_s, 101)
    v = np.array([r(x)[1] for x in t])
    assert np.max(np.abs(v)) == pytest.approx(0.1, rel=1e-3)
    assert r(1.0 + r.duration_s + 1.0) == (0.0, 0.0)
