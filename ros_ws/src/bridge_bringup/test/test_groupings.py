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


def lease_args(argv: list[str]) -> dict[str, list[str]]:
    """The command_lease arguments each node of a node group's spec gets."""
    spec = next(a for a in argv if a.endswith(".json"))
    return {
        n["name"]: [a for a in n["args"] if a.startswith("command_lease:=")]
        for n in json.loads(Path(spec).read_text())
    }


def test_a_node_group_takes_the_lease_off_the_commands_of_its_plant_and_tendons(
    tmp_path: Path,
) -> None:
    """Where the plant and the tendons share a node group (both node groupings), the commands go
    without their liveliness lease; the other nodes get nothing; one process per node keeps it;
    a scenario that sets command_lease keeps its own value."""
    off = ["command_lease:=false"]

    def mk(path: Path) -> Path:
        path.mkdir()
        return path

    (group,) = commands(storm_as("single_process"), mk(tmp_path / "s")).values()
    args = lease_args(group)
    loop = {"plant", "tendon_a_left", "tendon_a_right", "tendon_b_left", "tendon_b_right"}
    assert {n for n, a in args.items() if a == off} == loop
    assert all(a == [] for n, a in args.items() if n not in loop)
    laos = commands(storm_as("loop_and_observers"), mk(tmp_path / "l"))
    assert {n for n, a in lease_args(laos["plant"]).items() if a == off} == loop
    assert lease_args(laos[OBSERVER_GROUP]) == {"monitor": []}
    procs = commands(storm_as("processes"), mk(tmp_path / "p"))
    assert not any("command_lease" in a for argv in procs.values() for a in argv)
    own = storm_as("single_process")
    own["nodes"]["plant"]["parameters"]["command_lease"] = True  # type: ignore[index]
    (group,) = commands(own, mk(tmp_path / "o")).values()
    args = lease_args(group)
    assert args["plant"] == ["command_lease:=true"] and args["tendon_a_left"] == []


def test_the_lease_stays_on_where_a_tendon_has_a_process_of_its_own(tmp_path: Path) -> None:
    """command_lease false is refused in one process per node (the lease is what tells the
    plant a tendon is gone), and on a tendon whose plant requires the lease: set so, or left
    at its default because the group does not hold a tendon for every cable (another cable's
    tendon may run elsewhere). A params file's value counts as the scenario's own."""
    nodes: dict[str, dict[str, object]] = STORM_NODES()
    data = storm_as("processes")
    nodes["tendon_a_left"]["parameters"] = {"command_lease": False}
    data["nodes"] = nodes
    with pytest.raises(ScenarioError, match=r"command_lease false on \['tendon_a_left'\] in "
                       "grouping processes.*remove it"):  # fmt: skip
        scenario_from_mapping(data, STORM.path)
    data = storm_as("single_process", nodes=nodes)
    (group,) = commands(data, tmp_path).values()  # the plant follows the tendon's false
    assert lease_args(group)["plant"] == ["command_lease:=false"]
    nodes = STORM_NODES()
    nodes["plant"]["parameters"]["command_lease"] = True  # type: ignore[index]
    nodes["tendon_a_left"]["parameters"] = {"command_lease": False}
    with pytest.raises(ScenarioError, match=r"false on \['tendon_a_left'\] but true on the "
                       "plant"):  # fmt: skip
        scenario_from_mapping(storm_as("single_process", nodes=nodes), STORM.path)
    one = {
        k: v
        for k, v in STORM_NODES().items()
        if not k.startswith("tendon_") or k == "tendon_a_left"
    }
    run = tmp_path / "one"
    run.mkdir()
    (group,) = commands(storm_as("single_process", nodes=one), run).values()
    assert all(a == [] for a in lease_args(group).values())  # b_left's tendon may be elsewhere
    one["tendon_a_left"]["parameters"] = {"command_lease": False}
    with pytest.raises(ScenarioError, match="but true on the plant"):
        scenario_from_mapping(storm_as("single_process", nodes=one), STORM.path)
    params = tmp_path / "plant.yaml"
    params.write_text("plant:\n  ros__parameters:\n    command_lease: true\n")
    nodes = STORM_NODES()
    nodes["plant"]["params_files"] = [str(params)]
    run = tmp_path / "file"
    run.mkdir()
    (group,) = commands(storm_as("single_process", nodes=nodes), run).values()
    assert all(a == [] for a in lease_args(group).values())


def STORM_NODES() -> dict[str, dict[str, object]]:  # noqa: N802 - a fresh copy each call
    """The storm scenario's nodes mapping, a fresh copy."""
    return storm_as("single_process")["nodes"]  # type: ignore[return-value]
