"""Bag recorder node: `ros2 run bridge_monitor record [-o DIR] [topics...] [--all] ...`.

Records topics to a rosbag2 bag (metadata.yaml + MCAP, see bag_writer) the way `ros2 bag record`
does: subscriptions are raw (the CDR bytes go straight to the bag), topics are discovered by a
periodic graph query, and each subscription's QoS matches its publishers (reliable when every
publisher is reliable, best effort otherwise; transient local when every publisher is), with a
deep keep-last history so that nothing is lost in lockstep. Default topics: everything under
/bridge, plus /diagnostics and /clock. SIGINT and SIGTERM close the bag properly.

What the recorder missed is counted per topic from the gaps in the publishers' sequence
numbers (rmw message info; bridge_graph.loss), on every topic with one publisher (the numbers of
several publishers interleave: such topics, /diagnostics among them, are listed as not
counted). The counts go to /diagnostics (status "bag_recorder", WARN when anything was missed),
to the bag's metadata.yaml (custom_data ``recorder_lost_messages``, a JSON object topic ->
count, and ``recorder_uncounted_topics``) and to the last line the command prints. A write
error (disk full) closes the bag with its complete chunks (bag_writer) and ends the recorder
with one line and exit code 1.

With --progress the recorder also publishes how far it has written (std_msgs/Header on
/bridge/recorder/progress, its stamp that of the latest deck sample in the bag, at most every
PROGRESS_PERIOD_S): a lockstep plant then waits for it, so that the bag stays complete however
fast the graph runs (bridge_plant.recorder_pacing). That topic is not recorded, nor is
/bridge/recorder/matched (std_msgs/String, latched), on which the recorder always says which
cables' command topics its subscriptions are matched with a publisher, for a lockstep plant
that waits for it at startup.

The command's loop does not wake for each message: every DRAIN_POLL_S it takes what the
subscriptions hold, and gives its executor a turn only when a timer may be due (RecorderDrain).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import json
import math
import re
import signal
import sys
import time
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Header, String

from bridge_graph import contract, realtime
from bridge_graph.graph_clock import GraphClock, header_stamp_ns
from bridge_graph.loss import SequenceGaps
from bridge_graph.qos import READINESS_REPORT_QOS, RECORDER_PROGRESS_QOS
from bridge_monitor import bag_cli, bag_types, bag_writer

#: Topics recorded when none are named: prefixes (a topic matches itself or anything under it),
#: as they resolve for the recorder (beneath its namespace, remaps applied).
DEFAULT_TOPICS = (contract.NAMESPACE, contract.DIAGNOSTICS_TOPIC, contract.CLOCK_TOPIC)
#: Keep-last depth of every subscription: deep enough that no lockstep burst overflows it.
DEFAULT_DEPTH = 10000
#: Period of the recorder's /diagnostics status, s (wall clock).
DIAGNOSTICS_PERIOD_S = 1.0
#: At the end of a recording (SIGINT, SIGTERM, or the end of the graph it runs in), what is
#: still queued in the subscriptions goes into the bag: until DRAIN_IDLE_S pass with nothing
#: new, at most DRAIN_MAX_S (wall s).
DRAIN_IDLE_S, DRAIN_MAX_S = 0.5, 10.0
#: With progress reports: at most one every this long while writing (wall s); the latest one
#: held back goes out at the next message or within this long.
PROGRESS_PERIOD_S = 0.005
#: The recorder command's loop sleeps this long between two drains of its subscriptions (wall
#: s): a message waits at most that long to be written; progress goes out as often as before.
DRAIN_POLL_S = PROGRESS_PERIOD_S


def message_class(msgtype: str) -> type:
    """The rclpy message class of 'pkg/msg/Name' (rosidl-generated Python module)."""
    pkg, sub, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{sub}"), name)


class TopicFilter:
    """Which topics to record, as `ros2 bag record` chooses them.

    Named topics (exact), or --all, or --regex; else the default prefixes (a topic matches a
    prefix when it equals it or lies under it). --exclude-regex removes matches from any choice.
    Hidden topics (a path element starting with '_') are left out unless named.
    """

    def __init__(
        self,
        topics: Sequence[str] = (),
        record_all: bool = False,
        regex: str | None = None,
        exclude: str | None = None,
    ) -> None:
        self.topics = set(topics)
        self.record_all = record_all
        self.regex = re.compile(regex) if regex else None
        self.exclude = re.compile(exclude) if exclude else None
        #: the default prefixes as resolved by the recorder's node (see `resolve`)
        self.prefixes: tuple[str, ...] = DEFAULT_TOPICS

    def resolve(self, resolve_topic_name: Callable[[str], str]) -> None:
        """Resolve the default prefixes as a node does (its namespace and remaps): under
        namespace /b1 the graph's topics are /b1/bridge/..., /b1/diagnostics and /b1/clock."""
        self.prefixes = tuple(resolve_topic_name(contract.node_topic(p)) for p in DEFAULT_TOPICS)

    def __call__(self, topic: str) -> bool:
        if topic in self.topics:
            return not (self.exclude and self.exclude.search(topic))
        if any(part.startswith("_") for part in topic.split("/")):
            return False
        if self.record_all:
            chosen = True
        elif self.regex is not None:
            chosen = bool(self.regex.search(topic))
        elif self.topics:
            chosen = False
        else:
            chosen = any(topic == p or topic.startswith(p + "/") for p in self.prefixes)
        return chosen and not (self.exclude and self.exclude.search(topic))


