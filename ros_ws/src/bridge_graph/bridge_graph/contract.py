"""The graph's contract: every fact that more than one node, tool or test relies on.

Cable ids, topic names and their message types, frame ids, tendon modes, diagnostic levels,
stamp conversion and unit constants are written here and nowhere else. Pure Python with no ROS
import, so that every layer above (messages aside) can use it: the plain physics modules, the
nodes, the bag tools, the system layer and the tests.

Axes and units follow REP-103: SI units; the deck's vertical deflection Z is positive up, the
rotation alpha positive nose up about the span axis; a cable's side is +1 on the left, -1 on the
right of the deck seen from the span's start.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

from bridge_graph.schema import Param

# -- cables ----------------------------------------------------------------------------------

#: The four stay cables, as `<station>_<side>`: stations a (x = l/3) and b (x = 2l/3).
CABLES: tuple[str, ...] = ("a_left", "a_right", "b_left", "b_right")
#: Side sign of a cable's anchorage: +1 left, -1 right.
SIDE_SIGN: dict[str, float] = {"left": 1.0, "right": -1.0}


def side_sign(cable: str) -> float:
    """+1 for a left cable, -1 for a right one (cable ids are <station>_<side>)."""
    side = cable.rsplit("_", 1)[-1]
    if side not in SIDE_SIGN:
        raise ValueError(f"cable id {cable!r} does not end in _left or _right")
    return SIDE_SIGN[side]


# -- topics ----------------------------------------------------------------------------------

#: Every graph topic sits under this namespace (a recorder's default selection).
NAMESPACE = "/bridge"
WIND_TOPIC = "/bridge/wind"
DECK_TOPIC = "/bridge/deck/midspan"
MONITOR_STATUS_TOPIC = "/bridge/monitor/status"
DIAGNOSTICS_TOPIC = "/diagnostics"
CLOCK_TOPIC = "/clock"
#: A recorder's progress (std_msgs/Header; its stamp: the latest deck sample written to the bag),
#: from `bridge_monitor record --progress`: a lockstep plant waits on it, so that the bag stays
#: complete at any speed (bridge_plant.recorder_pacing). It steers the recording and is not one
#: of the graph's recorded topics (not in TOPIC_TYPES).
RECORDER_PROGRESS_TOPIC = "/bridge/recorder/progress"
#: std_msgs/String, latched: the cables (comma-separated ids, CABLES order) whose command topic
#: the recorder's subscription is matched with a publisher, sent when that set changes. A
#: lockstep plant that waits for the recorder at startup also waits until this lists every
#: tendon it found: commands published before the recorder has matched their tendon's writer
#: never reach the bag (DDS discovery takes its time per pair of processes). Not recorded.
RECORDER_MATCHED_TOPIC = "/bridge/recorder/matched"
#: The recorder node's name (`bridge_monitor record`): its /diagnostics status and hardware id,
#: and the node a lockstep plant waits for at startup.
RECORDER_NODE = "bag_recorder"
#: std_msgs/String, latched, private to a tendon supervisor (``~/tendons_reachable``, e.g.
#: /supervisor/tendons_reachable): the tendon nodes (fully qualified names, comma-separated)
#: whose lifecycle services the supervisor reaches, sent when that set changes. A lockstep plant
#: that names the supervisor in startup_wait_for waits until it lists every tendon node found
#: on the command topics: a decision taken before the supervisor reaches a tendon reaches it only
#: at the supervisor's next check, so the sample at which the tendons switch would depend on
#: service discovery. Outside the graph's namespace: not recorded.
SUPERVISOR_REACHABLE_TOPIC = "~/tendons_reachable"

ANCHORAGE_PATTERN = "/bridge/anchorage/<cable>"
COMMAND_PATTERN = "/bridge/tendon/<cable>/command"
LAW_PATTERN = "/bridge/tendon/<cable>/law"


def anchorage_topic(cable: str) -> str:
    """The anchorage sensor topic of one cable (bridge_msgs/AnchorageState)."""
    return ANCHORAGE_PATTERN.replace("<cable>", cable)


def command_topic(cable: str) -> str:
    """The ram command topic of one cable's tendon (bridge_msgs/TendonCommand)."""
    return COMMAND_PATTERN.replace("<cable>", cable)


