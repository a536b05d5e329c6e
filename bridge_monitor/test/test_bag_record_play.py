"""`ros2 bag record` and `ros2 bag play` (bridge_monitor's recorder and player) across processes.

The recorder and player run as separate OS processes through ros_ws's `ros2` command; the test
process publishes (or subscribes) with its own rclpy Context. Processes are stopped with SIGINT
(then killed); after a SIGKILL, the Fast DDS shared-memory files it left in /dev/shm are removed.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message, serialize_message

from bridge_graph.contract import (
    CLOCK_TOPIC,
    DECK_TOPIC,
    NAMESPACE,
    WIND_TOPIC,
    anchorage_topic,
    command_topic,
    s_to_stamp_ns,
    time_ns,
    time_s,
)
from bridge_monitor import bag_reader, bag_types, bag_writer

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[2]
ROS2 = REPO / "ros_ws" / "bin" / "ros2"
sys.path.insert(0, str(REPO / "tests"))
from support.fastdds_shm import cleanup_shm, shm_names  # noqa: E402
from support.msg_samples import fill, message_class  # noqa: E402

BRIDGE_TOPICS = {
    anchorage_topic("a_left"): "AnchorageState",
    command_topic("a_left"): "TendonCommand",
    DECK_TOPIC: "DeckState",
    WIND_TOPIC: "WindState",
}
RELIABLE_ALL = QoSProfile(
    depth=1, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE
)


# ------------------------------------------------------------------------------------ helpers


class Probe:
    """An rclpy node of the test process with its own Context, spun in a daemon thread."""

    def __init__(self, name: str) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        # (the publisher's source timestamp in s, message): the writer's clock, so a pacing
        # check does not depend on when this probe's thread got the CPU
        self.received: dict[str, list[tuple[float, object]]] = {}
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._running = True
        self._thread.start()

    def _spin(self) -> None:
        while self._running and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def subscribe(self, topic: str, cls: type, qos: QoSProfile = RELIABLE_ALL) -> None:
        self.received[topic] = []

        def cb(msg: object, info: dict[str, int], t: str = topic) -> None:
            with self.lock:
                self.received[t].append((info["source_timestamp"] * 1e-9, msg))

        self.node.create_subscription(cls, topic, cb, qos)

    def count(self, topic: str) -> int:
        with self.lock:
            return len(self.received[topic])

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def probe(request: pytest.FixtureRequest) -> Iterator[Probe]:
    p = Probe(f"bag_test_{request.node.name[:40].replace('[', '_').replace(']', '')}")
    yield p
    p.close()


def wait_until(predicate: Callable[[], bool], timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def ros2(*args: str, **kwargs: object) -> subprocess.Popen:
    return subprocess.Popen(
        [str(ROS2), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs
    )


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 20.0) -> int:
    """Signal, wait, and kill if it does not end; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise AssertionError(f"process did not stop on signal {sig}") from None


_sizes: dict[Path, tuple[int, float]] = {}


def file_quiet_for(path: Path, quiet_s: float) -> bool:
    """Whether path has kept its size for quiet_s seconds (call repeatedly)."""
    size = path.stat().st_size if path.exists() else -1
    last = _sizes.get(path)
    if last is None or last[0] != size:
        _sizes[path] = (size, time.monotonic())
        return False
    return time.monotonic() - last[1] >= quiet_s


def start_recorder(out: Path, *args: str) -> subprocess.Popen:
    proc = ros2("bag", "record", "-o", str(out), *args)
    lines = []
    while not (lines and lines[-1].startswith("Recording to")):
        lines.append(proc.stdout.readline())
        assert lines[-1], "".join(lines) + proc.stderr.read()
    proc.early_lines = lines
    return proc


def read_lines_until(
    proc: subprocess.Popen, predicate: Callable[[list[str]], bool], timeout: float
) -> list[str]:
    """Lines of proc's stdout until predicate(lines) holds (in a thread, with a timeout)."""
    lines: list[str] = []
    done = threading.Event()

    def reader() -> None:
        for line in proc.stdout:
            lines.append(line)
            if predicate(lines):
                done.set()
                return
        done.set()

    threading.Thread(target=reader, daemon=True).start()
    done.wait(timeout)
    return lines


