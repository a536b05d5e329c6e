"""A lockstep scenario's run in the in-process simulator (bridge-sim --bag), the reference a
recorded graph must equal bit for bit."""

from __future__ import annotations

from pathlib import Path

from bridge_bringup.scenario import load_scenario
from bridge_bringup.sim_bag import run_to_bag
from bridge_graph.contract import CABLES
from bridge_monitor.schema import MONITOR
from bridge_plant.bridge import load_bridge
from bridge_plant.sensors import SensorNoiseConfig


def simulate(scenario: Path, bag: Path) -> int:
    """Write the scenario's run (plant and four equal tendons, monitor at its defaults) as a
    bag; returns the number of samples."""
    nodes = {n.name: n.parameters for n in load_scenario(str(scenario)).nodes}
    plant, tendon = nodes["plant"], nodes["tendon_a_left"]
    assert all(nodes[f"tendon_{c}"] == tendon for c in CABLES)
    res, _ = run_to_bag(
        load_bridge(plant["preset"]), plant["wind_mps"], plant["duration_s"], bag,
        sensor=tendon["sensor"], eps=tendon["eps"], tau=tendon["tau"], seed=plant["seed"],
        rate_hz=plant["rate_hz"], sensor_noise=SensorNoiseConfig.preset(plant["sensor_noise"]),
        monitor_period_s=MONITOR.default("identify_period_s"),
        monitor_window_s=MONITOR.default("window_s"),
    )  # fmt: skip
    return int(res.steps) + 1
