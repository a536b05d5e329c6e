"""Stamps the tendon cannot trust: one sample stamped an hour ahead of the tendon's clock is
rejected and counted without poisoning the validator (the valid samples after it are used); a
stream whose clock jumps back is followed again after `resync_samples` rejections; a stream
stamped ahead of the tendon's clock (the sensor's host's clock ahead) is never followed: FAULT
naming the lead, and back once the clocks agree; a stream stamped behind is used, its lag
shown; a gap ends in FAULT with the ram's return to neutral starting when the tendon learns of
it. The ram never steps: every change of its command stays within the velocity limit."""

from __future__ import annotations

import math

import pytest

from bridge_controller.tendon import Mode, TendonConfig, TendonController

RATE = 100.0
DT = 1.0 / RATE


def controller() -> TendonController:
    ctl = TendonController(
        TendonConfig(sensor="velocity", eps=0.5, tau=2.0, omega_f_radps=8.589, t0_n=0.0)
    )
    ctl.activate(0.0)
    return ctl


def sample(ctl: TendonController, t_s: float, k: int, received_s: float | None, bias=0.0):
    v = bias + 0.05 * math.sin(2 * math.pi * 0.9 * k * DT)
    return ctl.update(t_s, 0.0, v, 0.0, None, received_s=received_s)


def no_step(commands, ctl: TendonController) -> bool:
    s = [c.ram_displacement_m for c in commands]
    lim = ctl.config.velocity_mps * DT * (1 + 1e-9)
    return all(abs(b - a) <= lim for a, b in zip(s, s[1:], strict=False))


def test_a_sample_stamped_an_hour_ahead_is_rejected_and_does_not_poison() -> None:
    ctl = controller()
    cmds = [sample(ctl, k * DT, k, k * DT) for k in range(200)]
    bad = ctl.update(200 * DT + 3600.0, 0.0, 0.01, 0.0, None, received_s=200 * DT)
    assert not bad.accepted and bad.reject_reason == "future"
    assert bad.ram_displacement_m == cmds[-1].ram_displacement_m  # the ram holds still
    after = [sample(ctl, k * DT, k, k * DT) for k in range(200, 500)]
    assert all(c.accepted for c in after)  # 300 valid samples after it: all used
    c = ctl.counters
    assert (c.future, c.out_of_order, ctl.stats.faults) == (1, 0, 0)
    assert ctl.mode == Mode.ACTIVE and no_step([*cmds, bad, *after], ctl)


def test_a_stream_whose_clock_jumps_back_is_followed_again() -> None:
    ctl = controller()
    n = ctl.config.resync_samples
    cmds = [sample(ctl, 100.0 + k * DT, k, None) for k in range(300)]  # sensor clock at 100 s
    jumped = [sample(ctl, k * DT, 300 + k, None) for k in range(300)]  # it restarts from 0
    assert [c.reject_reason for c in jumped[: n - 1]] == ["out_of_order"] * (n - 1)
    assert all(c.accepted for c in jumped[n - 1 :])
    assert ctl.counters.resyncs == 1 and ctl.counters.out_of_order == n - 1
    assert ctl.mode == Mode.ACTIVE and ctl.stats.faults == 0
    kept = [c for c in [*cmds, *jumped] if c.accepted]
    assert no_step(kept, ctl)


def test_a_stream_stamped_ahead_of_the_clock_is_a_clock_fault_not_followed() -> None:
    """The sensor's clock 2 s ahead of the tendon's from t = 2 s on (beyond max_stamp_lead_s,
    0.5 s): every sample is rejected as future, the ram holds, and after watchdog_timeout_s the
    tendon FAULTs with the lead in the reason and ramps to neutral on its own clock; it never
    follows that stream (it used to re-synchronize every resync_samples, accepting one sample
    in 21 with the ram held between, and never faulted). With the clocks agreeing again it
    recovers. Stamps 2 s behind the clock are simply used: the lag is shown."""
    ctl = controller()
    cmds = [sample(ctl, k * DT, k, k * DT, bias=0.8) for k in range(200)]
    held = cmds[-1].ram_displacement_m
    ahead = []
    for k in range(200, 550):  # 3.5 s: the samples' stamps 2 s ahead of their receipt
        ahead.append(sample(ctl, k * DT + 2.0, k, k * DT, bias=0.8))
        watchdog = ctl.check(k * DT)
        if watchdog is not None:
            ahead.append(watchdog)
    assert not any(c.accepted for c in ahead) and ctl.counters.resyncs == 0
    assert ctl.counters.future == 350 and ctl.mode == Mode.FAULT and ctl.stats.faults == 1
    reason = ctl.transitions[-1].reason
    assert reason.startswith("clock: samples stamped 2.000 s ahead of this node's clock"), reason
    assert "max_stamp_lead_s 0.5 s" in reason and "chrony or PTP" in reason
    assert ctl.validator.last_lead_s == 2.0
    assert ahead[0].ram_displacement_m == held and ahead[-1].ram_displacement_m == 0.0
    assert no_step([cmds[-1], *(c for c in ahead if c.reject_reason != "future")], ctl)
    back = [sample(ctl, k * DT, k, k * DT) for k in range(550, 650)]  # the clocks agree again
    assert all(c.accepted for c in back) and ctl.mode == Mode.ACTIVE
    assert ctl.stats.faults == 1
    late = controller()  # the sensor's clock 2 s behind: used as it is, its lag shown
    behind = [sample(late, k * DT - 2.0, k, k * DT) for k in range(200)]
    assert all(c.accepted for c in behind) and late.mode == Mode.ACTIVE
    assert late.stamp_lag_s == pytest.approx(2.0) and late.stats.faults == 0


def test_a_stream_ahead_from_the_start_faults_although_no_sample_was_valid() -> None:
    """Activated, and every sample 3 s ahead from the first: the watchdog has no valid sample to
    start from, the clock rule FAULTs after watchdog_timeout_s of them all the same."""
    ctl = controller()
    out = [sample(ctl, k * DT + 3.0, k, k * DT) for k in range(100)]
    assert not any(c.accepted for c in out) and ctl.mode == Mode.FAULT
    assert ctl.transitions[-1].reason.startswith("clock: samples stamped 3.000 s ahead")
    assert all(c.ram_displacement_m == 0.0 for c in out)  # at rest throughout


def test_a_gap_faults_and_the_ram_returns_to_neutral_from_where_it_was() -> None:
    ctl = controller()
    cmds = [sample(ctl, k * DT, k, None, bias=0.8) for k in range(300)]
    held = cmds[-1].ram_displacement_m
    assert abs(held) > 3 * ctl.config.velocity_mps * DT  # far more than one sample's move
    late = sample(ctl, 300 * DT + 5.0, 300, None, bias=0.8)  # 5 s without samples (watchdog 0.5 s)
    assert ctl.stats.faults == 1 and late.mode == Mode.FAULT
    assert abs(late.ram_displacement_m - held) <= ctl.config.velocity_mps * DT  # no step
    more = [sample(ctl, 300 * DT + 5.0 + k * DT, 301 + k, None, 0.8) for k in range(1, 400)]
    assert no_step([cmds[-1], late, *more], ctl)
