"""A lockstep closed-loop run (plant node + four tendon nodes) recorded by `ros2 bag record`.

The recorder runs as its own process with its default topics; the graph runs in the test
process, where a probe counts every message published on the graph's topics. Recorded count =
published count on every topic, and the recorded commands decode to the ones the probe saw.
"""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from bridge_graph.contract import (
    CLOCK_TOPIC,
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    WIND_TOPIC,
    anchorage_topic,
    command_topic,
)
from bridge_monitor import bag_reader

pytestmark = pytest.mark.ros
ROS2 = Path(__file__).resolve().parents[2] / "ros_ws" / "bin" / "ros2"
KEEP_ALL = QoSProfile(
    depth=1, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE
)


def test_lockstep_run_recorded_count_equals_published(tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    from bridge_graph.contract import CABLES
    from bridge_msgs.msg import AnchorageState, DeckState, TendonCommand, WindState
    from bridge_plant.bridge import load_bridge
    from support.lockstep_graph import lockstep_nodes, run_to_end, tendon_gains

    topics = {anchorage_topic(c): AnchorageState for c in CABLES}
    topics.update({command_topic(c): TendonCommand for c in CABLES})
    topics.update(
        {
            DECK_TOPIC: DeckState,
            WIND_TOPIC: WindState,
            CLOCK_TOPIC: Clock,
            DIAGNOSTICS_TOPIC: DiagnosticArray,
        }
    )
    out = tmp_path / "lockstep"
    rec = subprocess.Popen(
        [str(ROS2), "bag", "record", "-o", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    subscribed: set[str] = set()
    ready = threading.Event()

    def watch() -> None:
        for line in rec.stdout:
            if line.startswith("Subscribed to topic '"):
                subscribed.add(line.split("'")[1])
                if subscribed >= topics.keys():
                    ready.set()

    threading.Thread(target=watch, daemon=True).start()
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    nodes = []
    seen: dict[str, list[object]] = {t: [] for t in topics}
    try:
        bridge = load_bridge("flexible")
        steps, rate = 200, 200.0
        plant, tendons = lockstep_nodes(
            ctx,
            "flexible",
            5,
            rate,
            45.0,
            steps,
            tendon_gains(bridge, "acceleration", 0.1, 10.0),
            startup_wait_s=20.0,
        )
        nodes += [plant, *tendons]
        probe = rclpy.create_node("lockstep_probe", context=ctx)
        nodes.append(probe)
        for topic, cls in topics.items():
            probe.create_subscription(cls, topic, lambda m, t=topic: seen[t].append(m), KEEP_ALL)
        for n in nodes:
            ex.add_node(n)
        end = time.monotonic() + 30.0
        while not ready.is_set() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert ready.is_set(), f"recorder subscribed only to {sorted(subscribed)}"
        run_to_end(ex, plant)
        settle = time.monotonic() + 1.0  # the last answers and the probe's queue
        while time.monotonic() < settle:
            ex.spin_once(timeout_sec=0.05)
    finally:
        if rec.poll() is None:
            rec.send_signal(signal.SIGINT)
        try:
            code = rec.wait(timeout=20)
        except subprocess.TimeoutExpired:
            rec.kill()
            rec.wait()
            code = None
        for n in reversed(nodes):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)
    assert code == 0
    counts = {t.name: t.count for t in bag_reader.summarize(out).topics}
    assert len(seen[anchorage_topic("a_left")]) >= steps
    for topic in topics.keys() - {DIAGNOSTICS_TOPIC}:
        assert counts.get(topic, 0) == len(seen[topic]), topic

    def graph_diagnostics(arrays: list) -> int:  # the recorder's own status runs longer
        return sum(1 for a in arrays if a.status[0].hardware_id != "bag_recorder")

    bag_diags = [
        deserialize_message(m.data, DiagnosticArray)
        for m in bag_reader.iter_messages(out, [DIAGNOSTICS_TOPIC])
    ]
    assert graph_diagnostics(bag_diags) == graph_diagnostics(seen[DIAGNOSTICS_TOPIC])
    assert graph_diagnostics(bag_diags) < len(bag_diags), "the recorder reports its state"
    recorded = [
        deserialize_message(m.data, TendonCommand)
        for m in bag_reader.iter_messages(out, [command_topic("b_right")])
    ]
    assert recorded == seen[command_topic("b_right")]
    assert any(m.ram_displacement_m != 0.0 for m in recorded)