def law_topic(cable: str) -> str:
    """The latched feedback-law topic of one cable's tendon (bridge_msgs/TendonLaw)."""
    return LAW_PATTERN.replace("<cable>", cable)


def law_topic_beside(command: str) -> str:
    """The law topic that goes with a (possibly remapped) command topic: its sibling `law`."""
    return command.rsplit("/", 1)[0] + "/" + LAW_PATTERN.rsplit("/", 1)[1]


#: Message type of each of the graph's topics; `<cable>` stands for each of CABLES.
TOPIC_TYPES: dict[str, str] = {
    ANCHORAGE_PATTERN: "bridge_msgs/msg/AnchorageState",
    COMMAND_PATTERN: "bridge_msgs/msg/TendonCommand",
    LAW_PATTERN: "bridge_msgs/msg/TendonLaw",
    DECK_TOPIC: "bridge_msgs/msg/DeckState",
    WIND_TOPIC: "bridge_msgs/msg/WindState",
    MONITOR_STATUS_TOPIC: "bridge_msgs/msg/MonitorStatus",
    DIAGNOSTICS_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
    CLOCK_TOPIC: "rosgraph_msgs/msg/Clock",
}
#: Liveliness lease of the ram commands (automatic liveliness), s: the tendons offer it and the
#: ram's side requires it, so a tendon that stops (killed, crashed, cut off) is known to be gone
#: within this time. A command publisher that offers no lease (or a longer one) is refused.
COMMAND_LEASE_S = 0.5
#: The plant's and the tendons' parameter that takes the lease off the commands, and its text.
COMMAND_LEASE_PARAMETER = "command_lease"
COMMAND_LEASE_DESCRIPTION = (
    f"the ram commands' liveliness lease (automatic, {COMMAND_LEASE_S:g} s): true (the "
    "contract) wherever the plant and a tendon may be in different processes; false only where "
    "they share one process, as bridge-run sets it in a node group that holds the plant and "
    "every tendon: there a tendon cannot be gone while the plant runs, and the lease costs a "
    "timer restart on every command. A tendon without the lease does not connect to a plant "
    "that requires it"
)
COMMAND_LEASE_PARAM = Param(
    COMMAND_LEASE_PARAMETER, True, COMMAND_LEASE_DESCRIPTION, read_only=True
)
#: Topics published latched (transient-local durability); a late subscriber still gets them.
LATCHED_PATTERNS: frozenset[str] = frozenset({LAW_PATTERN})


# -- ROS namespaces (several bridges on one network) --------------------------------------------
# The names above are the topics as they resolve at the root namespace, which is what a bag of
# a graph started without a namespace holds. Nodes create the graph's own topics by relative
# names (`node_topic`), so a graph started under `-r __ns:=/NAME` has them beneath /NAME. The
# ROS-wide topics keep their absolute names in the code, as ROS has them; a graph started under a
# namespace remaps them beneath it (`namespace_remaps`), so that two bridges' clocks and
# diagnostics do not mix.

#: Topics that every ROS node names absolutely (diagnostics; the simulated clock).
ROS_WIDE_TOPICS: frozenset[str] = frozenset({DIAGNOSTICS_TOPIC, CLOCK_TOPIC})
_NAME_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def supervisor_reachable_topic(supervisor: str) -> str:
    """The name another node subscribes to a supervisor's SUPERVISOR_REACHABLE_TOPIC with
    (relative to that node's namespace: the supervisor's node name and the private topic)."""
    return f"{supervisor}/{SUPERVISOR_REACHABLE_TOPIC.removeprefix('~/')}"


def node_topic(topic: str) -> str:
    """The name a node creates one of the graph's topics with: relative for the graph's own
    (`bridge/wind`: /bridge/wind at the root, /NAME/bridge/wind under namespace /NAME),
    absolute for the ROS-wide ones and for any other absolute name it is given."""
    if topic in ROS_WIDE_TOPICS or not (topic == NAMESPACE or topic.startswith(NAMESPACE + "/")):
        return topic
    return topic[1:]


