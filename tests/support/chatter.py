"""A talker and a listener for discovery checks across hosts (tests/test_across_hosts.py).

    python tests/support/chatter.py talk SECONDS     # /chatter at 20 Hz for SECONDS
    python tests/support/chatter.py listen SECONDS   # prints "heard N" after SECONDS

One ROS participant each, with whatever transports and discovery the environment gives.
"""

from __future__ import annotations

import sys
import time

import rclpy
from std_msgs.msg import String

#: The talker's rate, Hz.
RATE_HZ = 20.0


def main(role: str, seconds: float) -> int:
    rclpy.init()
    node = rclpy.create_node(f"chatter_{role}")
    heard: list[String] = []
    if role == "talk":
        pub = node.create_publisher(String, "/chatter", 10)
        node.create_timer(1.0 / RATE_HZ, lambda: pub.publish(String(data="bridge")))
    else:
        node.create_subscription(String, "/chatter", heard.append, 10)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    if role == "listen":
        print(f"heard {len(heard)}", flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], float(sys.argv[2])))
