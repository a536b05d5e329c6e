"""Scenario files of the graph runner: which nodes to start, with what parameters and remaps.

A scenario is a YAML mapping (plain module, no rclpy):

    name: storm                      # used for the run folder
    description: free text
    bridge: flexible                 # the bridge (preset or YAML path) and the sample rate, Hz:
    rate_hz: 100                     # every node parameter they imply is derived from them
    duration_s: 120                  # simulated seconds (the plant's duration, the progress bar)
    grouping: processes              # one OS process per node, single_process, or
                                     # loop_and_observers (below)
    executor: events                 # node groups: events (rclpy.experimental; the
                                     # default) or single_threaded
    main: plant                      # the run ends when this node exits
    may_end: [tendon_a_left]         # nodes whose exit the run survives (reported with its
                                     # time; default none: any node's exit stops the run)
    clean_exit_codes: [0]            # exit codes of the main node that make a clean run
    startup_timeout_s: 30            # wall time for every node to join the graph
    record: true                     # record the graph (bridge_monitor record) into the run
    report: true                     # write bridge-report's plots and summary at the end
    live: {port: 8765}               # also start the live view (bridge_monitor live) in a
                                     # process of its own, with these parameters (true: the
                                     # defaults; absent or false: no live view)
    nodes:
      plant:
        package: bridge_plant
        executable: plant
        node_class: bridge_plant.plant_node:PlantNode     # needed for single_process
        parameters: {preset: flexible, wind_schedule: pkg://bridge_bringup/scenarios/storm.csv}
        params_files: [pkg://bridge_controller/config/tendons.yaml]
        remaps: {/bridge/wind: /sensors/anemometer}
        arguments: []                # extra command-line arguments before --ros-args

Groupings: ``processes`` starts every node in an OS process of its own, as a deployment does;
``single_process`` runs every node (and the recorder) in one node group on one executor;
``loop_and_observers`` runs two node groups: the control loop (every node but the monitors) in
one, the observers (the monitors, ``bridge_monitor monitor``, and the recorder) in the other,
so that their callbacks never take the loop's thread; a lockstep plant there waits for the
recorder (back-pressure). In ``processes`` and ``loop_and_observers`` the plant, unless its
``startup_wait_for`` says otherwise, waits for the recorder and the monitors to subscribe
before its first sample; a lockstep plant, in every grouping, also waits for the tendon
supervisor to reach the tendons' lifecycle services. The node groups need ``node_class`` for
every node. In a node group that holds the plant and the tendons (both node groupings), the ram
commands go without their liveliness lease (``command_lease`` false on the plant and the
tendons, unless the scenario sets it: ``in_one_process``); in ``processes`` they keep it, and a
scenario may not take it off there.

``pkg://PACKAGE/PATH`` names a file installed under the package's share folder (or inside its
Python package). Relative paths are taken from the scenario's folder.

Every node of the graph's own packages is checked against its parameter schema when the
scenario loads (NODE_SCHEMAS): an unknown parameter is an error naming the node, the key and
the nearest valid names, and so is a value out of range. With `bridge` (and `rate_hz`,
`duration_s`), the parameters those imply (bridge_plant.derived: the plant's preset, rate and
duration, the tendons' w_f, T0, stay stiffness and angle and dither bands, the monitor's
bridge, expected frequencies and deck rate) are filled in for every node that does not set
them itself.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from bridge_controller.schema import SUPERVISOR, TENDON
from bridge_graph import realtime
from bridge_graph.contract import CABLES, COMMAND_LEASE_PARAMETER, RECORDER_NODE
from bridge_graph.schema import BUILTIN_PARAMETERS, NodeSchema, SchemaError
from bridge_graph.spinning import EXECUTORS
from bridge_monitor.schema import LIVE, MONITOR
from bridge_plant.bridge import PresetError, load_bridge
from bridge_plant.derived import DerivedParameters, derive, node_parameters
from bridge_plant.schema import PLANT, realtime_priority_conflict

NODE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
GROUPINGS = ("processes", "single_process", "loop_and_observers")
#: The groupings that run nodes in node groups (bridge_bringup.node_group): node_class needed.
NODE_GROUPINGS = ("single_process", "loop_and_observers")
#: The nodes loop_and_observers puts beside the recorder, away from the loop: (package,
#: executable).
OBSERVERS = frozenset({("bridge_monitor", "monitor")})
#: The tendon supervisor's (package, executable): a lockstep plant waits for it at start.
SUPERVISOR_EXECUTABLE = ("bridge_controller", "supervisor")
#: The plant's and the tendons' (package, executable).
PLANT_EXECUTABLE = ("bridge_plant", "plant")
TENDON_EXECUTABLE = ("bridge_controller", "tendon")


#: The parameter schema of each of the graph's node executables, by (package, executable).
NODE_SCHEMAS: dict[tuple[str, str], NodeSchema] = {
    PLANT_EXECUTABLE: PLANT,
    TENDON_EXECUTABLE: TENDON,
    SUPERVISOR_EXECUTABLE: SUPERVISOR,
    ("bridge_monitor", "monitor"): MONITOR,
    ("bridge_monitor", "live"): LIVE,
}


class ScenarioError(ValueError):
    """A scenario that cannot run; the message names the key and what was expected."""


@dataclass
class NodeSpec:
    """One node of a scenario."""

    name: str
    package: str
    executable: str
    node_class: str | None = None
    parameters: dict[str, Any] = field(default_factory=dict)
    params_files: list[str] = field(default_factory=list)
    remaps: dict[str, str] = field(default_factory=dict)
    arguments: list[str] = field(default_factory=list)

    def ros_args(self) -> list[str]:
        """``--ros-args`` part of the command line: node name, parameter files, values, remaps."""
        args = ["--ros-args", "-r", f"__node:={self.name}"]
        for path in self.params_files:
            args += ["--params-file", path]
        for key, value in self.parameters.items():
            args += ["-p", f"{key}:={format_value(value)}"]
        for old, new in self.remaps.items():
            args += ["-r", f"{old}:={new}"]
        return args


@dataclass
class Scenario:
    """A validated scenario."""

    name: str
    description: str
    duration_s: float
    grouping: str
    main: str
    clean_exit_codes: list[int]
    startup_timeout_s: float
    record: bool
    report: bool
    nodes: list[NodeSpec]
    executor: str = "events"
    path: Path | None = None
    #: Parameters of the live view node (bridge_monitor live); None: not started.
    live: dict[str, Any] | None = None
    #: What the scenario's bridge and rate imply (None without `bridge`).
    derived: DerivedParameters | None = None
    #: Nodes whose exit does not stop the run (the plant takes their rams to neutral).
    may_end: list[str] = field(default_factory=list)

    def observers(self) -> list[NodeSpec]:
        """The nodes that loop_and_observers runs beside the recorder (the monitors)."""
        return [n for n in self.nodes if is_observer(n)]

    def loop_nodes(self) -> list[NodeSpec]:
        """Every node but the observers."""
        return [n for n in self.nodes if not is_observer(n)]


def is_observer(node: NodeSpec) -> bool:
    """A node that observes the loop (a monitor) rather than closing it."""
    return (node.package, node.executable) in OBSERVERS


def format_value(value: Any) -> str:
    """A parameter value as ROS's ``-p name:=value`` parses it (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, str):
        # quote strings YAML would read as something else (numbers, booleans, empty)
        plain = yaml.safe_load(value) if value else None
        return value if isinstance(plain, str) else f"'{value}'"
    return str(value)


