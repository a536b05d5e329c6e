"""`bridge-identify` on a simulated bag of the controlled deck with the probe dither (the bag
from bridge_bringup.sim_bag, what `bridge-sim --bag --dither` writes)."""

from __future__ import annotations

import numpy as np

from bridge_bringup.sim_bag import run_to_bag
from bridge_graph.contract import CABLES
from bridge_monitor import identify_cli
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz


def test_bridge_identify_reads_the_closed_loop_inputs_and_reports_both_sides(tmp_path) -> None:
    """A simulated bag under control with the dither: read_bag finds the rams, anchorages,
    modes and laws at the deck stamps, and each window's JSON has open_loop and closed_loop
    objects with modes, margins and a predicted flutter speed (or None with a reason)."""
    br = load_bridge("flexible")
    run_to_bag(
        br,
        40.0,
        160.0,
        tmp_path / "bag",
        sensor="acceleration",
        eps=0.1,
        tau=10.0,
        seed=4,
        rate_hz=100.0,
        dither=True,
        monitor_period_s=0.0,
    )
    rec = identify_cli.read_input(str(tmp_path / "bag"))
    assert rec.rams_m is not None and rec.anchorage_m is not None
    assert set(rec.laws) == set(CABLES)
    law, dither = rec.laws["a_left"]
    assert law.sensor == "acceleration" and dither is not None and dither.period_s == 50.0
    assert np.all(rec.tendon_modes == 1)
    out = identify_cli.analyze_record(rec, mode_frequencies_hz(br), window_s=150.0, step_s=150.0)
    w = out["windows"][-1]
    for side in ("open_loop", "closed_loop"):
        keys = {"modes", "zw_margin", "hurwitz_margin", "predicted_flutter_speed_mps"}
        assert keys | {"zw_margin_std", "hurwitz_margin_std"} <= set(w[side])
        if w[side]["hurwitz_margin"] is not None:  # a margin comes with its std
            assert w[side]["hurwitz_margin_std"] is not None and w[side]["hurwitz_margin_std"] > 0
    assert w["open_loop"]["predicted_flutter_speed_mps"] is None  # one window: no trend
    assert w["closed_loop"]["hurwitz_margin"] is None or w["closed_loop"]["hurwitz_margin"] > 0