def to_bag_qos(profile: QoSProfile) -> Any:
    """The rosbags Qos record of an rclpy QoS profile (stored as offered_qos_profiles)."""
    return bag_writer.make_qos(
        reliable=profile.reliability == ReliabilityPolicy.RELIABLE,
        transient_local=profile.durability == DurabilityPolicy.TRANSIENT_LOCAL,
        depth=max(1, profile.depth),
    )


class Recorder(Node):
    """Subscribes (raw) to the chosen topics as they appear and writes them to a bag."""

    def __init__(
        self,
        writer: bag_writer.BagWriter,
        wanted: TopicFilter,
        depth: int = DEFAULT_DEPTH,
        polling_interval_s: float = 0.1,
        use_sim_time: bool = False,
        verbose: bool = True,
        graph_topics: bool = False,
        context: rclpy.Context | None = None,
        cli_args: list[str] | None = None,
        progress: bool = False,
    ) -> None:
        super().__init__(contract.RECORDER_NODE, context=context, cli_args=cli_args)
        if use_sim_time:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        self.writer = writer
        wanted.resolve(self.resolve_topic_name)
        self.wanted = wanted
        self.depth = depth
        self.use_sim_time = use_sim_time
        self.verbose = verbose
        self.subs: dict[str, Any] = {}
        self.pub_counts: dict[str, int] = {}
        self.skipped: set[str] = set()
        self.gaps: dict[str, SequenceGaps] = {}  # per topic with one publisher
        self.uncounted: set[str] = set()  # topics seen with several publishers
        self.failure: str | None = None  # the write error that closed the bag
        #: graph time from the deck samples' stamps (bridge_graph.graph_clock)
        self.graph_clock = GraphClock()
        self.deck_topic = self.resolve_topic_name(contract.node_topic(contract.DECK_TOPIC))
        self._diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS_TOPIC, 10)
        #: the deck stamp written (ns) and the one last reported, with progress reports
        self.written_ns: int | None = None
        self._reported_ns: int | None = None
        self._reported_at = 0.0
        # which tendons' command writers the subscriptions are matched with, for the plant
        self._command_topics = {
            c: self.resolve_topic_name(contract.node_topic(contract.command_topic(c)))
            for c in contract.CABLES
        }
        self._matched: list[str] | None = None
        self._matched_pub = self.create_publisher(
            String, contract.node_topic(contract.RECORDER_MATCHED_TOPIC), READINESS_REPORT_QOS
        )
        self.skipped.add(self._matched_pub.topic_name)  # it steers; it is not recorded
        self._progress_pub = None
        if progress:
            self._progress_pub = self.create_publisher(
                Header,
                contract.node_topic(contract.RECORDER_PROGRESS_TOPIC),
                RECORDER_PROGRESS_QOS,
            )
            self.skipped.add(self._progress_pub.topic_name)  # it steers; it is not recorded
        if graph_topics:
            self.subscribe_graph_topics()
        self.discover()
        # Wall-clock timers: under use_sim_time a stalled /clock must not stop discovery.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(polling_interval_s, self.discover, clock=steady)
        self.create_timer(writer.chunk_interval_s / 2, self.flush, clock=steady)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=steady)
        #: the held-back progress report's timer, for a recorder spun by an executor alone
        self.progress_timer = None
        if progress:
            self.progress_timer = self.create_timer(
                PROGRESS_PERIOD_S, self.report_progress, clock=steady
            )

    def subscribe_graph_topics(self) -> None:
        """Subscribe at once, reliably, to the graph's topics (bridge_graph.contract) with their
        known types, so that nothing a run publishes at its start is missed."""
        for graph_topic in contract.graph_topics():
            topic = self.resolve_topic_name(contract.node_topic(graph_topic))
            if not self.wanted(topic):
                continue
            latched = contract.pattern_of(graph_topic) in contract.LATCHED_PATTERNS
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=self.depth,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL
                if latched
                else DurabilityPolicy.VOLATILE,
            )
            offered = [bag_writer.make_qos(transient_local=latched)]
            self.subscribe(topic, bag_types.graph_topic_type(graph_topic), qos, offered)

    def subscribe(self, topic: str, msgtype: str, qos: QoSProfile, offered: list[Any]) -> None:
        """Add the topic to the bag and subscribe to it raw (skipped with a warning if its
        type is not installed or has no definition)."""
        try:
            cls = message_class(msgtype)
            self.writer.add_topic(topic, msgtype, offered)
        except (ImportError, AttributeError, ValueError, bag_types.BagError) as exc:
            self.get_logger().warning(f"not recording {topic} ({msgtype}): {exc}")
            self.skipped.add(topic)
            return
        on_data = functools.partial(self.on_message, topic)  # called with (data, info)
        self.subs[topic] = self.create_subscription(cls, topic, on_data, qos, raw=True)
        if self.verbose:
            kind = "reliable" if qos.reliability == ReliabilityPolicy.RELIABLE else "best effort"
            print(f"Subscribed to topic '{topic}' ({msgtype}, {kind})", flush=True)

    def subscription_qos(self, topic: str) -> QoSProfile | None:
        """QoS that matches every current publisher of topic (None: no publisher yet)."""
        infos = self.get_publishers_info_by_topic(topic)
        if not infos:
            return None
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def discover(self) -> None:
        """Subscribe to every wanted topic that has appeared since the last query."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs:
                self.check_new_publishers(topic)
                continue
            if topic in self.skipped:
                continue
            if not self.wanted(topic):
                continue
            msgtype = types[0]
            qos = self.subscription_qos(topic)
            if qos is None:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            offered = [to_bag_qos(i.qos_profile) for i in self.get_publishers_info_by_topic(topic)]
            self.subscribe(topic, msgtype, qos, offered)
        self.report_matched()

    def report_matched(self) -> None:
        """Publish the cables whose command topic the recorder's subscription is matched with
        a publisher (contract.RECORDER_MATCHED_TOPIC), when that set has changed."""
        matched = [
            c
            for c, topic in self._command_topics.items()
            if (sub := self.subs.get(topic)) is not None and sub.get_publisher_count() > 0
        ]
        if matched == self._matched:
            return
        self._matched = matched
        with contextlib.suppress(Exception):  # the graph may be shutting down
            self._matched_pub.publish(String(data=",".join(matched)))

    def check_new_publishers(self, topic: str) -> None:
        """Warn when a best-effort publisher joins a topic recorded reliably (its data is lost,
        as with ros2 bag record: the QoS is chosen when the topic is first subscribed)."""
        count = self.count_publishers(topic)
        if count == self.pub_counts.get(topic, count):
            self.pub_counts[topic] = count
            return
        self.pub_counts[topic] = count
        if topic in self.gaps:
            self.gaps[topic].restart()  # a publisher came or went: its numbers start anew
        sub_reliable = self.subs[topic].qos_profile.reliability == ReliabilityPolicy.RELIABLE
        if sub_reliable and any(
            i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
            for i in self.get_publishers_info_by_topic(topic)
        ):
            self.get_logger().warning(
                f"a best-effort publisher joined {topic}, which is recorded reliably: its "
                "messages are not recorded (restart the recorder to record it best effort)"
            )

    def on_message(self, topic: str, data: bytes, info: Any) -> None:
        if self.failure is not None:
            return
        if self.use_sim_time:
            stamp = self.get_clock().now().nanoseconds
        else:
            stamp = info.get("received_timestamp") or time.time_ns()
        sample_ns = None
        if topic == self.deck_topic:
            sample_ns = header_stamp_ns(data)
            if sample_ns is not None:
                self.graph_clock.observe(
                    contract.stamp_to_s(sample_ns),
                    contract.stamp_to_s(self.get_clock().now().nanoseconds),
                )
        seq = info.get("publication_sequence_number")
        publishers = self.pub_counts.get(topic, 0)
        if seq is not None and publishers == 1:
            gaps = self.gaps.get(topic)
            if gaps is None:
                gaps = self.gaps[topic] = SequenceGaps()
            gaps.observe(seq)
        elif publishers > 1:
            self.uncounted.add(topic)
        try:
            self.writer.write(topic, stamp, data)
        except bag_writer.BagWriteError as exc:
            self.failed(str(exc))
            return
        if sample_ns is not None and self._progress_pub is not None:
            self.written_ns = (
                sample_ns if self.written_ns is None else max(self.written_ns, sample_ns)
            )
            self.report_progress_if_due()

    def take_queued(self) -> int:
        """Write every message already queued in the subscriptions, taken straight from them
        (oldest first on each topic); how many. For a loop that drains its recorder itself
        (RecorderDrain: the recorder command's and a node group's): an executor rebuilds its
        wait set for every message it takes."""
        n = 0
        for topic, sub in list(self.subs.items()):
            while self.failure is None:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                self.on_message(topic, taken[0], taken[1])
                n += 1
        return n

    def report_progress_if_due(self) -> None:
        """Report progress if PROGRESS_PERIOD_S have passed since the last report."""
        if time.monotonic() - self._reported_at >= PROGRESS_PERIOD_S:
            self.report_progress()

    def report_progress(self) -> None:
        """Publish the deck stamp written so far, if it is newer than the last report."""
        if self._progress_pub is None or self.written_ns is None:
            return
        if self.written_ns == self._reported_ns:
            return
        msg = Header()
        msg.stamp.sec, msg.stamp.nanosec = contract.split_stamp(self.written_ns)
        with contextlib.suppress(Exception):  # the graph may be shutting down
            self._progress_pub.publish(msg)
        self._reported_ns = self.written_ns
        self._reported_at = time.monotonic()

    def flush(self) -> None:
        if self.failure is None:
            try:
                self.writer.flush()
            except bag_writer.BagWriteError as exc:
                self.failed(str(exc))

    def failed(self, why: str) -> None:
        """The bag was closed by a write error: say so once; the process stops recording."""
        self.failure = why
        self.get_logger().error(why)
        self.publish_diagnostics()

    # -- what was missed ----------------------------------------------------------------------
    def lost_messages(self) -> dict[str, int]:
        """Messages missed per counted topic (only topics that missed some)."""
        return {t: g.lost for t, g in sorted(self.gaps.items()) if g.lost}

    def loss_line(self) -> str:
        """One line on what was missed."""
        lost = self.lost_messages()
        counted = len(self.gaps)
        if not lost:
            text = f"no message missed on the {counted} counted topics"
        else:
            text = "missed " + ", ".join(
                f"{n} of {n + self.gaps[t].received} on {t}" for t, n in lost.items()
            )
        if self.uncounted:
            text += f" ({len(self.uncounted)} topics with several publishers not counted)"
        return text

    def publish_diagnostics(self) -> None:
        st = DiagnosticStatus(
            name=f"{contract.RECORDER_NODE}: recording", hardware_id=contract.RECORDER_NODE
        )
        lost = self.lost_messages()
        if self.failure is not None:
            st.level, st.message = DiagnosticStatus.ERROR, self.failure
        else:
            st.level = DiagnosticStatus.WARN if lost else DiagnosticStatus.OK
            st.message = self.loss_line()
        values = {"bag": str(self.writer.path), "messages": str(self.writer.message_count)}
        values.update({f"lost {t}": str(n) for t, n in lost.items()})
        if self.uncounted:
            values["not counted"] = ", ".join(sorted(self.uncounted))
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        now_s = contract.stamp_to_s(self.get_clock().now().nanoseconds)
        arr.header.stamp.sec, arr.header.stamp.nanosec = contract.split_stamp(
            contract.s_to_stamp_ns(self.graph_clock.now(now_s))
        )
        with contextlib.suppress(Exception):  # the graph may be shutting down
            self._diag_pub.publish(arr)

    def close(self) -> None:
        """Close the bag, with what was missed in its metadata (custom_data)."""
        self.writer.custom_data.update(
            recorder_lost_messages=json.dumps(self.lost_messages()),
            recorder_uncounted_topics=json.dumps(sorted(self.uncounted)),
        )
        self.writer.close()


class RecorderDrain:
    """Drives a recorder without an executor turn for each message it writes.

    An executor rebuilds its wait set (every subscription, timer and QoS event of the node:
    about a millisecond here) on each turn, and a turn takes one message a subscription; in
    realtime the messages of a sample arrive over a few milliseconds, so the recorder command
    spent two thirds of its time, and half a core at 200 Hz, in that rebuild (py-spy,
    BENCHMARKS.md "The recorder's executor turns"). Each call writes what has reached the
    subscriptions (taken straight from them: Recorder.take_queued), reports progress when due,
    and gives the executor a turn only when one of the recorder's other timers (discovery,
    chunk flushes, diagnostics) may be due. What is still on its way is taken at the next
    call, and at the end by drain_queued. Used by the recorder command's loop and by a node
    group's (bridge_bringup.node_group)."""

    def __init__(self, executor: SingleThreadedExecutor, recorder: Recorder) -> None:
        self.executor = executor
        self.recorder = recorder
        timers = [t for t in recorder.timers if t is not recorder.progress_timer]
        #: The longest time between two turns of the recorder's executor, s.
        self.timer_period_s = min(t.timer_period_ns for t in timers) * 1e-9
        self._timers_at = -math.inf

    def __call__(self) -> int:
        """Write what is queued, run the timers if due; how many messages were written."""
        n = 0
        while k := self.recorder.take_queued():
            n += k
        self.recorder.report_progress_if_due()  # nothing without --progress
        now = time.monotonic()
        if now - self._timers_at >= self.timer_period_s:
            self._timers_at = now
            self.executor.spin_once(timeout_sec=0.0)
        return n


