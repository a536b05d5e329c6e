"""Lost-message counting from sequence and stamp gaps."""

from __future__ import annotations

import random

import pytest

from bridge_graph.contract import sample_index, sample_stamp_ns
from bridge_graph.loss import SequenceGaps, StampGaps

RATE_HZ = 200.0


def stamps(indices: list[int], rate_hz: float = RATE_HZ, jitter_ns: int = 0) -> list[int]:
    return [round(k * 1e9 / rate_hz) + (jitter_ns if k % 2 else -jitter_ns) for k in indices]


def test_sequence_gaps_count_what_is_missing_between_first_and_last() -> None:
    g = SequenceGaps()
    for seq in (5, 6, 9, 10, 10, 14):
        g.observe(seq)
    assert (g.received, g.lost, g.repeated) == (6, 2 + 3, 1)
    assert abs(g.lost_fraction - 5 / 11) < 1e-12


def test_a_sequence_that_goes_back_is_a_restart_not_a_loss() -> None:
    g = SequenceGaps()
    for seq in (100, 101, 1, 2, 4):
        g.observe(seq)
    assert (g.lost, g.restarts) == (1, 1)


def test_sample_index_tolerates_jitter_under_half_a_period() -> None:
    assert [sample_index(s, RATE_HZ) for s in stamps([7, 8, 9], jitter_ns=2_400_000)] == [7, 8, 9]


def test_stamp_gaps_with_a_known_rate() -> None:
    g = StampGaps(RATE_HZ)
    kept = [k for k in range(1000) if k % 7 != 3]
    for s in stamps(kept, jitter_ns=1_000_000):
        g.observe(s)
    assert g.lost == 1000 - len(kept)  # k = 3, 10, ..., 997: all between the first and last


def test_stamp_gaps_infer_the_period_from_the_smallest_step() -> None:
    g = StampGaps()
    kept = [0, 1, 2, 5, 6, 10, 11]
    for s in stamps(kept):
        g.observe(s)
    assert g.lost == 2 + 3


def test_stamp_gaps_restart_on_a_resynchronized_clock() -> None:
    g = StampGaps(RATE_HZ)
    for s in stamps([10, 11, 12]):
        g.observe(s)
    g.restart()
    for s in stamps([720_000, 720_001, 720_003]):
        g.observe(s)
    assert g.lost == 1


@pytest.mark.parametrize("rate_hz", [0.0, RATE_HZ])
def test_observe_run_equals_observe_one_by_one(rate_hz: float) -> None:
    """observe_run counts as the calls one by one: regular runs, runs with a gap, short runs."""
    rng = random.Random(3)
    for _ in range(300):
        stamps = [sample_stamp_ns(k, RATE_HZ) for k in range(rng.randint(0, 40))]
        if len(stamps) > 5 and rng.random() < 0.5:
            del stamps[rng.randint(1, len(stamps) - 2)]
        before = [sample_stamp_ns(k, RATE_HZ) - 10**9 for k in range(rng.randint(0, 3))]
        one, run = StampGaps(rate_hz), StampGaps(rate_hz)
        for ns in before:
            one.observe(ns)
            run.observe(ns)
        lost = sum(one.observe(ns) for ns in stamps)
        steps = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
        given = (min(steps), max(steps)) if steps and rng.random() < 0.5 else None
        assert run.observe_run(stamps, given) == lost
        assert run.gaps == one.gaps
        assert (run._last_ns, run._min_step_ns) == (one._last_ns, one._min_step_ns)