def decoded(blobs: list[bytes], name: str) -> list[object]:
    """rclpy messages of CDR blobs (the wire form carries alignment padding: compare decoded)."""
    cls = message_class(name)
    return [deserialize_message(b, cls) for b in blobs]


def publish_burst(
    probe: Probe,
    n: int,
    extra: dict[str, tuple[type, QoSProfile]] | None = None,
) -> dict[str, list[bytes]]:
    """Publish n filled messages on each bridge topic (KEEP_ALL reliable) as fast as possible.

    Waits until the recorder matched every publisher; returns the CDR bytes sent per topic.
    """
    pubs = []
    for topic, name in BRIDGE_TOPICS.items():
        pubs.append(
            (
                topic,
                probe.node.create_publisher(message_class(name), topic, RELIABLE_ALL),
                fill(message_class(name)()),
            )
        )
    for topic, (cls, qos) in (extra or {}).items():
        pubs.append((topic, probe.node.create_publisher(cls, topic, qos), fill(cls())))
    wait_until(
        lambda: all(p.get_subscription_count() for t, p, _ in pubs if t.startswith(NAMESPACE)),
        20.0,
        "the recorder to subscribe",
    )
    sent: dict[str, list[bytes]] = {t: [] for t, _, _ in pubs}
    for k in range(n):
        for topic, pub, msg in pubs:
            if hasattr(msg, "header"):
                msg.header.stamp.sec = k
            pub.publish(msg)
            sent[topic].append(serialize_message(msg))
    for _, pub, _ in pubs:
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
    return sent


# ------------------------------------------------------------------------------------ recorder


def test_recorder_records_every_message_and_stops_on_sigint(tmp_path: Path, probe: Probe) -> None:
    """2000 messages on each of 4 reliable bridge topics: recorded count = published count."""
    from sensor_msgs.msg import Imu
    from std_msgs.msg import String

    out = tmp_path / "burst"
    rec = start_recorder(out)
    try:
        extra = {
            "/bridge/imu/a_left": (Imu, qos_profile_sensor_data),
            "/not_bridge/chatter": (String, RELIABLE_ALL),
        }
        sent = publish_burst(probe, 2000, extra)
        wait_until(
            lambda: probe.node.count_subscribers("/bridge/imu/a_left") > 0,
            10,
            "the recorder to subscribe to the best-effort topic",
        )
        # A best-effort publisher joining a reliably recorded topic is reported.
        probe.node.create_publisher(message_class("WindState"), WIND_TOPIC, qos_profile_sensor_data)
        time.sleep(1.0)
    finally:
        assert stop(rec, signal.SIGINT) == 0
    assert "a best-effort publisher joined /bridge/wind" in rec.stderr.read()
    log = rec.stdout.read()
    assert "Subscribed to topic '/bridge/imu/a_left' (sensor_msgs/msg/Imu, best effort)" in log
    assert "(bridge_msgs/msg/WindState, reliable)" in log
    summary = bag_reader.summarize(out)
    counts = {t.name: t.count for t in summary.topics}
    for topic in BRIDGE_TOPICS:
        assert counts[topic] == 2000, topic
    assert "/not_bridge/chatter" not in counts  # default topics: /bridge, /diagnostics, /clock
    recorded: dict[str, list[bytes]] = {}
    for m in bag_reader.iter_messages(out, list(BRIDGE_TOPICS)):
        recorded.setdefault(m.topic, []).append(m.data)
    for topic, name in BRIDGE_TOPICS.items():
        assert decoded(recorded[topic], name) == decoded(sent[topic], name), topic  # in order


def test_recorder_reports_the_tendons_whose_commands_it_has_matched(
    tmp_path: Path, probe: Probe
) -> None:
    """The recorder publishes, latched, the cables whose command topic its subscription is
    matched with a publisher (a lockstep plant waits for it at startup); not recorded."""
    from std_msgs.msg import String

    from bridge_graph.contract import RECORDER_MATCHED_TOPIC
    from bridge_graph.qos import READINESS_REPORT_QOS

    out = tmp_path / "matched"
    rec = start_recorder(out, "--graph-topics")
    try:
        probe.subscribe(RECORDER_MATCHED_TOPIC, String, READINESS_REPORT_QOS)

        def reports() -> list[str]:
            with probe.lock:
                return [m.data for _, m in probe.received[RECORDER_MATCHED_TOPIC]]

        wait_until(lambda: reports() == [""], 10, "the first report: nothing matched")
        probe.node.create_publisher(message_class("TendonCommand"), command_topic("b_left"), 10)
        wait_until(lambda: reports()[-1:] == ["b_left"], 10, "b_left's commands matched")
    finally:
        assert stop(rec, signal.SIGINT) == 0
    counts = {t.name: t.count for t in bag_reader.summarize(out).topics}
    assert RECORDER_MATCHED_TOPIC not in counts


