"""A sensor host whose clock is off: `python clock_relay.py CABLE=OFFSET_S ... [--ros-args ...]`.

Republishes each named cable's anchorage samples (bridge_msgs/AnchorageState, from the plant's
/bridge/anchorage/<cable>) on /skewed/anchorage/<cable> with the header stamp moved by
OFFSET_S seconds (positive: later), the rest of the message as it came (a sample whose stamp
would be negative is not relayed). That is what the
tendons get from a sensor driver on a host whose clock is OFFSET_S ahead of (or, negative,
behind) the deck's, where every other node keeps the deck's sample clock (the plant's /clock).
Nothing in the product knows it is there: a tendon reads it through its input_topic parameter,
and its commands carry the stamps it got, as they would from such a sensor. Reliable, keep-last
1000, as the plant publishes. Ends on SIGINT or SIGTERM.
"""

from __future__ import annotations

import sys
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from bridge_graph.contract import NS_PER_S, anchorage_topic, split_stamp, time_ns
from bridge_msgs.msg import AnchorageState

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from support.stop_signal import stop_on_signals  # noqa: E402

#: Where the relay republishes a cable's samples.
SKEWED_PREFIX = "/skewed/anchorage/"
QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE
)


def skewed_topic(cable: str) -> str:
    """The relay's topic of one cable's samples."""
    return SKEWED_PREFIX + cable


def main(argv: list[str]) -> int:
    """Relay until stopped; argv[1:] (before --ros-args): CABLE=OFFSET_S pairs."""
    own = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    offsets = {c: float(s) for c, s in (a.split("=", 1) for a in own)}
    rclpy.init(args=argv)
    node = rclpy.create_node("clock_relay")
    pubs = {c: node.create_publisher(AnchorageState, skewed_topic(c), QOS) for c in offsets}

    def relay(cable: str, msg: AnchorageState) -> None:
        stamp = time_ns(msg.header.stamp) + round(offsets[cable] * NS_PER_S)
        if stamp < 0:
            return  # before that clock's zero: the samples of the run's first seconds
        sec, nanosec = split_stamp(stamp)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        pubs[cable].publish(msg)

    for cable in offsets:
        node.create_subscription(
            AnchorageState, anchorage_topic(cable), lambda m, c=cable: relay(c, m), QOS
        )
    stop = stop_on_signals()
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        while not stop():
            ex.spin_once(timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
