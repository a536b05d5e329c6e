"""Live view node: the running graph relayed to Foxglove, and the operator's page.

    ros2 run bridge_monitor live [--ros-args -p port:=8765 -p host:=127.0.0.1 -p page_port:=8766]

A thin rclpy adapter around bridge_monitor.live_core:

- a Foxglove WebSocket server (foxglove-sdk) on ws://HOST:PORT that advertises one channel per
  relayed topic (schema: the ROS 2 message definition, ``ros2msg``; encoding ``cdr``) and
  forwards each message's CDR bytes exactly as received (raw subscriptions: nothing is decoded
  or re-encoded on the way), so the Foxglove app lists, plots and inspects them;
- an HTTP server on http://HOST:PAGE_PORT/ with the operator's page (static files shipped in
  the package, bridge_monitor/live_page/, plotting library vendored: no internet needed) and
  its data: ``/api/summary`` (live_core.LiveSummary, JSON) and ``/api/stats`` (relay counts).

A slow or vanished client never blocks the relay: the SDK's log() only queues into each
client's outbox of ``backlog`` messages and drops that client's oldest data message when the
outbox is full. The node counts, per client, the messages offered to it (``/api/stats`` and
/diagnostics, ``offered_client_<id>``); what a client received subtracted from it is what it
lost. The node's subscriptions are best effort by default (``qos``), so the graph's reliable
publishers never wait for the relay. They sit on a second node (``<name>_relay``) that no
executor spins: a timer drains them in batches every ``drain_period_s`` (20 ms), which costs a
small fraction of an executor callback per message (tests/benchmarks/bench_live.py). Messages
are stamped with their reception time; the page's high-rate types are decoded at
``deck_rate_hz``. It binds to 127.0.0.1 unless ``host`` says otherwise;
port 0 takes a free port (the log line and /api/stats say which).
"""

from __future__ import annotations

import json
import math
import threading
import time
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any

import foxglove
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from bridge_controller.node_main import spin_node
from bridge_graph.contract import (
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    node_topic,
    s_to_stamp_ns,
    split_stamp,
    stamp_to_s,
    topic_type,
)
from bridge_graph.graph_clock import GraphClock, header_stamp_ns
from bridge_graph.ros_params import declare
from bridge_graph.schema import SchemaError
from bridge_monitor.live_core import (
    ALWAYS_DECODED,
    SUMMARY_TYPES,
    ChannelSpec,
    LiveSummary,
    RelayStats,
    channel_table,
)
from bridge_monitor.recorder_node import message_class
from bridge_monitor.schema import LIVE

#: The page's static files (index.html, live.js, live.css, vendor/).
PAGE_DIR = Path(str(resources.files("bridge_monitor"))) / "live_page"
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json",
    ".png": "image/png",
    ".txt": "text/plain; charset=utf-8",
}


#: The type whose stamps give the graph's time (bridge_graph.graph_clock).
DECK_TYPE = topic_type(DECK_TOPIC)


