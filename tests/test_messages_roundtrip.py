"""Every bridge_msgs type, every field non-default, crosses from one OS process to another."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, QoSReliabilityPolicy

from support.msg_samples import MESSAGE_TYPES, message_class, sample

pytestmark = pytest.mark.ros
HERE = Path(__file__).resolve().parent


def test_samples_differ_from_defaults() -> None:
    for name in MESSAGE_TYPES:
        cls = message_class(name)
        default, filled = cls(), sample(name)
        for field in cls.get_fields_and_field_types():
            assert getattr(filled, field) != getattr(default, field), f"{name}.{field}"


def test_every_message_type_crosses_processes() -> None:
    proc = subprocess.Popen([sys.executable, str(HERE / "support" / "publish_samples.py")])
    context = rclpy.Context()
    rclpy.init(context=context)
    received: dict[str, object] = {}
    try:
        node = rclpy.create_node("bridge_msgs_roundtrip_check", context=context)
        qos = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE)
        for name in MESSAGE_TYPES:
            node.create_subscription(
                message_class(name),
                f"/roundtrip/{name}",
                lambda msg, n=name: received.setdefault(n, msg),
                qos,
            )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 30.0
        while len(received) < len(MESSAGE_TYPES) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            assert proc.poll() is None, "the publisher process died"
        missing = sorted(set(MESSAGE_TYPES) - set(received))
        assert not missing, f"nothing arrived on: {missing}"
        for name in MESSAGE_TYPES:
            assert received[name] == sample(name), name
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