def check_namespace(namespace: str) -> str:
    """A ROS namespace in its absolute form ("b1" and "/b1/" give "/b1"; "" and "/" give "");
    ValueError naming the rule for anything that is not one."""
    ns = namespace.strip("/")
    if not ns:
        return ""
    for token in ns.split("/"):
        if not _NAME_TOKEN.fullmatch(token):
            raise ValueError(
                f"namespace {namespace!r}: each part must be letters, digits and underscores, "
                "not starting with a digit (e.g. /bridge_2 or /site/north)"
            )
    return "/" + ns


def namespaced(topic: str, namespace: str) -> str:
    """Where one of the graph's topics (as named above) resolves for a graph started under
    `namespace` with `namespace_remaps`."""
    return check_namespace(namespace) + topic


def namespace_remaps(namespace: str) -> list[str]:
    """The --ros-args that start a node of a bridge's graph under `namespace` (nothing for the
    root): the node's namespace, and the ROS-wide topics remapped beneath it."""
    ns = check_namespace(namespace)
    if not ns:
        return []
    args = ["-r", f"__ns:={ns}"]
    for topic in sorted(ROS_WIDE_TOPICS):
        args += ["-r", f"{topic}:={ns}{topic}"]
    return args


def split_namespace(topic: str) -> tuple[str, str] | None:
    """(namespace, topic as named above) of one of the graph's topics under any namespace
    ("" for the root), or None for a foreign topic: "/b1/bridge/wind" gives
    ("/b1", "/bridge/wind"), "/b1/clock" ("/b1", "/clock")."""
    parts = topic.split("/")
    for i in range(1, len(parts)):
        head, tail = "/".join(parts[:i]), "/" + "/".join(parts[i:])
        if pattern_of(tail) is not None:
            return head, tail
    return None


def cable_of(topic: str, pattern: str) -> str | None:
    """The cable id in `topic` if it matches a `<cable>` pattern, else None."""
    head, _, tail = pattern.partition("<cable>")
    if not _ or not (topic.startswith(head) and topic.endswith(tail)):
        return None
    cable = topic[len(head) : len(topic) - len(tail)]
    return cable if cable in CABLES else None


def pattern_of(topic: str) -> str | None:
    """The TOPIC_TYPES key that `topic` is an instance of, or None for a foreign topic."""
    for pattern in TOPIC_TYPES:
        if topic == pattern or ("<cable>" in pattern and cable_of(topic, pattern) is not None):
            return pattern
    return None


def topic_type(topic: str) -> str | None:
    """The message type of one of the graph's topics, or None for a foreign topic."""
    pattern = pattern_of(topic)
    return None if pattern is None else TOPIC_TYPES[pattern]


def graph_topics() -> Iterator[str]:
    """Every concrete topic of the graph (patterns expanded over CABLES)."""
    for pattern in TOPIC_TYPES:
        if "<cable>" in pattern:
            yield from (pattern.replace("<cable>", c) for c in CABLES)
        else:
            yield pattern


# -- frames ----------------------------------------------------------------------------------

DECK_FRAME = "deck_midspan"
WIND_FRAME = "wind"
#: The monitor's status describes the whole bridge.
BRIDGE_FRAME = "bridge"


def anchorage_frame(cable: str) -> str:
    """Frame of a cable's deck anchorage (its sensors)."""
    return f"anchorage_{cable}"


def tendon_frame(cable: str) -> str:
    """Frame of a cable's ram (its commands and law)."""
    return f"tendon_{cable}"


def frame_of(topic: str) -> str:
    """The frame id a graph topic's messages carry ('' for topics without a header frame)."""
    for pattern, frame in (
        (ANCHORAGE_PATTERN, anchorage_frame),
        (COMMAND_PATTERN, tendon_frame),
        (LAW_PATTERN, tendon_frame),
    ):
        cable = cable_of(topic, pattern)
        if cable is not None:
            return frame(cable)
    return {DECK_TOPIC: DECK_FRAME, WIND_TOPIC: WIND_FRAME, MONITOR_STATUS_TOPIC: BRIDGE_FRAME}.get(
        topic, ""
    )


