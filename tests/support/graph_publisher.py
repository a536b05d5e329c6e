"""Publish the graph's topics from a test process: filled samples of each topic's type, or
messages a test builds, on a node of its own context (the live view's tests).

A background thread spins the node, so that a test can publish while it talks to a server.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterable
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from bridge_monitor.live_core import channel_table
from bridge_monitor.recorder_node import message_class
from support.msg_samples import fill


class GraphPublisher:
    """Publishers of topics (default: every relayed topic) with their graph types."""

    def __init__(
        self,
        topics: Iterable[str] | None = None,
        name: str = "live_test_publisher",
        depth: int = 1000,
    ) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE
        )
        specs = channel_table(list(topics) if topics is not None else None)
        self.types = {s.topic: s.msgtype for s in specs}
        self.classes = {s.topic: message_class(s.msgtype) for s in specs}
        self.pubs = {t: self.node.create_publisher(c, t, qos) for t, c in self.classes.items()}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            with contextlib.suppress(Exception):
                self.executor.spin_once(timeout_sec=0.05)

    def wait_matched(self, timeout_s: float = 30.0) -> None:
        """Wait until every publisher has a subscriber (the live node's)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if all(p.get_subscription_count() > 0 for p in self.pubs.values()):
                return
            time.sleep(0.05)
        missing = [t for t, p in self.pubs.items() if p.get_subscription_count() == 0]
        raise AssertionError(f"no subscriber on {missing}")

    def sample(self, topic: str, seed: int) -> Any:
        """A message of topic's type with every field set from seed."""
        return fill(self.classes[topic](), seed)

    def publish(self, topic: str, msg: Any) -> Any:
        self.pubs[topic].publish(msg)
        return msg

    def publish_samples(self, seed: int) -> dict[str, Any]:
        """One filled sample on every topic; the messages by topic."""
        return {t: self.publish(t, self.sample(t, seed)) for t in self.pubs}

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
