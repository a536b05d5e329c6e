"""How bridge-run groups a scenario's nodes into processes (no ROS graph is started)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from bridge_bringup.runner import OBSERVER_GROUP, GraphRunner
from bridge_bringup.scenario import (
    ScenarioError,
    load_scenario,
    scenario_from_mapping,
)

STORM = load_scenario("storm")


def storm_as(grouping: str, **changes: object) -> dict[str, object]:
    """The shipped storm scenario's mapping with another grouping."""
    import yaml

    assert STORM.path is not None
    data = yaml.safe_load(STORM.path.read_text())
    data.update(grouping=grouping, **changes)
    return data


def commands(data: dict[str, object], run_dir: Path, record: bool = True) -> dict[str, list[str]]:
    sc = scenario_from_mapping(data, STORM.path)
    runner = GraphRunner(sc, run_dir, record=record, report=False, quiet=True, out=io.StringIO())
    return dict(runner.commands())


def group_nodes(argv: list[str]) -> list[str]:
    spec = next(a for a in argv if a.endswith(".json"))
    return [n["name"] for n in json.loads(Path(spec).read_text())]


def test_loop_and_observers_is_two_node_groups_the_recorder_beside_the_monitor(
    tmp_path: Path,
) -> None:
    cmds = commands(storm_as("loop_and_observers"), tmp_path)
    assert sorted(cmds) == sorted([OBSERVER_GROUP, "plant"])
    observers, loop = cmds[OBSERVER_GROUP], cmds["plant"]
    assert group_nodes(observers) == ["monitor"]
    assert "monitor" not in group_nodes(loop) and "plant" in group_nodes(loop)
    assert "--record" in observers and "--progress" in observers and "--main" not in observers
    assert loop[loop.index("--main") + 1] == "plant" and "--record" not in loop
    # the plant waits at start for the observers' group on every sample topic, and for the
    # supervisor to reach the tendons
    plant = next(n for n in json.loads(Path(loop[3]).read_text()) if n["name"] == "plant")
    assert "startup_wait_for:=bag_recorder,monitor,supervisor" in plant["args"]


def test_a_lockstep_plant_waits_for_the_supervisor_in_every_grouping() -> None:
    """In one process too: the supervisor's clients may discover the tendons' lifecycle
    services after the first sample, and a storm from the start would then switch the tendons
    at its next check, at a sample that depends on discovery. A realtime plant does not wait."""
    sc = scenario_from_mapping(storm_as("single_process"), STORM.path)
    plant = next(n for n in sc.nodes if n.name == "plant")
    assert plant.parameters["startup_wait_for"] == "supervisor"
    data = storm_as("single_process")
    for name, node in data["nodes"].items():  # type: ignore[attr-defined]
        if name == "plant":
            node["parameters"]["clock_mode"] = "realtime"
        elif name.startswith("tendon_"):
            node["parameters"]["time_source"] = "clock"
    plant = next(n for n in scenario_from_mapping(data, STORM.path).nodes if n.name == "plant")
    assert "startup_wait_for" not in plant.parameters


def test_a_plant_that_names_what_it_waits_for_keeps_it(tmp_path: Path) -> None:
    data = storm_as("loop_and_observers")
    data["nodes"]["plant"]["parameters"]["startup_wait_for"] = "monitor"  # type: ignore[index]
    sc = scenario_from_mapping(data, STORM.path)
    plant = next(n for n in sc.nodes if n.name == "plant")
    assert plant.parameters["startup_wait_for"] == "monitor"
    cmds = commands(storm_as("loop_and_observers"), tmp_path, record=False)
    assert "--record" not in cmds[OBSERVER_GROUP]


def test_the_run_ends_with_a_node_of_the_loop(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="main node 'monitor' is an observer"):
        scenario_from_mapping(storm_as("loop_and_observers", main="monitor"), STORM.path)


def test_one_process_per_node_records_with_back_pressure(tmp_path: Path) -> None:
    cmds = commands(storm_as("processes"), tmp_path)
    assert "--progress" in cmds["recorder"] and len(cmds) == len(STORM.nodes) + 1
    # and the plant waits at start for the recorder and the monitor on every sample topic
    sc = scenario_from_mapping(storm_as("processes"), STORM.path)
    plant = next(n for n in sc.nodes if n.name == "plant")
    assert plant.parameters["startup_wait_for"] == "bag_recorder,monitor,supervisor"
    quiet = scenario_from_mapping(storm_as("processes"), STORM.path, record=False)  # --no-record
    plant = next(n for n in quiet.nodes if n.name == "plant")
    assert not quiet.record and plant.parameters["startup_wait_for"] == "monitor,supervisor"
