"""The ram's own guard: valid commands pass bit for bit; an invalid or stale command or a second
publisher sends the ram to its safe state (hold, then a raised-cosine return to neutral), never
faster than the velocity limit; it recovers smoothly once one valid publisher remains."""

from __future__ import annotations

import math

import pytest

from bridge_plant.ram_guard import GuardMode, RamGuard, RamLimits

RATE = 100.0
LIMITS = RamLimits(stroke_m=0.3, velocity_mps=0.5, hold_s=0.5, neutral_ramp_s=2.0)


def guard() -> RamGuard:
    return RamGuard("a_left", LIMITS, 1.0 / RATE)


def follow(g: RamGuard, values: list[float]) -> list[float]:
    out = []
    for s in values:
        assert g.command("a_left", s, 0.0) is None
        out.append(g.step())
    return out


def steps_within_limit(positions: list[float], g: RamGuard) -> bool:
    return all(abs(b - a) <= g.max_step_m for a, b in zip(positions, positions[1:], strict=False))


def test_valid_commands_pass_bit_for_bit() -> None:
    g = guard()
    values = [0.001 * math.sin(0.1 * k) + 1e-17 * k for k in range(500)]
    assert follow(g, values) == values
    assert g.mode is GuardMode.FOLLOW and g.rejected == 0 and g.trips == 0


@pytest.mark.parametrize(
    "cable, s, v, needle",
    [
        ("a_left", 3.0, 0.0, "beyond the stroke limit 0.3 m"),
        ("a_left", math.nan, 0.0, "non-finite"),
        ("a_left", 0.001, math.inf, "non-finite"),
        ("a_left", 0.001, 2.0, "beyond the velocity limit"),
        ("b_right", 0.001, 0.0, "a command for cable 'b_right' on a_left's command topic"),
        ("a_left", 0.05, 0.0, "a step of 0.04 m in one sample"),
    ],
)
def test_invalid_command_holds_then_returns_smoothly_to_neutral(cable, s, v, needle) -> None:
    g = guard()
    held = follow(g, [0.002 * k for k in range(6)])[-1]  # 0.010 m
    reason = g.command(cable, s, v)
    assert reason is not None and needle in reason and g.reason == reason
    positions = [held]
    for _ in range(int((LIMITS.hold_s + LIMITS.neutral_ramp_s) * RATE) + 5):
        positions.append(g.step())
    n_hold = int(LIMITS.hold_s * RATE)
    assert positions[1:n_hold] == [held] * (n_hold - 1)  # hold first
    assert positions[-1] == 0.0 and g.mode is GuardMode.NEUTRAL  # then neutral, and it stays
    assert steps_within_limit(positions, g)
    assert g.rejected == 1 and g.trips == 1


def test_a_second_publisher_trips_it_until_one_valid_publisher_remains() -> None:
    g = guard()
    follow(g, [0.0] * 3 + [0.004] * 3)
    g.publishers(2, "/tendon_a_left, /rogue")
    assert g.mode is GuardMode.HOLD and "2 publishers" in g.reason and "/rogue" in g.reason
    positions = [g.position_m]
    for _ in range(300):  # valid commands keep coming, but two publishers remain: no recovery
        g.publishers(2)
        g.command("a_left", 0.004, 0.0)
        positions.append(g.step())
    assert g.mode is GuardMode.NEUTRAL and positions[-1] == 0.0
    for k in range(400):  # the rogue is gone: recover, slewing to the command at the limit
        g.publishers(1)
        g.command("a_left", 0.2 if k > 10 else 0.004, 0.0)
        positions.append(g.step())
    assert g.mode is GuardMode.FOLLOW and positions[-1] == 0.2
    assert steps_within_limit(positions, g)
    assert follow(g, [0.2, 0.199]) == [0.2, 0.199]  # and follows exactly again


def test_a_burst_of_commands_between_two_samples_moves_the_ram_at_the_limit() -> None:
    """Valid commands, each one sample's step from the one before, all arriving before the next
    sample (a backlog delivered after a partition): the ram slews to the latest at the limit
    and follows exactly again once there."""
    g = guard()
    follow(g, [0.0, 0.001])
    for k in range(2, 12):  # 10 commands 4 mm apart before one step: 40 mm in all
        assert g.command("a_left", 0.001 + 0.004 * (k - 1), 0.0) is None
    positions = [0.001] + [g.step() for _ in range(12)]
    assert g.mode is GuardMode.FOLLOW and g.trips == 0 and g.rejected == 0
    assert steps_within_limit(positions, g) and positions[-1] == 0.001 + 0.004 * 10
    assert positions[1] == pytest.approx(0.001 + LIMITS.velocity_mps / RATE)
    assert follow(g, [0.043, 0.044]) == [0.043, 0.044]  # and exactly again