class _Listener:
    """foxglove ServerListener: subscriptions feed RelayStats (called on the SDK's threads)."""

    def __init__(self, stats: RelayStats) -> None:
        self.stats = stats

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.stats.subscribe(client.id, channel.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self.stats.unsubscribe(client.id, channel.id)


def _never(_msg: Any) -> None:
    """The relay subscriptions' callback: never called (their node is not spun)."""


@dataclass
class _Relay:
    """One relayed topic: its subscription, channel, type, and the class to decode it with
    for the page (None: not decoded), last decoded at decoded_s (reception time, s)."""

    sub: Any
    channel: Any
    msgtype: str
    decode: type | None
    decoded_s: float = -math.inf


class LiveNode(Node):
    """Relays the graph's topics to Foxglove clients and serves the operator's page."""

    def __init__(self, node_name: str = "live", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        v = self._declare_parameters()
        host, port, page_port, qos_name = v["host"], v["port"], v["page_port"], v["qos"]
        backlog, deck_rate, depth, drain_s = (
            v["backlog"],
            v["deck_rate_hz"],
            v["depth"],
            v["drain_period_s"],
        )
        history_s, topics = v["history_s"], v["topics"]
        self.specs: list[ChannelSpec] = channel_table(list(topics))
        self.summary = LiveSummary(history_s=history_s, deck_rate_hz=deck_rate)
        self.stats = RelayStats()
        self.fg_context = foxglove.Context()
        self.server = foxglove.start_server(
            name="bridge live",
            host=host,
            port=port,
            context=self.fg_context,
            # the SDK calls only the callbacks a listener has (not the whole ServerListener)
            server_listener=_Listener(self.stats),  # type: ignore[arg-type]
            message_backlog_size=backlog,
        )
        self.port = self.server.port
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=depth,
            reliability=ReliabilityPolicy.RELIABLE
            if qos_name == "reliable"
            else ReliabilityPolicy.BEST_EFFORT,
        )
        self.channels: dict[str, foxglove.Channel] = {}
        # The subscriptions live on a node that no executor spins: drain() takes their
        # messages in batches (an executor's callback per message costs ~10x more).
        self._relay_node = rclpy.create_node(
            f"{self.get_name()}_relay", context=self.context, start_parameter_services=False
        )
        self._relays: list[_Relay] = []
        self.graph_clock = GraphClock()  # from the deck samples' stamps
        self._decode_period_s = 1.0 / deck_rate
        for spec in self.specs:
            channel = foxglove.Channel(
                spec.topic,
                message_encoding=spec.message_encoding,
                context=self.fg_context,
                schema=foxglove.Schema(
                    name=spec.msgtype, encoding=spec.schema_encoding, data=spec.schema.encode()
                ),
            )
            self.channels[spec.topic] = channel
            cls = message_class(spec.msgtype)
            # the channel keeps the graph's name; the topic is this node's (namespace, remaps)
            topic = self.resolve_topic_name(node_topic(spec.topic))
            sub = self._relay_node.create_subscription(cls, topic, _never, qos, raw=True)
            decode = cls if spec.msgtype in SUMMARY_TYPES else None
            self._relays.append(_Relay(sub, channel, spec.msgtype, decode))
        self.create_timer(drain_s, self.drain, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.page_port: int | None = None
        self._http: ThreadingHTTPServer | None = None
        if page_port >= 0:
            self._http = ThreadingHTTPServer((host, page_port), _page_handler(self))
            self._http.daemon_threads = True
            self.page_port = self._http.server_address[1]
            threading.Thread(target=self._http.serve_forever, name="live_page", daemon=True).start()
        self._diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_timer(
            1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        page = f", page on http://{host}:{self.page_port}/" if self.page_port is not None else ""
        self.get_logger().info(
            f"live: Foxglove WebSocket server on ws://{host}:{self.port} relaying "
            f"{len(self.specs)} topics{page}"
        )

    def _declare_parameters(self) -> dict[str, Any]:
        """Declare the parameters from the schema (bridge_monitor.schema.LIVE); their values."""
        try:
            return declare(self, LIVE)
        except SchemaError as err:
            raise ValueError(str(err)) from None

    # -- relay --------------------------------------------------------------------------------
    def drain(self) -> None:
        """Relay every message waiting in the subscriptions: CDR bytes forwarded as taken,
        stamped with their reception time; the summary's types decoded, the high-rate ones
        (all but MonitorStatus and DiagnosticArray) at most every 1/deck_rate_hz per topic."""
        for r in self._relays:
            while True:
                try:
                    with r.sub.handle:
                        got = r.sub.handle.take_message(r.sub.msg_type, True)
                except InvalidHandle:
                    return  # shutting down
                if got is None:
                    break
                data, info = got
                t_ns = info.get("received_timestamp") or time.time_ns()
                r.channel.log(data, log_time=t_ns)
                if r.msgtype == DECK_TYPE:
                    self._observe_stamp(data)
                self.stats.logged(r.channel.id())
                if r.decode is None:
                    continue
                t_s = stamp_to_s(t_ns)
                if r.msgtype not in ALWAYS_DECODED and t_s - r.decoded_s < self._decode_period_s:
                    continue
                r.decoded_s = t_s
                self.summary.update(r.msgtype, deserialize_message(data, r.decode), t_s)

    def stats_document(self) -> dict[str, Any]:
        """The relay's counts as JSON-ready dict (served at /api/stats)."""
        return {
            "port": self.port,
            "page_port": self.page_port,
            "channels": {s.topic: self.channels[s.topic].id() for s in self.specs},
            **self.stats.as_dict(),
        }

    def _observe_stamp(self, data: bytes) -> None:
        stamp_ns = header_stamp_ns(data)
        if stamp_ns is not None:
            self.graph_clock.observe(stamp_to_s(stamp_ns), self._now())

    def _now(self) -> float:
        return stamp_to_s(self.get_clock().now().nanoseconds)

    def publish_diagnostics(self) -> None:
        """One DiagnosticStatus 'live: relay' with the relay's counts, on /diagnostics,
        stamped with graph time (bridge_graph.graph_clock)."""
        st = self.stats.as_dict()
        s = DiagnosticStatus()
        s.level = DiagnosticStatus.OK
        s.name = "live: relay"
        s.hardware_id = "live"
        s.message = (
            f"{len(st['subscribed_clients'])} client(s) subscribed, "
            f"{st['relayed']} messages relayed"
        )
        s.values = [
            KeyValue(key="port", value=str(self.port)),
            KeyValue(key="relayed", value=str(st["relayed"])),
        ]
        s.values += [
            KeyValue(key=f"offered_client_{c}", value=str(n))
            for c, n in sorted(st["offered_by_client"].items())
        ]
        arr = DiagnosticArray()
        arr.header.stamp.sec, arr.header.stamp.nanosec = split_stamp(
            s_to_stamp_ns(self.graph_clock.now(self._now()))
        )
        arr.status = [s]
        self._diag.publish(arr)

    def destroy_node(self) -> None:
        """Stop the page and the WebSocket server, then the node."""
        if self._http is not None:
            self._http.shutdown()
            self._http.server_close()
            self._http = None
        self.server.stop()
        self._relay_node.destroy_node()
        super().destroy_node()


def _page_handler(node: LiveNode) -> type[BaseHTTPRequestHandler]:
    """An HTTP handler class serving the page's files and its two JSON documents."""

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            path = self.path.split("?", 1)[0]
            if path == "/api/summary":
                return self._send_json(node.summary.snapshot(time.time()))
            if path == "/api/stats":
                return self._send_json(node.stats_document())
            rel = Path("index.html" if path in ("", "/") else path.lstrip("/"))
            target = PAGE_DIR / rel
            if rel.is_absolute() or ".." in rel.parts or not target.is_file():
                return self.send_error(HTTPStatus.NOT_FOUND)  # only the page's own files
            body = target.read_bytes()
            self.send_response(HTTPStatus.OK)
            self.send_header(
                "Content-Type", CONTENT_TYPES.get(target.suffix, "application/octet-stream")
            )
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)
            return None

        def _send_json(self, doc: dict[str, Any]) -> None:
            body = json.dumps(doc, allow_nan=False).encode()
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "application/json")
            self.send_header("Cache-Control", "no-store")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - base signature
            return  # no access log on the node's output

    return Handler


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run bridge_monitor live``."""
    spin_node(LiveNode, "live", args)


if __name__ == "__main__":
    main()
