"""Live view logic without rclpy: the relayed channel table, the operator page's summary and the
relay's per-client counts. The live node (bridge_monitor.live_node) is a thin adapter
around these.

Channels: one per relayed topic, with the topic's ROS 2 message type as schema name, its
message definition (``ros2msg`` text, dependencies appended as rosbag2 and MCAP write them) as
schema, and ``cdr`` as message encoding, so the Foxglove app decodes the CDR bytes as received.
The definitions come from the same typestore as the bags' (bag_types.typestore: the installed
bridge_msgs .msg files), so a field added to a message is relayed without a change here.

Summary: what the operator's page shows, built from decoded messages by message type (never by
topic name): the worst diagnostic level and its message, the mean wind, sigma_Z, the control
power, every MonitorStatus field whose name contains ``margin`` or ``flutter_speed`` (read by
name, absent ones simply missing), the tendon modes, and short histories of the midspan deck
motion and of sigma_Z for the page's scrolling plots. Times are seconds; lengths metres; power
watts and mechanical horsepower; speeds m/s. NaN (a value the monitor cannot compute yet)
becomes null in the JSON.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from bridge_graph import contract
from bridge_monitor import bag_types

#: Topics relayed when none are named: the graph's topics (contract.TOPIC_TYPES) but /clock and the
#: tendons' latched law topics (configuration, not live data).
DEFAULT_PATTERNS = tuple(
    p
    for p in contract.TOPIC_TYPES
    if p != contract.CLOCK_TOPIC and p not in contract.LATCHED_PATTERNS
)
#: Severity order used for "the worst": OK < WARN < STALE < ERROR.
SEVERITY = {0: 0, 1: 1, 3: 2, 2: 3}
#: MonitorStatus fields shown on the page: names containing one of these (see status_fields).
STATUS_FIELD_KEYS = ("margin", "flutter_speed")
#: Message types the summary reads (the relay decodes only these).
SUMMARY_TYPES = (
    "bridge_msgs/msg/DeckState",
    "bridge_msgs/msg/WindState",
    "bridge_msgs/msg/TendonCommand",
    "bridge_msgs/msg/MonitorStatus",
    "diagnostic_msgs/msg/DiagnosticArray",
)
#: Of those, the low-rate ones, decoded always (the others at the page's rate).
ALWAYS_DECODED = ("bridge_msgs/msg/MonitorStatus", "diagnostic_msgs/msg/DiagnosticArray")


def default_topics() -> list[str]:
    """The graph's relayed topics, ``<cable>`` expanded to the four cables."""
    topics = []
    for pattern in DEFAULT_PATTERNS:
        cables = contract.CABLES if "<cable>" in pattern else ("",)
        topics += [pattern.replace("<cable>", c) for c in cables]
    return topics


def graph_topic(msgtype: str, cable: str = "") -> str:
    """The graph's topic of msgtype (for a per-cable type, the topic of cable)."""
    for pattern, t in contract.TOPIC_TYPES.items():
        if t == msgtype:
            return pattern.replace("<cable>", cable)
    raise ValueError(f"no graph topic has type {msgtype}")


@dataclass(frozen=True)
class ChannelSpec:
    """One relayed channel: topic, ROS 2 type, schema text (ros2msg) and encodings."""

    topic: str
    msgtype: str
    schema: str
    message_encoding: str = "cdr"
    schema_encoding: str = "ros2msg"


def channel_table(
    topics: Sequence[str] | None = None, types: Mapping[str, str] | None = None
) -> list[ChannelSpec]:
    """The channels for topics (default: default_topics()).

    A topic's type is types[topic] if given, else the graph's (bag_types.graph_topic_type).
    Raises ValueError for a topic whose type is unknown or has no message definition.
    """
    store = bag_types.typestore()
    specs = []
    for topic in topics or default_topics():
        try:
            msgtype = (types or {}).get(topic) or bag_types.graph_topic_type(topic)
        except bag_types.BagError as exc:
            raise ValueError(f"{topic}: not one of the graph's topics; name its type") from exc
        if not bag_types.ensure_type(msgtype, store):
            raise ValueError(f"{topic}: no message definition found for {msgtype}")
        schema = store.generate_msgdef(msgtype, ros_version=2)[0]
        specs.append(ChannelSpec(topic, msgtype, schema))
    return specs


# -- reading messages by field name ---------------------------------------------------------
def message_fields(msg: Any) -> list[str]:
    """Field names of a message object: rclpy (get_fields_and_field_types) or rosbags
    (dataclass) messages."""
    getter = getattr(msg, "get_fields_and_field_types", None)
    if getter is not None:
        return list(getter())
    if dataclasses.is_dataclass(msg):
        return [f.name for f in dataclasses.fields(msg)]
    return [n for n in getattr(msg, "__slots__", ()) if not n.startswith("_")]


