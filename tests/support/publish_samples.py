"""Publish one filled sample of every bridge_msgs type, repeatedly, until terminated.

Run as a separate OS process by tests/test_messages_roundtrip.py.
"""

from __future__ import annotations

import sys
from pathlib import Path

import rclpy
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from support.msg_samples import MESSAGE_TYPES, message_class, sample  # noqa: E402


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("bridge_msgs_sample_publisher")
    qos = QoSProfile(
        depth=10, reliability=QoSReliabilityPolicy.RELIABLE, durability=QoSDurabilityPolicy.VOLATILE
    )
    pubs = [
        (node.create_publisher(message_class(n), f"/roundtrip/{n}", qos), sample(n))
        for n in MESSAGE_TYPES
    ]

    def tick() -> None:
        for pub, msg in pubs:
            pub.publish(msg)

    node.create_timer(0.05, tick)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