def test_recorder_counts_what_it_missed(tmp_path: Path, probe: Probe) -> None:
    """A best-effort burst into a 5-deep queue: the recorder misses most of it and says how
    many per topic, on its last line and in the bag's metadata; the count agrees with the gaps
    in the messages' own numbers (header.stamp.sec = k)."""
    from sensor_msgs.msg import Imu

    topic = "/bridge/imu/a_left"
    out = tmp_path / "lossy"
    rec = start_recorder(out, "--qos-depth", "5", topic)
    try:
        pub = probe.node.create_publisher(Imu, topic, qos_profile_sensor_data)
        wait_until(lambda: pub.get_subscription_count() > 0, 20.0, "the recorder to subscribe")
        time.sleep(0.5)  # the recorder's graph poll learns that the topic has one publisher
        msg = Imu()
        for k in range(1, 5001):
            msg.header.stamp.sec = k
            pub.publish(msg)
        time.sleep(1.0)
    finally:
        assert stop(rec, signal.SIGINT) == 0
    numbers = [m.header.stamp.sec for _, _, m in bag_reader.read_messages(out, [topic])]
    missed = numbers[-1] - numbers[0] + 1 - len(numbers)
    assert missed > 0, "the burst should overflow a 5-deep queue"
    last_line = rec.stdout.read().strip().splitlines()[-1]
    assert f"missed {missed} of {missed + len(numbers)} on {topic}" in last_line
    custom = bag_reader.bag_metadata(out)["custom_data"]
    assert json.loads(custom["recorder_lost_messages"]) == {topic: missed}


def test_recorder_sigterm_split_by_size_and_sim_time(tmp_path: Path, probe: Probe) -> None:
    """SIGTERM closes the bag; --max-bag-size splits it; --use-sim-time stamps with /clock."""
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    clock = probe.node.create_publisher(Clock, CLOCK_TOPIC, RELIABLE_ALL)
    out = tmp_path / "split"
    rec = start_recorder(out, *BRIDGE_TOPICS, "--max-bag-size", "100000", "--use-sim-time")
    try:
        wait_until(lambda: clock.get_subscription_count() > 0, 20, "the recorder's time source")
        # The time source subscribes best effort: publish the (constant) clock repeatedly.
        probe.node.create_timer(
            0.05, lambda: clock.publish(Clock(clock=Time(sec=500, nanosec=250)))
        )
        time.sleep(1.0)
        publish_burst(probe, 1000)
        time.sleep(0.3)
    finally:
        assert stop(rec, signal.SIGTERM) == 0
    summary = bag_reader.summarize(out)
    assert len(summary.files) > 1
    assert summary.message_count == 4000
    assert all((out / f).stat().st_size < 150_000 for f in summary.files)
    assert {m.timestamp_ns for m in bag_reader.iter_messages(out)} == {500_000_000_250}


def test_topic_filter_chooses_like_ros2_bag_record() -> None:
    from bridge_monitor.recorder_node import TopicFilter

    # Literal names on purpose: the recorder's default selection is the contract's namespace
    # (/bridge), /diagnostics and /clock, and these check its matching character by character.
    default = TopicFilter()
    assert default("/bridge/wind") and default("/bridge/tendon/a_left/command")
    assert default("/diagnostics") and default("/clock")
    assert not default("/bridgeX") and not default("/rosout") and not default("/clock2")
    assert not default("/bridge/_hidden/x")
    named = TopicFilter(["/bridge/wind", "/other"])
    assert named("/other") and not named("/bridge/deck/midspan")
    everything = TopicFilter(record_all=True, exclude="^/rosout")
    assert everything("/anything") and not everything("/rosout")
    regex = TopicFilter(regex=r"^/bridge/anchorage/", exclude="b_right")
    assert regex("/bridge/anchorage/a_left") and not regex("/bridge/anchorage/b_right")
    assert not regex("/bridge/wind")