def fixed_strings(topic: str) -> dict[str, str]:
    """The string fields, by dotted path, of the messages that the graph's own nodes publish on
    one of its per-sample topics (the clock, the deck, the wind, an anchorage, a command): fixed
    per topic, so that those messages have a fixed layout (bridge_graph.wire.FixedCdr)."""
    if topic == CLOCK_TOPIC:
        return {}
    strings = {"header.frame_id": frame_of(topic)}
    for pattern in (ANCHORAGE_PATTERN, COMMAND_PATTERN):
        cable = cable_of(topic, pattern)
        if cable is not None:
            strings["cable_id"] = cable
    return strings


# -- tendon modes and diagnostic levels ------------------------------------------------------

#: bridge_msgs/TendonCommand MODE_* values and their names.
MODE_INACTIVE, MODE_ACTIVE, MODE_HOLD, MODE_FAULT = 0, 1, 2, 3
MODE_NAMES: dict[int, str] = {
    MODE_INACTIVE: "INACTIVE",
    MODE_ACTIVE: "ACTIVE",
    MODE_HOLD: "HOLD",
    MODE_FAULT: "FAULT",
}
#: diagnostic_msgs/DiagnosticStatus levels and their names.
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES: dict[int, str] = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}


def mode_name(mode: int) -> str:
    """The name of a tendon mode value; the number itself for an unknown one."""
    return MODE_NAMES.get(int(mode), str(mode))


def level_name(level: int) -> str:
    """The name of a diagnostic level; the number itself for an unknown one."""
    return LEVEL_NAMES.get(int(level), str(level))


# -- stamps ----------------------------------------------------------------------------------
# ROS stamps are integer nanoseconds. A lockstep ROS run equals the in-process simulator number
# for number because every component turns sample k into a stamp, and a stamp into seconds, with
# these functions only.

NS_PER_S = 1_000_000_000


def sample_stamp_ns(k: int, rate_hz: float) -> int:
    """Stamp (ns) of sample k of a fixed-rate run starting at t = 0: round(k / rate * 1e9)."""
    return round(k * NS_PER_S / rate_hz)


def sample_index(stamp_ns: int, rate_hz: float) -> int:
    """The sample number k of a stamp (ns) on a fixed-rate stream: the inverse of
    sample_stamp_ns, rounded to the nearest sample (jitter under half a period is tolerated)."""
    return round(stamp_ns * rate_hz / NS_PER_S)


def stamp_to_s(stamp_ns: int) -> float:
    """Seconds of an integer-nanosecond stamp."""
    return stamp_ns / NS_PER_S


def s_to_stamp_ns(t_s: float) -> int:
    """Integer-nanosecond stamp of a time in seconds (rounded to the nearest ns)."""
    return round(t_s * NS_PER_S)


def split_stamp(stamp_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of builtin_interfaces/Time for a stamp in ns (non-negative)."""
    return divmod(int(stamp_ns), NS_PER_S)


def time_ns(stamp: object) -> int:
    """Nanoseconds of a builtin_interfaces/Time (anything with `sec` and `nanosec`)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)  # type: ignore[attr-defined]


def time_s(stamp: object) -> float:
    """Seconds of a builtin_interfaces/Time (anything with `sec` and `nanosec`)."""
    return stamp_to_s(time_ns(stamp))


# -- units -----------------------------------------------------------------------------------

#: One mechanical horsepower (550 ft lbf/s = 745.6998716 W), W, to the 8 figures the monitor has
#: always published in MonitorStatus.total_mean_power_hp.
WATTS_PER_HP = 745.69987
#: Standard gravity, m/s^2.
G_MPS2 = 9.80665


def watts_to_hp(p_w: float) -> float:
    """Horsepower of a power in W."""
    return p_w / WATTS_PER_HP


def hp_to_watts(p_hp: float) -> float:
    """Watts of a power in hp."""
    return p_hp * WATTS_PER_HP
