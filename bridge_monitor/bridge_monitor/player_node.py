"""Bag player: `ros2 run bridge_monitor play BAG [--rate R] [--topics ...] [--remap a:=b] ...`.

Publishes a bag's messages (the recorded CDR bytes, unchanged) with their original timing scaled
by --rate, or as fast as possible (--rate 0) while publishing /clock with each message's bag
time, so nodes with use_sim_time follow the bag. Topic selection, remapping, start offset and
looping as in `ros2 bag play`. A missing, truncated or corrupt bag is one line on stderr, exit 2.

/clock: with --clock [HZ] (or always with --rate 0) the player publishes rosgraph_msgs/Clock
itself; a /clock topic recorded in the bag is then not replayed (one clock source only).
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import QosDurability, QosReliability

from bridge_graph import contract
from bridge_monitor import bag_cli, bag_reader, bag_recovery, bag_types
from bridge_monitor.recorder_node import message_class


def parse_remaps(items: list[str]) -> dict[str, str]:
    """'old:=new' pairs as a dict; raises ValueError on a malformed item."""
    remaps = {}
    for item in items:
        old, sep, new = item.partition(":=")
        if not sep or not old or not new:
            raise ValueError(f"bad remap '{item}' (expected old_topic:=new_topic)")
        remaps[old] = new
    return remaps


def publisher_qos(qos_list: list[Any], depth: int, fast: bool) -> QoSProfile:
    """QoS for replaying a topic: reliability and durability as recorded (default reliable).

    As fast as possible, reliable topics keep all samples, so that the publisher waits for slow
    readers instead of overwriting what they have not acknowledged.
    """
    reliable = not qos_list or all(q.reliability != QosReliability.BEST_EFFORT for q in qos_list)
    latched = bool(qos_list) and all(
        q.durability == QosDurability.TRANSIENT_LOCAL for q in qos_list
    )
    keep_all = fast and reliable
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = bag_cli.ArgumentParser(
        prog="ros2 bag play", description="Play back a rosbag2 bag (MCAP) made by record."
    )
    p.add_argument("bag", help="bag folder (with metadata.yaml)")
    p.add_argument(
        "-r",
        "--rate",
        type=float,
        default=1.0,
        help="rate factor on the recorded timing; 0 = as fast as possible (with /clock)",
    )
    p.add_argument(
        "--topics",
        nargs="+",
        default=None,
        metavar="TOPIC",
        help="play only these topics (bag names, before remapping)",
    )
    p.add_argument(
        "-m",
        "--remap",
        nargs="+",
        default=[],
        metavar="OLD:=NEW",
        help="publish topic OLD under the name NEW",
    )
    p.add_argument(
        "--start-offset",
        type=float,
        default=0.0,
        metavar="S",
        help="start this many seconds after the bag's first message",
    )
    p.add_argument("-l", "--loop", action="store_true", help="play again and again")
    p.add_argument(
        "--clock",
        type=float,
        nargs="?",
        const=40.0,
        default=None,
        metavar="HZ",
        help="publish /clock at HZ (default 40) in bag time; with --rate 0 it is "
        "published before every message",
    )
    p.add_argument(
        "-d",
        "--delay",
        type=float,
        default=0.0,
        metavar="S",
        help="sleep this long before playing, s",
    )
    p.add_argument(
        "--wait-for-subscribers",
        action="store_true",
        help="wait until every played topic has a subscriber (up to --wait-timeout)",
    )
    p.add_argument(
        "--wait-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="longest wait for subscribers and for acknowledgements at the end, s",
    )
    p.add_argument(
        "--qos-depth",
        type=int,
        default=1000,
        help="keep-last depth of the publishers (default 1000)",
    )
    p.add_argument(
        "--no-check",
        action="store_true",
        help="skip reading the whole bag (chunk CRCs) before playing",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    args = p.parse_args(argv)
    if args.rate < 0:
        p.error("--rate must be >= 0 (0 = as fast as possible)")
    if args.start_offset < 0:
        p.error("--start-offset must be >= 0")
    if args.clock is not None and args.clock <= 0:
        p.error("--clock HZ must be > 0")
    try:
        args.remaps = parse_remaps(args.remap)
    except ValueError as exc:
        p.error(str(exc))
    return args


class Player:
    """Publishes a bag's messages; run_once() plays it once."""

    def __init__(self, node: Any, summary: bag_reader.BagSummary, args: argparse.Namespace) -> None:
        self.node = node
        self.args = args
        self.summary = summary
        self.fast = args.rate == 0
        self.clock_on = self.fast or args.clock is not None
        topics = {t.name: t for t in summary.topics}
        # the bag's clock (/NAME/clock for a graph recorded under namespace /NAME)
        clock_topic = contract.CLOCK_TOPIC
        for name in topics:
            split = contract.split_namespace(name)
            if split is not None and split[1] == contract.CLOCK_TOPIC:
                clock_topic = name
        if args.topics is not None:
            unknown = sorted(set(args.topics) - set(topics))
            if unknown:
                raise bag_types.BagError(f"bag {summary.path} has no topic(s) {', '.join(unknown)}")
            topics = {n: t for n, t in topics.items() if n in args.topics}
        if self.clock_on:
            topics.pop(clock_topic, None)
        self.topics = topics
        self.pubs: dict[str, Any] = {}
        for name, t in topics.items():
            try:
                cls = message_class(t.msgtype)
            except (ImportError, AttributeError, ValueError):
                raise bag_types.BagError(
                    f"message type {t.msgtype} of {name} is not installed "
                    "(its Python typesupport is missing)"
                ) from None
            qos = publisher_qos(t.qos, args.qos_depth, self.fast)
            self.pubs[name] = node.create_publisher(cls, args.remaps.get(name, name), qos)
        self.clock_pub = None
        if self.clock_on:
            from rosgraph_msgs.msg import Clock

            self.clock_pub = node.create_publisher(
                Clock,
                args.remaps.get(clock_topic, clock_topic),
                QoSProfile(
                    depth=args.qos_depth,
                    reliability=ReliabilityPolicy.RELIABLE,
                    history=HistoryPolicy.KEEP_ALL if self.fast else HistoryPolicy.KEEP_LAST,
                ),
            )
        self.stopped = False
        self.last_clock_ns = -1
        self.tty = sys.stderr.isatty() and not args.quiet
        self.last_progress = time.monotonic()

    def publish_clock(self, t_ns: int) -> None:
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        sec, nanosec = contract.split_stamp(t_ns)
        self.publish(self.clock_pub, Clock(clock=Time(sec=sec, nanosec=nanosec)))
        self.last_clock_ns = t_ns

    def publish(self, pub: Any, data: Any) -> None:
        """Publish; a keep-all publisher whose history is full (slow reader) is retried.

        That is the back pressure of --rate 0: as fast as the readers take it, losing nothing.
        """
        end = None
        while True:
            try:
                pub.publish(data)
                return
            except _rclpy.RCLError:
                if self.stopped:
                    return
                if pub.qos_profile.history != HistoryPolicy.KEEP_ALL:
                    raise
                now = time.monotonic()
                end = end or now + self.args.wait_timeout
                if now > end:
                    raise bag_types.BagError(
                        f"a subscriber of {pub.topic_name} took nothing for "
                        f"{self.args.wait_timeout} s (--wait-timeout)"
                    ) from None
                time.sleep(0.002)

    def wait_for_subscribers(self) -> bool:
        end = time.monotonic() + self.args.wait_timeout
        while time.monotonic() < end and not self.stopped:
            if all(p.get_subscription_count() > 0 for p in self.pubs.values()):
                return True
            time.sleep(0.02)
        return False

    def run_once(self) -> int:
        """Play the bag once; returns the number of messages published."""
        start_ns = self.summary.start_ns + contract.s_to_stamp_ns(self.args.start_offset)
        period = 1.0 / self.args.clock if self.args.clock else None
        wall0 = time.monotonic()
        next_clock = wall0
        count = 0
        if self.clock_on:
            self.publish_clock(start_ns)
        for m in bag_reader.iter_messages(
            self.summary.path, list(self.pubs), self.args.start_offset
        ):
            if self.stopped:
                break
            if not self.fast:
                target = wall0 + contract.stamp_to_s(m.timestamp_ns - start_ns) / self.args.rate
                while not self.stopped:
                    now = time.monotonic()
                    if period is not None and now >= next_clock:
                        self.publish_clock(
                            start_ns + contract.s_to_stamp_ns((now - wall0) * self.args.rate)
                        )
                        next_clock += period
                    if now >= target:
                        break
                    wake = min(target, next_clock) if period is not None else target
                    time.sleep(max(0.0, min(wake - now, 0.05)))
                if self.stopped:
                    break
            elif m.timestamp_ns > self.last_clock_ns:
                self.publish_clock(m.timestamp_ns)
            self.publish(self.pubs[m.topic], m.data)
            count += 1
            if self.tty and time.monotonic() - self.last_progress >= 1.0:
                self.last_progress = time.monotonic()
                done = contract.stamp_to_s(m.timestamp_ns - self.summary.start_ns)
                print(
                    f"\r{done:.1f} / {self.summary.duration_s:.1f} s of bag time, {count} messages",
                    end="",
                    file=sys.stderr,
                    flush=True,
                )
        if self.tty:
            print(file=sys.stderr)
        return count

    def wait_acked(self) -> None:
        timeout = Duration(seconds=self.args.wait_timeout)
        for pub in [*self.pubs.values(), self.clock_pub]:
            if pub is not None and pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                pub.wait_for_all_acked(timeout)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ros_args = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    args = parse_args(argv[: len(argv) - len(ros_args)])
    try:
        summary = bag_reader.summarize(args.bag)
        if not args.no_check:
            bag_recovery.check_bag(args.bag)
        if summary.message_count == 0:
            raise bag_types.BagError(f"bag {args.bag} holds no messages")
    except bag_types.BagError as exc:
        print(f"ros2 bag play: error: {exc}", file=sys.stderr)
        return 2
    context = rclpy.Context()
    rclpy.init(
        args=["ros2_bag_play", *ros_args],
        context=context,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    node = rclpy.create_node("rosbag2_player", context=context)
    player = None
    stop = {"requested": False}

    def on_signal(_signum: int, _frame: object) -> None:
        stop["requested"] = True
        if player is not None:
            player.stopped = True

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    code = 0
    try:
        player = Player(node, summary, args)
        player.stopped = stop["requested"]
        delay_end = time.monotonic() + args.delay
        while time.monotonic() < delay_end and not player.stopped:
            time.sleep(max(0.0, min(0.05, delay_end - time.monotonic())))
        if args.wait_for_subscribers and not player.wait_for_subscribers():
            print(
                "ros2 bag play: warning: not every topic has a subscriber; playing anyway",
                file=sys.stderr,
            )
        total = 0
        while True:
            total += player.run_once()
            if not args.loop or player.stopped:
                break
        player.wait_acked()
        if not args.quiet:
            print(f"Published {total} messages from '{args.bag}'", flush=True)
    except bag_types.BagError as exc:
        print(f"ros2 bag play: error: {exc}", file=sys.stderr)
        code = 2
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code


if __name__ == "__main__":
    sys.exit(main())