def test_recorder_refuses_to_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "exists"
    out.mkdir()
    (out / "keep.txt").write_text("precious")
    proc = ros2("bag", "record", "-o", str(out))
    assert proc.wait(timeout=30) == 2
    err = proc.stderr.read()
    assert err.count("\n") == 1 and "exists already" in err and "Traceback" not in err
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_recorder_hard_kill_leaves_a_readable_prefix(tmp_path: Path, probe: Probe) -> None:
    out = tmp_path / "killed"
    before = shm_names()
    rec = start_recorder(out, *BRIDGE_TOPICS, "--chunk-size", "8192", "--graph-topics")
    # --graph-topics: subscribed before any publisher exists
    assert sum(line.startswith("Subscribed") for line in rec.early_lines) == len(BRIDGE_TOPICS)
    try:
        sent = publish_burst(probe, 500)
        # Wait until the bag file stops growing for longer than the recorder's chunk interval
        # (1 s): then every message was received and its chunk closed and flushed.
        wait_until(lambda: file_quiet_for(out / "killed_0.mcap", 2.0), 30, "the bag to settle")
        rec.send_signal(signal.SIGKILL)
        rec.wait(timeout=10)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait()
        cleanup_shm(before)
    assert not (out / "metadata.yaml").exists()
    with pytest.raises(bag_types.BagError, match="ros2 bag reindex"):
        bag_reader.summarize(out)
    reindex = ros2("bag", "reindex", str(out))
    assert reindex.wait(timeout=30) == 0, reindex.stderr.read()
    assert "Messages:          2000" in reindex.stdout.read()
    recorded: dict[str, list[bytes]] = {}
    for m in bag_reader.iter_messages(out):
        recorded.setdefault(m.topic, []).append(m.data)
    assert recorded.keys() == sent.keys()
    for topic, name in BRIDGE_TOPICS.items():
        assert decoded(recorded[topic], name) == decoded(sent[topic], name), topic


# ------------------------------------------------------------------------------------ player


def make_bag(
    path: Path,
    n: int,
    dt_s: float,
    topics: tuple[str, ...] = (WIND_TOPIC,),
    t0_s: float = 100.0,
) -> None:
    """n WindState samples per topic, dt_s apart; u_fluctuation_mps = sample index."""
    with bag_writer.BagWriter(path) as w:
        for k in range(n):
            t_ns = s_to_stamp_ns(t0_s + k * dt_s)
            for topic in topics:
                w.write_message(
                    topic,
                    "bridge_msgs/msg/WindState",
                    t_ns,
                    {
                        "header": {"stamp": t_ns, "frame_id": "wind"},
                        "mean_speed_mps": 45.0,
                        "u_fluctuation_mps": float(k),
                    },
                )


def play(*args: str) -> subprocess.Popen:
    return ros2("bag", "play", *args, "--wait-for-subscribers")


def test_player_keeps_the_timing_scaled_by_rate(tmp_path: Path, probe: Probe) -> None:
    from rosgraph_msgs.msg import Clock

    from bridge_msgs.msg import WindState

    bag = tmp_path / "timed"
    make_bag(bag, 11, 0.1)  # 1 s of bag time
    probe.subscribe(WIND_TOPIC, WindState)
    probe.subscribe(CLOCK_TOPIC, Clock)
    proc = play(str(bag), "--rate", "4", "--clock", "50")
    assert proc.wait(timeout=30) == 0, proc.stderr.read()
    wait_until(lambda: probe.count(WIND_TOPIC) == 11, 5, "11 messages")
    times = [t for t, _ in probe.received[WIND_TOPIC]]
    # the bag's 0.1 s spacing at rate 4: 0.025 s (rate 1 would be 0.1 s, no pacing 0), by the
    # player's publish stamps (receipt times came in one 2 ms burst once under load). The
    # median: a player that started late catches up in a burst of its first few
    spacing = float(np.median(np.diff(times)))
    assert 0.015 < spacing < 0.05, [round(t - times[0], 3) for t in times]
    assert times[-1] - times[0] < 0.75  # not rate 1 (1 s)
    assert [m.u_fluctuation_mps for _, m in probe.received[WIND_TOPIC]] == list(range(11))
    clocks = [time_s(m.clock) for _, m in probe.received[CLOCK_TOPIC]]
    assert len(clocks) >= 6  # 50 Hz over 0.25 s, and one at the start
    assert clocks == sorted(clocks) and clocks[0] >= 100.0 and clocks[-1] <= 101.1


