"""Activation policy: hysteresis on the windowed mean wind, operator override."""

from __future__ import annotations

import math

import pytest

from bridge_controller.activation import ActivationPolicy


def test_hysteresis_on_windowed_mean() -> None:
    pol = ActivationPolicy(30.0, 25.0, window_s=2.0)
    speeds = [20.0] * 50 + [35.0] * 50 + [28.0] * 100 + [20.0] * 50
    states = []
    for k, u in enumerate(speeds):
        pol.update(0.1 * k, u)
        states.append(pol.active)
    assert not any(states[:50])
    first_on = states.index(True)
    assert 50 < first_on < 70  # the 2 s mean must cross 30 m/s first
    assert all(states[first_on:200])  # 28 m/s is between the thresholds: stays on
    assert not states[-1]
    assert [d.active for d in pol.decisions] == [True, False]
    assert "above 30" in pol.decisions[0].reason and "below 25" in pol.decisions[1].reason


def test_wind_hovering_at_threshold_does_not_toggle() -> None:
    pol = ActivationPolicy(30.0, 25.0, window_s=0.0)
    for k in range(200):
        pol.update(0.1 * k, 30.0 + 0.5 * math.sin(k))
    assert len(pol.decisions) == 1


def test_operator_override_and_back_to_auto() -> None:
    pol = ActivationPolicy(30.0, 25.0, window_s=0.0)
    pol.update(0.0, 10.0)
    assert pol.set_operator("on", 1.0).active
    pol.update(2.0, 5.0)
    assert pol.active  # the wind does not override the operator
    d = pol.set_operator("auto", 3.0)
    assert d is not None and not d.active  # back to what the wind says
    pol.update(4.0, 40.0)
    assert pol.active
    assert not pol.set_operator("off", 5.0).active
    with pytest.raises(ValueError, match="expected one of"):
        pol.set_operator("maybe", 6.0)


def test_bad_samples_and_thresholds() -> None:
    pol = ActivationPolicy(30.0, 25.0)
    pol.update(1.0, 40.0)
    assert pol.update(1.0, 40.0) is None and pol.update(0.5, 40.0) is None
    assert pol.update(2.0, math.nan) is None
    assert pol.rejected == 3
    with pytest.raises(ValueError, match="hysteresis"):
        ActivationPolicy(25.0, 30.0)
