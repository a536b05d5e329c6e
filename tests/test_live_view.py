"""The live view's relay through a real Foxglove protocol client.

`ros2 run bridge_monitor live` runs in its own process; this process publishes the graph's
topics and talks to the server with tests/support/foxglove_client (websockets), as the Foxglove
app would: every relayed message decodes to the message published, a client that connects
mid-run gets the channels, a vanished client leaves the server relaying, a bad request gets a
protocol error, and a client that stops reading loses messages (counted) without holding up
the relay or the other clients.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message

from bridge_graph.contract import DECK_TOPIC, DIAGNOSTICS_TOPIC, MONITOR_STATUS_TOPIC, WIND_TOPIC
from bridge_monitor.live_core import channel_table
from bridge_monitor.live_node import PAGE_DIR
from support.foxglove_client import FoxgloveClient, start_live
from support.graph_publisher import GraphPublisher

pytestmark = pytest.mark.ros


def wait_for(client: FoxgloveClient, graph: GraphPublisher, topic: str, msg, cid: int) -> bool:
    """Pump client until a message on channel cid decodes to msg (published on topic)."""
    cls = graph.classes[topic]
    return client.until(
        lambda: any(deserialize_message(m.payload, cls) == msg for m in client.by_channel(cid)), 10
    )


@pytest.fixture
def connect(live):
    """Open Foxglove clients to the live node; all are closed at the test's end."""
    opened: list[FoxgloveClient] = []

    def open_client() -> FoxgloveClient:
        opened.append(FoxgloveClient.open(live.port))
        return opened[-1]

    yield open_client
    for c in opened:
        c.close()


@pytest.fixture(scope="module")
def graph():
    pub = GraphPublisher()
    yield pub
    pub.close()


@pytest.fixture(scope="module")
def live(graph):
    proc = start_live("qos:=reliable")
    graph.wait_matched()
    yield proc
    code = proc.stop()
    assert code == 0, "".join(proc.log)[-2000:]


def test_channels_carry_ros2_schemas_and_cdr(connect):
    client = connect()
    ids = client.wait_channels(s.topic for s in channel_table())
    for spec in channel_table():
        ch = client.channels[ids[spec.topic]]
        assert ch["schemaName"] == spec.msgtype
        assert ch["schemaEncoding"] == "ros2msg" and ch["encoding"] == "cdr"
        assert ch["schema"] == spec.schema
    status = client.channels[ids[MONITOR_STATUS_TOPIC]]["schema"]
    assert "float64 zw_margin" in status and "MSG: std_msgs/Header" in status


def test_every_relayed_message_decodes_to_the_published_one(live, graph, connect):
    client = connect()
    ids = client.wait_channels(graph.pubs)
    client.subscribe(ids.values())
    client.until(lambda: len(live.get("/api/stats")["subscribed_clients"]) > 0, 10)
    time.sleep(0.5)  # the subscription reaches the server before the first message
    sent: dict[str, list] = {t: [] for t in graph.pubs}
    for seed in range(1, 21):
        for topic, msg in graph.publish_samples(seed).items():
            sent[topic].append(msg)
        time.sleep(0.01)
    client.until(lambda: len(client.messages) >= 20 * len(ids), 20)
    client.drain(idle_s=1.0)
    for topic, cid in ids.items():
        decoded = [
            deserialize_message(m.payload, graph.classes[topic]) for m in client.by_channel(cid)
        ]
        assert all(m.log_time_ns > 0 for m in client.by_channel(cid))
        # (CDR padding bytes are not defined, so messages are compared decoded)
        mine = [d for d in decoded if d in sent[topic]]
        assert len(mine) == len(sent[topic]), f"{topic}: {len(mine)} of 20 relayed"
        assert all(m in mine for m in sent[topic]), topic
        # /diagnostics also carries the live node's own status; nothing else is extra
        extra = [d for d in decoded if d not in sent[topic]]
        assert (
            all(s.name == "live: relay" for d in extra for s in d.status)
            if topic == DIAGNOSTICS_TOPIC
            else not extra
        ), topic


def test_client_connecting_mid_run_gets_the_channels_and_data(graph, connect):
    for seed in range(30, 40):  # the graph runs before the client comes
        graph.publish_samples(seed)
    client = connect()
    assert client.until(lambda: client.server_info != {}, 10)
    ids = client.wait_channels(graph.pubs)
    client.subscribe([ids[DECK_TOPIC]])
    time.sleep(0.5)
    deck = graph.publish(DECK_TOPIC, graph.sample(DECK_TOPIC, 41))
    assert wait_for(client, graph, DECK_TOPIC, deck, ids[DECK_TOPIC])
    assert not client.by_channel(ids[WIND_TOPIC]), "relayed an unsubscribed channel"


def test_vanished_client_leaves_the_server_relaying(live, graph, connect):
    gone = connect()
    ids = gone.wait_channels(graph.pubs)
    gone.subscribe(ids.values())
    time.sleep(0.3)
    graph.publish_samples(50)
    gone.vanish()  # no close frame: the TCP connection is reset
    for seed in range(51, 61):
        graph.publish_samples(seed)
    time.sleep(0.5)
    assert live.proc.poll() is None, "".join(live.log)[-2000:]
    other = connect()
    ids = other.wait_channels(graph.pubs)
    other.subscribe([ids[WIND_TOPIC]])
    time.sleep(0.5)
    wind = graph.publish(WIND_TOPIC, graph.sample(WIND_TOPIC, 62))
    assert wait_for(other, graph, WIND_TOPIC, wind, ids[WIND_TOPIC])
    assert live.get("/api/stats")["relayed"] > 0