def test_player_as_fast_as_possible_with_clock(tmp_path: Path, probe: Probe) -> None:
    from rosgraph_msgs.msg import Clock

    from bridge_msgs.msg import WindState

    bag = tmp_path / "fast"
    make_bag(bag, 1000, 0.1, (WIND_TOPIC, "/bridge/wind2"))  # 100 s of bag time
    probe.subscribe(WIND_TOPIC, WindState)
    probe.subscribe("/bridge/wind2", WindState)
    probe.subscribe(CLOCK_TOPIC, Clock)
    start = time.monotonic()
    proc = play(str(bag), "--rate", "0")
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    assert time.monotonic() - start < 60  # far faster than the bag's 100 s
    for topic in (WIND_TOPIC, "/bridge/wind2"):
        wait_until(lambda t=topic: probe.count(t) == 1000, 10, f"1000 messages on {topic}")
        assert [m.u_fluctuation_mps for _, m in probe.received[topic]] == list(range(1000))
    clocks = [time_ns(m.clock) for _, m in probe.received[CLOCK_TOPIC]]
    stamps = [s_to_stamp_ns(100.0 + k * 0.1) for k in range(1000)]
    assert clocks == stamps  # one /clock per new bag time, in order, before its messages


def test_player_topics_remap_start_offset_and_loop(tmp_path: Path, probe: Probe) -> None:
    from bridge_msgs.msg import WindState

    bag = tmp_path / "loop"
    make_bag(bag, 10, 0.02, (WIND_TOPIC, "/bridge/other"))
    for topic in ("/sensors/wind", WIND_TOPIC, "/bridge/other"):
        probe.subscribe(topic, WindState)
    proc = play(
        str(bag),
        "--topics",
        WIND_TOPIC,
        "--remap",
        f"{WIND_TOPIC}:=/sensors/wind",
        "--start-offset",
        "0.1",
        "--loop",
    )
    try:
        wait_until(lambda: probe.count("/sensors/wind") >= 15, 30, "looped messages")
    finally:
        assert stop(proc, signal.SIGINT) == 0
    values = [m.u_fluctuation_mps for _, m in probe.received["/sensors/wind"]]
    assert values[:15] == [5.0, 6.0, 7.0, 8.0, 9.0] * 3  # from 0.1 s on, again and again
    assert probe.count(WIND_TOPIC) == 0 and probe.count("/bridge/other") == 0


def test_player_errors_are_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from bridge_monitor import player_node

    bag = tmp_path / "bad"
    make_bag(bag, 50, 0.01)
    data = (bag / "bad_0.mcap").read_bytes()
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "unfinished_0.mcap").write_bytes(data[:1000])
    # Through ros_ws's ros2, as a user runs it: a missing bag.
    proc = ros2("bag", "play", str(tmp_path / "nope"))
    assert proc.wait(timeout=30) == 2
    err = proc.stderr.read()
    assert err == f"ros2 bag play: error: no bag at {tmp_path / 'nope'}\n"

    def play_error(*args: str) -> str:
        try:
            code = player_node.main(list(args))
        except SystemExit as exc:  # usage errors exit from argparse
            code = exc.code
        assert code == 2, args
        out = capsys.readouterr()
        assert out.err.count("\n") == 1 and "Traceback" not in out.err, out.err
        return out.err

    assert "ros2 bag reindex" in play_error(str(unfinished))
    assert "--rate must be >= 0" in play_error(str(bag), "--rate", "-1")
    assert "bad remap" in play_error(str(bag), "--remap", "/a=/b")
    assert "has no topic(s) /nothing" in play_error(str(bag), "--topics", "/nothing")
    (bag / "bad_0.mcap").write_bytes(data[:-100])
    assert "truncated or corrupt" in play_error(str(bag))
    (bag / "bad_0.mcap").write_bytes(data[:300] + b"\xff" * 200 + data[500:])
    assert "is corrupt" in play_error(str(bag))
