"""The lockstep plant's back-pressure from a recorder (bridge_plant.recorder_pacing), plain."""

from __future__ import annotations

import pytest

from bridge_plant.recorder_pacing import RecorderPacing


def test_the_plant_runs_at_most_the_lag_ahead_of_the_last_sample_written() -> None:
    pacing = RecorderPacing(max_lag_samples=3, timeout_s=1.0)
    # nothing written yet: samples 0, 1 and 2 may go out, 3 would be 4 ahead of "none"
    assert [pacing.ahead(k) for k in range(5)] == [False, False, False, True, True]
    pacing.progress(1, 0.0)
    assert not pacing.ahead(4) and pacing.ahead(5)
    pacing.progress(0, 0.1)  # an older report changes nothing
    assert pacing.written == 1 and pacing.lag(5) == 4


def test_zero_lag_never_waits() -> None:
    pacing = RecorderPacing(max_lag_samples=0, timeout_s=1.0)
    assert not pacing.enabled and not pacing.ahead(10**6)


def test_a_wait_is_counted_and_timed() -> None:
    pacing = RecorderPacing(max_lag_samples=1, timeout_s=2.0, keepalive_s=0.25)
    pacing.begin_wait(10.0)
    pacing.begin_wait(10.5)  # the same wait
    assert pacing.waiting and not pacing.expired(11.9) and pacing.expired(12.0)
    pacing.end_wait(11.0)
    assert (pacing.waits, pacing.waited_s, pacing.timeouts) == (1, 1.0, 0)
    assert not pacing.waiting


def test_no_wait_outlasts_the_keepalive_and_the_timeout_counts_from_the_last_progress() -> None:
    pacing = RecorderPacing(max_lag_samples=1, timeout_s=1.0, keepalive_s=0.25)
    pacing.progress(3, 100.0)
    pacing.begin_wait(100.5)
    assert not pacing.keepalive_due(100.7) and pacing.keepalive_due(100.75)
    pacing.end_wait(100.75, keepalive=True)  # one sample goes out; the plant waits again
    pacing.begin_wait(100.8)
    assert not pacing.expired(100.99) and pacing.expired(101.0)  # 1 s after the progress
    assert (pacing.waits, pacing.keepalives) == (2, 1)


def test_after_a_timeout_the_recorder_is_not_waited_for_until_it_reports_again() -> None:
    pacing = RecorderPacing(max_lag_samples=2, timeout_s=1.0)
    pacing.progress(5, 0.0)
    assert pacing.ahead(8)
    pacing.begin_wait(0.0)
    pacing.end_wait(1.0, timed_out=True)
    assert pacing.timeouts == 1
    assert not pacing.ahead(100)  # a stuck recorder costs one timeout, not one per sample
    pacing.progress(6, 1.5)
    assert pacing.ahead(100) and not pacing.ahead(8)


def test_the_diagnostic_values() -> None:
    pacing = RecorderPacing(max_lag_samples=4, timeout_s=1.0)
    assert pacing.values(3)["recorder_lag_samples"] == ""
    pacing.progress(7, 0.0)
    assert pacing.values(9) == {
        "recorder_lag_samples": "2",
        "recorder_waits": "0",
        "recorder_wait_s": "0.000",
        "recorder_keepalives": "0",
        "recorder_timeouts": "0",
    }


@pytest.mark.parametrize("lag, timeout, keepalive", [(-1, 1.0, 0.2), (3, 0.0, 0.2), (3, 1.0, 0)])
def test_bad_settings_are_refused(lag: int, timeout: float, keepalive: float) -> None:
    with pytest.raises(ValueError):
        RecorderPacing(max_lag_samples=lag, timeout_s=timeout, keepalive_s=keepalive)
