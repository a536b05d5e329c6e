"""Stamps the tendon cannot trust: one sample stamped an hour ahead of the tendon's clock is
rejected and counted without poisoning the validator (the valid samples after it are used); a
stream whose clock jumps back is followed again after `resync_samples` rejections; a gap ends
in FAULT with the ram's return to neutral starting when the tendon learns of it. The ram never
steps: every change of its command stays within the velocity limit."""

from __future__ import annotations

import math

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