def share_dir(package: str) -> Path | None:
    """The package's share folder from the ament index (AMENT_PREFIX_PATH), if installed."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        marker = Path(prefix, "share", "ament_index", "resource_index", "packages", package)
        if prefix and marker.is_file():
            return Path(prefix, "share", package)
    return None


def resolve_path(value: str, base: Path | None) -> str:
    """Resolve ``pkg://PACKAGE/PATH`` and relative paths (to the scenario's folder)."""
    if value.startswith("pkg://"):
        package, _, rel = value[len("pkg://") :].partition("/")
        candidates = []
        share = share_dir(package)
        if share is not None:
            candidates.append(share / rel)
        with contextlib.suppress(ModuleNotFoundError):
            candidates.append(Path(str(resources.files(package))) / rel)
        for cand in candidates:
            if cand.exists():
                return str(cand)
        raise ScenarioError(
            f"{value}: no such file in package {package!r} "
            f"(looked in {', '.join(map(str, candidates)) or 'nowhere'})"
        )
    path = Path(value)
    if not path.is_absolute() and base is not None:
        path = base / path
    return str(path)


def _require(data: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in data:
        raise ScenarioError(f"{where}: missing key {key!r}")
    value = data[key]
    if not isinstance(value, kind) or (
        kind is not bool and isinstance(value, bool) and kind in (int, float, (int, float))
    ):
        expected = (
            kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        )
        raise ScenarioError(f"{where}: {key!r} must be {expected}, got {value!r}")
    return value


def _optional(
    data: dict[str, Any], key: str, kind: type | tuple[type, ...], default: Any, where: str
) -> Any:
    return _require(data, key, kind, where) if key in data else default


def _resolve_parameter_paths(params: dict[str, Any], base: Path | None) -> dict[str, Any]:
    return {
        k: resolve_path(v, base) if isinstance(v, str) and v.startswith("pkg://") else v
        for k, v in params.items()
    }


def scenario_from_mapping(
    data: Any, path: Path | None = None, record: bool | None = None
) -> Scenario:
    """Validate a parsed scenario; raise ScenarioError naming the key at fault. record: False
    for a run that records nothing whatever the scenario says (bridge-run --no-record)."""
    where = str(path) if path else "scenario"
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: a scenario is a YAML mapping, got {type(data).__name__}")
    base = path.parent if path else None
    known = {
        "name",
        "description",
        "duration_s",
        "grouping",
        "executor",
        "main",
        "clean_exit_codes",
        "startup_timeout_s",
        "record",
        "report",
        "nodes",
        "live",
        "bridge",
        "rate_hz",
        "may_end",
    }
    unknown = {k for k in data if k not in known and not str(k).startswith("x-")}
    if unknown:
        raise ScenarioError(
            f"{where}: unknown key(s) {sorted(unknown)} (keys for YAML anchors start with x-)"
        )
    name = _require(data, "name", str, where)
    nodes_data = _require(data, "nodes", dict, where)
    if not nodes_data:
        raise ScenarioError(f"{where}: 'nodes' is empty: name at least one node")
    nodes = []
    for node_name, spec in nodes_data.items():
        w = f"{where}: nodes.{node_name}"
        if not isinstance(node_name, str) or not NODE_NAME.match(node_name):
            raise ScenarioError(f"{w}: node names are letters, digits and _ (a letter first)")
        if not isinstance(spec, dict):
            raise ScenarioError(f"{w}: expected a mapping with package and executable")
        unknown = set(spec) - {
            "package",
            "executable",
            "node_class",
            "parameters",
            "params_files",
            "remaps",
            "arguments",
        }
        if unknown:
            raise ScenarioError(f"{w}: unknown key(s) {sorted(unknown)}")
        params = _optional(spec, "parameters", dict, {}, w)
        files = [resolve_path(f, base) for f in _optional(spec, "params_files", list, [], w)]
        for f in files:
            if not Path(f).is_file():
                raise ScenarioError(f"{w}: params file {f} does not exist")
        nodes.append(
            NodeSpec(
                name=node_name,
                package=_require(spec, "package", str, w),
                executable=_require(spec, "executable", str, w),
                node_class=_optional(spec, "node_class", str, None, w),
                parameters=_resolve_parameter_paths(params, base),
                params_files=files,
                remaps={str(k): str(v) for k, v in _optional(spec, "remaps", dict, {}, w).items()},
                arguments=[str(a) for a in _optional(spec, "arguments", list, [], w)],
            )
        )
    names = [n.name for n in nodes]
    main = _optional(data, "main", str, names[0], where)
    if main not in names:
        raise ScenarioError(f"{where}: main node {main!r} is not one of the nodes {names}")
    may_end = _optional(data, "may_end", list, [], where)
    bad = [n for n in may_end if n not in names or n == main]
    if bad:
        raise ScenarioError(
            f"{where}: may_end names {bad}: each must be one of the nodes other than the main "
            f"node {main!r} ({[n for n in names if n != main]})"
        )
    grouping = _optional(data, "grouping", str, "processes", where)
    if grouping not in GROUPINGS:
        raise ScenarioError(f"{where}: grouping must be one of {GROUPINGS}, got {grouping!r}")
    if grouping in NODE_GROUPINGS:
        missing = [n.name for n in nodes if not n.node_class]
        if missing:
            raise ScenarioError(f"{where}: {grouping} grouping needs node_class for {missing}")
    if grouping == "loop_and_observers":
        main_node = next(n for n in nodes if n.name == main)
        if is_observer(main_node):
            raise ScenarioError(
                f"{where}: main node {main!r} is an observer: in loop_and_observers the run "
                "ends with a node of the loop (e.g. the plant)"
            )
    executor = _optional(data, "executor", str, "events", where)
    if executor not in EXECUTORS:
        raise ScenarioError(f"{where}: executor must be one of {EXECUTORS}, got {executor!r}")
    duration = float(_optional(data, "duration_s", (int, float), 0.0, where))
    startup = float(_optional(data, "startup_timeout_s", (int, float), 30.0, where))
    if duration < 0 or startup <= 0:
        raise ScenarioError(f"{where}: duration_s must be >= 0 and startup_timeout_s > 0")
    codes = _optional(data, "clean_exit_codes", list, [0], where)
    if not all(isinstance(c, int) and not isinstance(c, bool) for c in codes):
        raise ScenarioError(
            f"{where}: clean_exit_codes must be a list of integer exit codes (e.g. [0]), "
            f"got {codes!r}"
        )
    live = _optional(data, "live", (bool, dict), False, where)
    if isinstance(live, dict):
        for key, value in live.items():
            try:
                LIVE.check(key, value)
            except SchemaError as exc:
                raise ScenarioError(f"{where}: live: {exc}") from None
    derived = _derived(data, duration, base, where)
    given = {n.name: _check_and_derive(n, derived, f"{where}: nodes.{n.name}") for n in nodes}
    _share_ram_limits(nodes, given, where)
    _check_time_sources(nodes, given, where)
    _check_realtime_priority(nodes, given, grouping, where)
    _check_command_lease(nodes, grouping, where)
    record = bool(_optional(data, "record", bool, True, where)) and record is not False
    _await_at_start(nodes, given, record, grouping)
    return Scenario(
        name=name,
        description=str(data.get("description", "")),
        duration_s=duration,
        grouping=grouping,
        main=main,
        clean_exit_codes=[int(c) for c in codes],
        startup_timeout_s=startup,
        record=record,
        report=bool(_optional(data, "report", bool, True, where)),
        nodes=nodes,
        path=path,
        executor=executor,
        live=None if live is False else {} if live is True else dict(live),
        derived=derived,
        may_end=[str(n) for n in may_end],
    )


def _derived(
    data: dict[str, Any], duration_s: float, base: Path | None, where: str
) -> DerivedParameters | None:
    """The scenario's derived parameters, from its `bridge`, `rate_hz` and `duration_s`."""
    if "bridge" not in data:
        if "rate_hz" in data:
            raise ScenarioError(f"{where}: rate_hz needs a bridge (the scenario's 'bridge' key)")
        return None
    preset = _require(data, "bridge", str, where)
    rate = float(_require(data, "rate_hz", (int, float), where))
    if rate <= 0:
        raise ScenarioError(f"{where}: rate_hz must be > 0, got {rate:g}")
    path = resolve_path(preset, base) if preset.endswith((".yaml", ".yml")) else preset
    try:
        bridge = load_bridge(path)
    except PresetError as exc:
        raise ScenarioError(f"{where}: bridge: {exc}") from None
    return derive(bridge, path, rate, duration_s)


#: The plant's ram-guard limits and the tendon parameters they mirror.
RAM_LIMITS = {"ram_stroke_m": "stroke_m", "ram_velocity_mps": "velocity_mps"}


def _share_ram_limits(nodes: list[NodeSpec], given: dict[str, dict[str, Any]], where: str) -> None:
    """The plant's ram guard takes the tendons' stroke and velocity limits unless it sets its
    own: one statement of a ram's limits in a scenario applies at both ends. given: each node's
    parameters from its files and its own (_check_and_derive)."""
    plants = [n for n in nodes if (n.package, n.executable) == PLANT_EXECUTABLE]
    tendons = [n for n in nodes if (n.package, n.executable) == TENDON_EXECUTABLE]
    for plant in plants:
        for ram_key, tendon_key in RAM_LIMITS.items():
            if ram_key in plant.parameters:
                continue
            default = TENDON.default(tendon_key)
            values = {given[t.name].get(tendon_key, default) for t in tendons}
            if len(values) > 1:
                raise ScenarioError(
                    f"{where}: the tendons' {tendon_key} differ ({sorted(values)}); give the "
                    f"plant's {ram_key} (its rams' guard) explicitly"
                )
            if values and values != {default}:
                plant.parameters[ram_key] = values.pop()


def _await_at_start(
    nodes: list[NodeSpec], given: dict[str, dict[str, Any]], record: bool, grouping: str
) -> None:
    """A plant that names no startup_wait_for waits at start for the nodes that must be ready
    at its first sample. In loop_and_observers and processes: the recorder and the monitors
    on every sample topic, so that the bag and the monitors get the run from sample 0 (they
    come up beside the loop, not inside it: one process per node, a bag of the main job once
    lacked five samples of the plant's topics). In lockstep, in every grouping: the tendon
    supervisors, until each reaches every tendon's lifecycle services (else a storm at the
    start switches the tendons at a sample that depends on service discovery: once 2 s late)."""
    awaited: list[str] = []
    if grouping != "single_process":
        awaited += ([RECORDER_NODE] if record else []) + [n.name for n in nodes if is_observer(n)]
    supervisors = [n.name for n in nodes if (n.package, n.executable) == SUPERVISOR_EXECUTABLE]
    for n in nodes:
        if (n.package, n.executable) != PLANT_EXECUTABLE:
            continue
        if "startup_wait_for" in given[n.name]:
            continue
        lockstep = given[n.name].get("clock_mode", PLANT.default("clock_mode")) == "lockstep"
        names = awaited + (supervisors if lockstep else [])
        if names:
            n.parameters["startup_wait_for"] = ",".join(names)


def _check_time_sources(
    nodes: list[NodeSpec], given: dict[str, dict[str, Any]], where: str
) -> None:
    """A tendon may take its time from the sample stamps (time_source stamps) only beside a
    lockstep plant: beside a realtime plant (or a real deck) a silent sensor must fault it,
    which only its own clock can tell. given: as in _share_ram_limits."""
    plants = [n for n in nodes if (n.package, n.executable) == PLANT_EXECUTABLE]
    modes = {given[p.name].get("clock_mode", PLANT.default("clock_mode")) for p in plants}
    if modes == {"lockstep"}:
        return
    for n in nodes:
        if (n.package, n.executable) != TENDON_EXECUTABLE:
            continue
        if given[n.name].get("time_source", TENDON.default("time_source")) == "stamps":
            beside = "a realtime plant" if plants else "no plant of the scenario (a real deck)"
            raise ScenarioError(
                f"{where}: node {n.name}: time_source stamps beside {beside}: its watchdog "
                "would not see a silent sensor; use time_source clock (stamps only with a "
                "lockstep plant)"
            )


def _check_realtime_priority(
    nodes: list[NodeSpec], given: dict[str, dict[str, Any]], grouping: str, where: str
) -> None:
    """realtime_priority (bridge_graph.realtime) is applied to a node's own process only, and
    never to a lockstep plant (which runs flat out): refused at load, naming the node and what
    to do, rather than warned about (node group) or refused (plant) once the run starts.
    given: as in _share_ram_limits."""
    for n in nodes:
        priority = given[n.name].get(realtime.PARAMETER, 0)
        if not priority:
            continue
        if grouping in NODE_GROUPINGS:
            raise ScenarioError(
                f"{where}: node {n.name}: {realtime.PARAMETER} {priority} is not applied in a "
                f"node group (grouping {grouping}): use grouping processes, or set it to 0"
            )
        if (n.package, n.executable) == PLANT_EXECUTABLE:
            mode = given[n.name].get("clock_mode", PLANT.default("clock_mode"))
            conflict = realtime_priority_conflict(mode, priority)
            if conflict:
                raise ScenarioError(f"{where}: node {n.name}: {conflict}")


def _check_command_lease(nodes: list[NodeSpec], grouping: str, where: str) -> None:
    """command_lease (bridge_graph.contract.COMMAND_LEASE_PARAMETER) false only where the plant
    and the tendons share a process, and never on a tendon whose plant requires the lease (its
    commands would not connect): the values the nodes will run with, after in_one_process."""
    key = COMMAND_LEASE_PARAMETER
    if grouping in NODE_GROUPINGS:
        group = nodes if grouping == "single_process" else [n for n in nodes if not is_observer(n)]
        run = {n.name: n for n in in_one_process(group)}
    else:
        run = {n.name: n for n in nodes}
    lease = {
        n.name: bool(_file_and_own_values(run[n.name]).get(key, True))
        for n in run.values()
        if (n.package, n.executable) in (PLANT_EXECUTABLE, TENDON_EXECUTABLE)
    }
    off = [name for name, on in lease.items() if not on]
    if off and grouping not in NODE_GROUPINGS:
        raise ScenarioError(
            f"{where}: {key} false on {off} in grouping {grouping}: in a process of its own a "
            "tendon's lease is what tells the plant it is gone; remove it (a node group takes "
            "the lease off by itself)"
        )
    kind = {n.name: (n.package, n.executable) for n in nodes}
    plants_on = [n for n, on in lease.items() if on and kind[n] == PLANT_EXECUTABLE]
    tendons_off = [n for n in off if kind[n] == TENDON_EXECUTABLE]
    if plants_on and tendons_off:
        raise ScenarioError(
            f"{where}: {key} false on {tendons_off} but true on the plant {plants_on}: the "
            "plant would refuse those tendons' commands; give them the same value"
        )


def _file_values(node: NodeSpec) -> dict[str, Any]:
    """What a node's parameter files give it, in their order."""
    out: dict[str, Any] = {}
    for f in node.params_files:
        out.update(params_file_values(f, node.name))
    return out


def _file_and_own_values(node: NodeSpec) -> dict[str, Any]:
    """What a node's parameter files, then its own parameters, give it."""
    return {**_file_values(node), **node.parameters}


def in_one_process(group: list[NodeSpec]) -> list[NodeSpec]:
    """The nodes of one node group as it runs them. Where the group holds the plant and a
    tendon for every cable, on the default command topics, the tendons cannot be gone while
    the plant runs in the same process: the commands go without their liveliness lease, which
    costs a timer restart on every command (command_lease false; BENCHMARKS.md, "The commands'
    lease in one process"). A node that sets command_lease itself (own parameters or params
    file) keeps its value, and a plant that sets it true keeps the lease for the whole group.
    Copies where changed; the specs given are left as they are."""
    key = COMMAND_LEASE_PARAMETER
    plants = [n for n in group if (n.package, n.executable) == PLANT_EXECUTABLE]
    tendons = [n for n in group if (n.package, n.executable) == TENDON_EXECUTABLE]
    values = {n.name: _file_and_own_values(n) for n in plants + tendons}
    cables = {
        values[t.name].get("cable", TENDON.default("cable"))
        for t in tendons
        if not values[t.name].get("command_topic") and not t.remaps
    }
    if not plants or cables != set(CABLES) or any(values[p.name].get(key) for p in plants):
        return list(group)
    return [
        dataclasses.replace(n, parameters={**n.parameters, key: False})
        if n.name in values and key not in values[n.name]
        else n
        for n in group
    ]


def params_file_values(path: str, node_name: str) -> dict[str, Any]:
    """What a ROS 2 parameter file gives one node: its ``/**`` section, then its own (as
    ``/**/NAME``, ``NAME`` or ``/NAME``)."""
    try:
        doc = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f"params file {path}: {exc}") from None
    out: dict[str, Any] = {}
    for key in ("/**", f"/**/{node_name}", node_name, f"/{node_name}"):
        section = doc.get(key) if isinstance(doc, dict) else None
        if isinstance(section, dict):
            out.update(section.get("ros__parameters") or {})
    return out