def finite_or_none(value: Any) -> float | None:
    """value as a float, or None when it is NaN, infinite or not a number (JSON null)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _level(value: Any) -> int:
    """A level as int (rclpy gives DiagnosticStatus.level as bytes, MonitorStatus's as int)."""
    if isinstance(value, bytes | bytearray):
        return value[0] if value else 0
    return int(value)


def stamp_s(msg: Any) -> float:
    """The header stamp of msg, s."""
    result: float = contract.time_s(msg.header.stamp)
    return result


def status_fields(msg: Any, keys: Iterable[str] = STATUS_FIELD_KEYS) -> dict[str, Any]:
    """Every field of a MonitorStatus whose name contains one of keys, by name.

    Numbers become float or None (NaN); booleans stay booleans. Fields the message does not
    have are simply absent, so a status with more (or fewer) margins shows what it carries.
    """
    out: dict[str, Any] = {}
    for name in message_fields(msg):
        if any(k in name for k in keys):
            value = getattr(msg, name)
            out[name] = value if isinstance(value, bool) else finite_or_none(value)
    return out


def tendon_mode_names() -> dict[int, str]:
    """TendonCommand's MODE_* constants by value (from the message definition)."""
    store = bag_types.typestore()
    cls = store.types["bridge_msgs/msg/TendonCommand"]
    return {int(getattr(cls, n)): n[len("MODE_") :] for n in dir(cls) if n.startswith("MODE_")}


# -- the page's summary ---------------------------------------------------------------------
@dataclass
class _Diag:
    level: int
    message: str
    received_s: float


class LiveSummary:
    """What the operator's page shows, updated from decoded messages (thread-safe).

    history_s: length of the scrolling histories, s (stamp time). deck_rate_hz: the deck motion
    history keeps at most this many samples per second of stamp time. diag_expire_s: a
    diagnostic entry not refreshed for this long (receive time, s) no longer counts.
    """

    def __init__(
        self, history_s: float = 60.0, deck_rate_hz: float = 20.0, diag_expire_s: float = 10.0
    ) -> None:
        if history_s <= 0 or deck_rate_hz <= 0 or diag_expire_s <= 0:
            raise ValueError("history_s, deck_rate_hz and diag_expire_s must be > 0")
        self.history_s = history_s
        self.deck_period_s = 1.0 / deck_rate_hz
        self.diag_expire_s = diag_expire_s
        self._lock = threading.Lock()
        self._modes_by_value = tendon_mode_names()
        self.deck: deque[tuple[float, float, float]] = deque()
        self.sigma: deque[tuple[float, float]] = deque()
        self.status: dict[str, Any] = {}
        self.status_fields: dict[str, Any] = {}
        self.wind_mps: float | None = None
        self.modes: dict[str, str] = {}
        self.diagnostics: dict[tuple[str, str], _Diag] = {}
        self.t_s: float | None = None
        self.messages = 0

    def update(self, msgtype: str, msg: Any, received_s: float) -> None:
        """Take one decoded message of msgtype, received at received_s (wall clock, s)."""
        with self._lock:
            self.messages += 1
            if msgtype == "bridge_msgs/msg/DeckState":
                t = stamp_s(msg)
                self.t_s = t
                if self.deck and t < self.deck[-1][0]:
                    self.deck.clear()  # the stamps went back: a new run (or a replayed bag)
                if not self.deck or t - self.deck[-1][0] >= self.deck_period_s - 1e-6:
                    self.deck.append((t, float(msg.z_left_m), float(msg.z_right_m)))
                    _trim(self.deck, t - self.history_s)
            elif msgtype == "bridge_msgs/msg/WindState":
                self.wind_mps = finite_or_none(msg.mean_speed_mps)
            elif msgtype == "bridge_msgs/msg/TendonCommand":
                mode = int(msg.mode)
                self.modes[msg.cable_id] = self._modes_by_value.get(mode, str(mode))
            elif msgtype == "bridge_msgs/msg/MonitorStatus":
                self._on_status(msg, received_s)
            elif msgtype == "diagnostic_msgs/msg/DiagnosticArray":
                for st in msg.status:
                    self.diagnostics[(st.hardware_id, st.name)] = _Diag(
                        _level(st.level), str(st.message), received_s
                    )

    def _on_status(self, msg: Any, received_s: float) -> None:
        t = stamp_s(msg)
        sig_l, sig_r = finite_or_none(msg.sigma_z_left_m), finite_or_none(msg.sigma_z_right_m)
        sigma = max((s for s in (sig_l, sig_r) if s is not None), default=None)
        self.status = {
            "t_s": t,
            "window_filled_s": finite_or_none(msg.window_filled_s),
            "mean_wind_mps": finite_or_none(msg.mean_wind_mps),
            "sigma_z_m": sigma,
            "sigma_z_left_m": sig_l,
            "sigma_z_right_m": sig_r,
            "total_mean_power_w": finite_or_none(msg.total_mean_power_w),
            "total_mean_power_hp": finite_or_none(msg.total_mean_power_hp),
            "tendon_mean_power_w": {
                c: finite_or_none(p)
                for c, p in zip(msg.cable_ids, msg.tendon_mean_power_w, strict=False)
            },
            "level": _level(msg.level),
            "message": str(msg.message),
        }
        self.status_fields = status_fields(msg)
        self.diagnostics[("bridge", "monitor status")] = _Diag(
            _level(msg.level), str(msg.message), received_s
        )
        if sigma is not None:
            if self.sigma and t < self.sigma[-1][0]:
                self.sigma.clear()  # the stamps went back: a new run (or a replayed bag)
            self.sigma.append((t, sigma))
            _trim(self.sigma, t - self.history_s)

    def worst(self, now_s: float) -> dict[str, Any]:
        """The worst diagnostic among the entries received within diag_expire_s of now_s:
        {"level", "level_name", "name", "message"}; level None when there is none."""
        live = [
            (k, d)
            for k, d in self.diagnostics.items()
            if now_s - d.received_s <= self.diag_expire_s
        ]
        if not live:
            return {
                "level": None,
                "level_name": "no diagnostics",
                "name": "",
                "hardware_id": "",
                "message": "",
            }
        (hw, name), d = max(live, key=lambda kd: SEVERITY.get(kd[1].level, 3))
        return {
            "level": d.level,
            "level_name": contract.level_name(d.level),
            "name": name,
            "hardware_id": hw,
            "message": d.message,
        }

    def snapshot(self, now_s: float) -> dict[str, Any]:
        """The page's JSON document (see the module docstring)."""
        with self._lock:
            status = dict(self.status)
            wind = status.get("mean_wind_mps")
            return {
                "t_s": self.t_s,
                "worst": self.worst(now_s),
                "mean_wind_mps": wind if wind is not None else self.wind_mps,
                "status": status,
                "status_fields": dict(self.status_fields),
                "tendon_modes": {c: self.modes[c] for c in sorted(self.modes)},
                "deck": {
                    "t_s": [d[0] for d in self.deck],
                    "z_left_m": [d[1] for d in self.deck],
                    "z_right_m": [d[2] for d in self.deck],
                },
                "sigma_z": {
                    "t_s": [s[0] for s in self.sigma],
                    "sigma_z_m": [s[1] for s in self.sigma],
                },
                "messages": self.messages,
            }


def _trim(history: deque[Any], oldest_s: float) -> None:
    while history and history[0][0] < oldest_s:
        history.popleft()


# -- the relay's counts ---------------------------------------------------------------------
class RelayStats:
    """Messages relayed per channel and offered per client (thread-safe).

    A message is "offered" to a client when it is logged on a channel the client subscribes
    to. The SDK queues it in that client's outbox, which drops its oldest data message when it
    is full (message_backlog_size); so offered minus what a client received is what it lost.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.relayed: dict[int, int] = {}
        self.subscribers: dict[int, set[int]] = {}
        self.offered: dict[int, int] = {}
        self.clients_seen: set[int] = set()

    def subscribe(self, client_id: int, channel_id: int) -> None:
        with self._lock:
            self.subscribers.setdefault(channel_id, set()).add(client_id)
            self.offered.setdefault(client_id, 0)
            self.clients_seen.add(client_id)

    def unsubscribe(self, client_id: int, channel_id: int) -> None:
        with self._lock:
            self.subscribers.get(channel_id, set()).discard(client_id)

    def logged(self, channel_id: int) -> None:
        """Count one message logged on channel_id."""
        with self._lock:
            self.relayed[channel_id] = self.relayed.get(channel_id, 0) + 1
            for client in self.subscribers.get(channel_id, ()):
                self.offered[client] += 1

    def subscribed_clients(self) -> set[int]:
        with self._lock:
            return {c for subs in self.subscribers.values() for c in subs}

    def as_dict(self) -> dict[str, Any]:
        """{"relayed": total, "relayed_by_channel", "offered_by_client", "subscribed_clients"}."""
        with self._lock:
            return {
                "relayed": sum(self.relayed.values()),
                "relayed_by_channel": dict(self.relayed),
                "offered_by_client": dict(self.offered),
                "subscribed_clients": sorted({c for s in self.subscribers.values() for c in s}),
            }