def test_a_vanished_publisher_is_not_a_fault_here() -> None:
    """No publisher at all (the tendon not started yet) leaves the ram where it is: the guard
    judges commands and extra publishers; a dead controller is the plant's to detect."""
    g = guard()
    g.publishers(0)
    assert g.step() == 0.0 and g.mode is GuardMode.FOLLOW


def stamped(g: RamGuard, k0: int, values: list[float], lag: int = 0) -> list[float]:
    """The commands answering samples k0, k0 + 1, ... (stamps k / RATE), each offered when the
    plant's latest sample is `lag` samples later, then one step; the positions applied."""
    out = []
    for i, s in enumerate(values):
        k = k0 + i
        assert g.command("a_left", s, 0.0, stamp_s=k / RATE, now_s=(k + lag) / RATE) is None
        out.append(g.step(now_s=(k + lag) / RATE))
    return out


def test_commands_up_to_the_maximum_age_pass_bit_for_bit() -> None:
    """Answers of the latest sample (lockstep), and those up to max_command_age_s late (a
    realtime loop), pass exactly; the age is counted on the plant's sample clock."""
    g = guard()
    values = [0.001 * math.sin(0.1 * k) for k in range(200)]
    assert stamped(g, 0, values[:100]) == values[:100]
    lag = round(LIMITS.max_command_age_s * RATE)  # 10 samples: exactly at the limit
    assert stamped(g, 100, values[100:], lag=lag) == values[100:]
    assert g.mode is GuardMode.FOLLOW and g.stale == g.rejected == g.trips == 0


def test_a_stale_command_is_refused_counted_and_the_ram_goes_to_its_safe_state() -> None:
    """After a partition, reliable delivery brings the commands queued during it: each answers a
    sample seconds old. The ram applies none of them: the first trips the guard (hold, then
    neutral), every one is counted as stale (not as invalid); fresh commands bring it back."""
    g = guard()
    held = stamped(g, 0, [0.0005 * k for k in range(20)])[-1]
    now = 600  # the plant's latest sample: 5.8 s after the last answer followed
    positions = [held]
    for k in range(20, 120):  # the backlog: commands answering samples 20 .. 119
        reason = g.command("a_left", held, 0.0, stamp_s=k / RATE, now_s=now / RATE)
        assert reason is not None and "a stale command" in reason, reason
        positions.append(g.step(now_s=now / RATE))
    assert g.stale == 100 and g.rejected == 0 and g.trips == 1
    assert "max_command_age_s 0.1 s" in g.reason and "4.810 s before the latest" in g.reason
    n_hold = round(LIMITS.hold_s * RATE)
    assert positions[1:n_hold] == [held] * (n_hold - 1)  # never a stale command's position
    for _ in range(round(LIMITS.neutral_ramp_s * RATE) + 5):
        positions.append(g.step(now_s=now / RATE))
    assert positions[-1] == 0.0 and g.mode is GuardMode.NEUTRAL
    # fresh answers: three bring it back (RECOVER slews at the limit), then it follows exactly
    positions += stamped(g, now, [0.002] * 10)
    assert g.mode is GuardMode.FOLLOW and positions[-1] == 0.002
    assert steps_within_limit(positions, g) and g.stale == 100


def test_a_command_stamped_ahead_of_the_plant_is_refused() -> None:
    """A stamp later than the plant's latest sample by more than max_command_age_s answers none
    of its samples (the sender's clock is off): refused, and the reason says so."""
    g = guard()
    stamped(g, 0, [0.0] * 5)
    reason = g.command("a_left", 0.0, 0.0, stamp_s=7.0, now_s=5 / RATE)
    assert reason is not None and "stamped 6.950 s after the latest sample" in reason
    assert "clock" in reason and g.stale == 1 and g.mode is GuardMode.HOLD


def test_the_ram_leaves_a_command_that_grew_too_old() -> None:
    """A tendon alive but silent: the ram holds its last command only up to max_command_age_s,
    then goes to its safe state, as if the command had been refused."""
    g = guard()
    held = stamped(g, 0, [0.001 * k for k in range(10)])[-1]
    positions = [held]
    k = 9
    while g.mode is GuardMode.FOLLOW:
        k += 1
        positions.append(g.step(now_s=k / RATE))
    assert k - 9 == round(LIMITS.max_command_age_s * RATE) + 1  # the first step beyond 0.1 s
    assert g.mode is GuardMode.HOLD and "no fresh command" in g.reason
    assert positions[1:] == [held] * (len(positions) - 1) and g.stale == 0


def test_bad_limits_are_refused() -> None:
    with pytest.raises(ValueError, match="stroke_m must be a positive number"):
        RamGuard("a_left", RamLimits(stroke_m=0.0, velocity_mps=0.5), 0.01)
    with pytest.raises(ValueError, match="max_command_age_s must be a positive number"):
        RamGuard("a_left", RamLimits(0.3, 0.5, max_command_age_s=math.nan), 0.01)