def test_bad_requests_get_protocol_errors_not_a_crash(live, graph, connect):
    client = connect()
    ids = client.wait_channels(graph.pubs)
    bad = [
        "this is not JSON",
        {"op": "noSuchOperation"},
        {"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 99999}]},
        {"op": "subscribe"},
    ]
    for k, request in enumerate(bad, 1):
        client.send(request)
        assert client.until(lambda n=k: len(client.statuses) >= n, 10), request
    assert all(s["level"] == 2 for s in client.statuses), client.statuses
    assert "99999" in client.statuses[2]["message"]
    # the same connection still works, and so does the server
    client.subscribe([ids[WIND_TOPIC]])
    time.sleep(0.5)
    wind = graph.publish(WIND_TOPIC, graph.sample(WIND_TOPIC, 70))
    assert wait_for(client, graph, WIND_TOPIC, wind, ids[WIND_TOPIC])
    assert live.proc.poll() is None


def test_slow_client_drops_for_itself_only_counted():
    """A client process frozen with SIGSTOP (4 KB receive buffer) while the graph floods: its
    outbox (backlog 16) drops the oldest messages, the relay and a second client go on; what
    the relay offered it minus what it received, once thawed, is what it lost."""
    graph = GraphPublisher([MONITOR_STATUS_TOPIC, WIND_TOPIC], name="live_test_flood", depth=20000)
    live = start_live(
        "backlog:=16",
        "qos:=reliable",
        "depth:=10000",
        "topics:=[/bridge/monitor/status, /bridge/wind]",
    )
    slow = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "support.foxglove_client",
            "--port",
            str(live.port),
            "--rcvbuf",
            "4096",
            MONITOR_STATUS_TOPIC,
        ],
        cwd=Path(__file__).parent,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        graph.wait_matched()
        assert slow.stdout.readline().strip() == "subscribed"
        stats = live.get("/api/stats")
        for _ in range(100):
            if stats["subscribed_clients"]:
                break
            time.sleep(0.1)
            stats = live.get("/api/stats")
        slow_id = str(stats["subscribed_clients"][0])
        fast = FoxgloveClient.open(live.port)
        ids = fast.wait_channels(graph.pubs)
        fast.subscribe([ids[WIND_TOPIC]])
        time.sleep(0.5)
        os.kill(slow.pid, signal.SIGSTOP)  # the slow client reads nothing from here on
        n = 20000  # more than the kernel's socket buffers hold (a few MB)
        samples = [graph.sample(MONITOR_STATUS_TOPIC, seed) for seed in range(100)]
        for seed in range(n):
            graph.publish(MONITOR_STATUS_TOPIC, samples[seed % 100])
            if seed % 100 == 0:
                time.sleep(0.01)  # at the pace the relay takes (else the graph's queue drops)
            if seed % 500 == 0:
                graph.publish(WIND_TOPIC, graph.sample(WIND_TOPIC, seed))
                fast.pump(0.01)
        last_wind = graph.publish(WIND_TOPIC, graph.sample(WIND_TOPIC, n))
        assert wait_for(fast, graph, WIND_TOPIC, last_wind, ids[WIND_TOPIC]), (
            "the fast client waited for the frozen one"
        )
        time.sleep(1.0)
        offered = live.get("/api/stats")["offered_by_client"][slow_id]
        os.kill(slow.pid, signal.SIGCONT)
        time.sleep(1.0)
        out, _ = slow.communicate("report\n", timeout=60)
        received = json.loads(out.strip().splitlines()[-1])["received"][MONITOR_STATUS_TOPIC]
        dropped = offered - received
        print(f"\nfrozen client: offered {offered}, received {received}, dropped {dropped}")
        # (offered < n when the relay's own subscription fell behind the flood: the graph's
        # keep-last queues then drop for it, which is not what this test is about)
        assert 0 < received < offered and dropped > 0
        assert live.proc.poll() is None
        fast.close()
    finally:
        if slow.poll() is None:
            os.kill(slow.pid, signal.SIGCONT)
            slow.kill()
        assert live.stop() == 0, "".join(live.log)[-2000:]
        graph.close()


def test_page_server_serves_its_files_only(live):
    import http.client

    def get(path: str) -> tuple[int, bytes]:
        conn = http.client.HTTPConnection("127.0.0.1", live.page_port, timeout=10)
        conn.request("GET", path)
        r = conn.getresponse()
        return r.status, r.read()

    vendored = PAGE_DIR / "vendor" / "uPlot.iife.min.js"
    assert get("/vendor/uPlot.iife.min.js") == (200, vendored.read_bytes())
    status, body = get("/")
    assert status == 200 and b"vendor/uPlot.iife.min.js" in body and b"http" not in body
    for bad in (
        "/../live_node.py",
        "/vendor/../../live_core.py",
        "/%2e%2e/setup.py",
        "/no_such_file.js",
    ):
        assert get(bad)[0] == 404, bad
