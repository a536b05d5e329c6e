"""bridge-run's live line: what it says before the first sample and with margins not known yet
(never 'nan')."""

from __future__ import annotations

import math
from types import SimpleNamespace

from bridge_bringup.runner import status_line

NAN = math.nan


def status(**values: object) -> SimpleNamespace:
    """A MonitorStatus stand-in with the fields the line reads."""
    fields: dict[str, object] = {
        "sigma_z_left_m": 0.031,
        "sigma_z_right_m": 0.029,
        "total_mean_power_hp": 3.66,
        "control_lost_hurwitz_margin": NAN,
        "control_lost_hurwitz_margin_std": NAN,
        "control_lost_reason": "no identification yet",
        "control_lost_prediction_valid": False,
        "control_lost_flutter_speed_mps": NAN,
        "control_lost_flutter_speed_std_mps": NAN,
        "control_on_hurwitz_margin": 0.062,
        "control_on_hurwitz_margin_std": 0.0041,
        "control_on_reason": "",
        "control_on_prediction_valid": True,
        "control_on_flutter_speed_mps": 61.2,
        "control_on_flutter_speed_std_mps": 4.1,
    }
    fields.update(values)
    return SimpleNamespace(**fields)


def test_before_the_first_sample_the_wind_is_not_known_and_says_so() -> None:
    line = status_line(0.0, 300.0, NAN, None, {})
    assert "nan" not in line.lower()
    assert "wind n/a (no sample yet)" in line and "tendons ...." in line
    assert line.startswith("[" + "-" * 20 + "]     0.0/300 s")


def test_with_a_status_the_line_has_its_figures_and_n_a_with_a_reason() -> None:
    line = status_line(150.0, 300.0, 40.0, status(), {"a_left": "ACTIVE", "b_right": "FAULT"})
    assert "nan" not in line.lower()
    assert "wind  40.0 m/s" in line and "sigmaZ  0.031 m" in line and "P  3.66 hp" in line
    assert "lost H n/a (filling) Uf n/a (filling)" in line
    assert "on H +0.062+-0.004 Uf 61.2+-4.1" in line
    assert line.endswith("tendons A..F") and line.startswith("[" + "#" * 10 + "-" * 10 + "]")


def test_figures_not_known_yet_are_n_a() -> None:
    line = status_line(1.0, 0.0, 40.0, status(sigma_z_left_m=NAN, sigma_z_right_m=NAN,
                                                total_mean_power_hp=NAN), {})  # fmt: skip
    assert "nan" not in line.lower() and "sigmaZ n/a" in line and "P n/a" in line
    assert line.startswith("t     1.0 s")


def test_every_reason_of_the_monitor_gets_a_few_words() -> None:
    reasons = {
        "tendons active without a dither: the open loop is not observable": "no dither",
        "a mode is missing": "mode missing",
        "no identification yet": "filling",
        "control off": "control off",
        "something new": "no data",
    }
    for reason, words in reasons.items():
        line = status_line(0.0, 0.0, 40.0, status(control_lost_reason=reason), {})
        assert f"lost H n/a ({words}) Uf n/a ({words})" in line, line


def test_a_margin_without_its_std_is_shown_alone() -> None:
    line = status_line(0.0, 0.0, 50.0, status(control_lost_hurwitz_margin=-0.179,
                                                control_lost_reason="ok"), {})  # fmt: skip
    assert "lost H -0.179 Uf" in line and "nan" not in line.lower()