def drain_queued(
    executor: SingleThreadedExecutor,
    recorder: Recorder,
    idle_s: float = DRAIN_IDLE_S,
    max_s: float = DRAIN_MAX_S,
) -> int:
    """Spin the recorder's executor until idle_s (wall s) pass with nothing written, at most
    max_s: what had reached its subscriptions when it was told to stop goes into the bag (a
    recorder that fell behind, or a backlog repaired after a partition, would otherwise lose
    the end of the run). The number of messages written meanwhile."""
    writer = recorder.writer
    start = seen = writer.message_count
    hard_end = time.monotonic() + max_s
    quiet_since = time.monotonic()
    while (
        recorder.context.ok()
        and recorder.failure is None
        and time.monotonic() - quiet_since < idle_s
        and time.monotonic() < hard_end
    ):
        executor.spin_once(timeout_sec=0.05)
        if writer.message_count != seen:
            quiet_since, seen = time.monotonic(), writer.message_count
    return seen - start


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = bag_cli.ArgumentParser(
        prog="ros2 bag record",
        description="Record topics to a rosbag2 bag (MCAP). Default topics: everything under "
        f"{', '.join(DEFAULT_TOPICS)}.",
    )
    p.add_argument("topics", nargs="*", help="topics to record (exact names)")
    p.add_argument(
        "-a", "--all", action="store_true", help="record every topic (hidden ones excepted)"
    )
    p.add_argument("-e", "--regex", help="record topics matching this regular expression")
    p.add_argument("-x", "--exclude-regex", help="leave out topics matching this expression")
    p.add_argument(
        "-o",
        "--output",
        help="bag folder to create (default rosbag2_YYYY_MM_DD-HH_MM_SS); never overwritten",
    )
    p.add_argument("-s", "--storage", default="mcap", help="storage id (only mcap)")
    p.add_argument(
        "-b",
        "--max-bag-size",
        type=int,
        default=0,
        metavar="BYTES",
        help="split into a new file at this size, bytes (0 = no split)",
    )
    p.add_argument(
        "-d",
        "--max-bag-duration",
        type=float,
        default=0.0,
        metavar="S",
        help="split into a new file after this much bag time, s (0 = no split)",
    )
    p.add_argument(
        "--qos-depth",
        type=int,
        default=DEFAULT_DEPTH,
        help=f"keep-last depth of each subscription (default {DEFAULT_DEPTH})",
    )
    p.add_argument(
        "-p",
        "--polling-interval",
        type=float,
        default=100.0,
        metavar="MS",
        help="topic discovery period, ms (default 100)",
    )
    p.add_argument(
        "--graph-topics",
        action="store_true",
        help="subscribe at once (reliable) to the bridge graph's topics with their "
        "known types, not waiting for publishers: a run's start is not missed",
    )
    p.add_argument(
        "--progress",
        action="store_true",
        help="publish the deck sample stamp written so far on "
        f"{contract.RECORDER_PROGRESS_TOPIC}, so that a lockstep plant waits for the bag "
        "(back-pressure)",
    )
    p.add_argument(
        "--use-sim-time",
        action="store_true",
        help="stamp messages with /clock time instead of the receive wall time",
    )
    p.add_argument(
        "--chunk-size",
        type=int,
        default=bag_writer.CHUNK_SIZE_BYTES,
        metavar="BYTES",
        help="MCAP chunk size, bytes: the most a hard kill loses at high rates",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    args = p.parse_args(argv)
    if args.storage != "mcap":
        p.error(f"storage '{args.storage}' is not supported (only mcap)")
    if args.all and (args.topics or args.regex):
        p.error("give topics or a --regex, or --all, not both")
    for expr in (args.regex, args.exclude_regex):
        try:
            re.compile(expr or "")
        except re.error as exc:
            p.error(f"bad regular expression '{expr}': {exc}")
    if args.max_bag_size < 0 or args.max_bag_duration < 0 or args.qos_depth < 1:
        p.error("--max-bag-size and --max-bag-duration must be >= 0, --qos-depth >= 1")
    return args


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ros_args = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    args = parse_args(argv[: len(argv) - len(ros_args)])
    out = Path(args.output or datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    try:
        writer = bag_writer.BagWriter(
            out,
            max_bag_size_bytes=args.max_bag_size,
            max_bag_duration_s=args.max_bag_duration,
            chunk_size_bytes=args.chunk_size,
        )
        writer.open()
    except (bag_types.BagError, OSError) as exc:
        print(f"ros2 bag record: error: {exc}", file=sys.stderr)
        return 2

    stop = {"signal": 0}

    def on_signal(signum: int, _frame: object) -> None:
        stop["signal"] = signum

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    context = rclpy.Context()
    rclpy.init(
        args=["ros2_bag_record", *ros_args],
        context=context,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    node = None
    try:
        wanted = TopicFilter(args.topics, args.all, args.regex, args.exclude_regex)
        node = Recorder(
            writer,
            wanted,
            depth=args.qos_depth,
            polling_interval_s=args.polling_interval / 1000.0,
            use_sim_time=args.use_sim_time,
            verbose=not args.quiet,
            graph_topics=args.graph_topics,
            context=context,
            progress=args.progress,
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        if not args.quiet:
            print(f"Recording to '{out}'...", flush=True)
        tty = sys.stderr.isatty() and not args.quiet
        last = time.monotonic()
        drain = RecorderDrain(executor, node)
        realtime.freeze_heap()
        while not stop["signal"] and context.ok() and node.failure is None:
            drain()
            time.sleep(DRAIN_POLL_S)
            if tty and time.monotonic() - last > 1.0:
                last = time.monotonic()
                print(
                    f"\r{writer.message_count} messages on {len(node.subs)} topics",
                    end="",
                    file=sys.stderr,
                    flush=True,
                )
        drain_queued(executor, node)
        executor.shutdown()
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        else:
            writer.close()
        rclpy.try_shutdown(context=context)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if node is not None and node.failure is not None:
        print(f"ros2 bag record: error: {node.failure}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(
            f"\nWrote {writer.message_count} messages on {len(writer.topics)} topics to '{out}'"
            + (f"; {node.loss_line()}" if node is not None else ""),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