def _check_and_derive(
    node: NodeSpec, derived: DerivedParameters | None, where: str
) -> dict[str, Any]:
    """Check a node's parameters (files, then its own) against its schema; add derived ones.

    Returns what its files and its own parameters give it (before the derived ones); for a
    node that is not one of the graph's own, its own parameters (ROS checks it when it starts).
    """
    schema = NODE_SCHEMAS.get((node.package, node.executable))
    if schema is None:
        return dict(node.parameters)
    from_files = _file_values(node)
    given = {**from_files, **node.parameters}
    for source, values in (("params file", from_files), ("parameters", node.parameters)):
        for key, value in values.items():
            if key in BUILTIN_PARAMETERS:
                continue
            try:
                schema.check(key, value)
            except SchemaError as exc:
                raise ScenarioError(f"{where}: {source}: {exc}") from None
    if derived is not None:
        node.parameters = {**node_parameters(schema, derived, node.parameters), **node.parameters}
    return given


def builtin_scenarios() -> dict[str, Path]:
    """Scenario files shipped with bridge_bringup, by name (file stem)."""
    folder = Path(str(resources.files("bridge_bringup"))) / "scenarios"
    return {p.stem: p for p in sorted(folder.glob("*.yaml"))}


def load_scenario(name_or_path: str, record: bool | None = None) -> Scenario:
    """Load a built-in scenario by name or a scenario file by path (record: as in
    scenario_from_mapping)."""
    path = Path(name_or_path)
    if not path.is_file():
        builtin = builtin_scenarios()
        if name_or_path in builtin:
            path = builtin[name_or_path]
        else:
            raise ScenarioError(
                f"scenario {name_or_path!r}: no such file, and not a built-in "
                f"scenario ({', '.join(builtin) or 'none'})"
            )
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML: {exc}") from exc
    return scenario_from_mapping(data, path.resolve(), record)
