"""Bag-playback tests: recorded runs replayed through fresh nodes.

(a) A closed-loop lockstep run (plant node + four acceleration-feedback tendon nodes + the
    monitor, one process) is recorded to a rosbag2 MCAP bag with bag_writer (raw CDR from the
    subscriptions, bag time = each message's header stamp). Its anchorage samples (and /clock),
    replayed in order into four FRESH tendon nodes, give commands byte-identical to the
    recorded ones: a tendon's command for t_k depends only on its samples up to t_k.
(b) The same bag's deck, wind, anchorage and command topics replayed into a FRESH monitor node
    give MonitorStatus messages byte-identical to the ones the live monitor published (the
    monitor publishes its status from the data, in stamp order: monitor_core.StampOrderedFeed).
(c) The fixture bag tests/fixtures/imu_anchorages (made by tests/fixtures/make_imu_fixture.py
    with the in-process simulator and bag_writer) holds the anchorages as best-effort
    sensor_msgs/Imu topics /deck/imu_<cable>/data with gravity in the reading, one sensor
    upside down. `ros2 bag play` (the project's player, a separate process) drives four tendon
    nodes configured by command-line arguments only (remapping, input_type:=imu, imu_sign,
    imu_gravity_mps2, input_qos:=best_effort): their commands equal the plain
    TendonController's for the same accelerations, and they are ACTIVE and non-zero.
"""

from __future__ import annotations

import signal
import struct
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.interfaces import QosReliability

from bridge_controller.params import config_from_params
from bridge_controller.tendon import TendonController
from bridge_controller.tendon_node import TendonNode
from bridge_graph.contract import (
    CABLES,
    CLOCK_TOPIC,
    DECK_TOPIC,
    G_MPS2,
    MONITOR_STATUS_TOPIC,
    NS_PER_S,
    WIND_TOPIC,
    anchorage_topic,
    command_topic,
    stamp_to_s,
    time_ns,
)
from bridge_monitor import bag_reader, bag_writer
from bridge_monitor.monitor_node import MonitorNode
from support.fastdds_shm import cleanup_shm, shm_names
from support.lockstep_graph import active_tendon

pytestmark = pytest.mark.ros

HERE = Path(__file__).resolve().parent
ROS2 = HERE.parent / "ros_ws" / "bin" / "ros2"
FIXTURES = HERE / "fixtures"
sys.path.insert(0, str(FIXTURES))
import make_imu_fixture as fixture  # noqa: E402

KEEP_ALL = QoSProfile(
    depth=1, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE
)
PRESET, SEED, RATE_HZ, WIND_MPS, STEPS = "flexible", 7, 200.0, 45.0, 1200  # 6 s of bridge time
MONITOR = {
    "window_s": 10.0,
    "identify_period_s": 1.0,
    "publish_rate_hz": 2.0,
    "deck_rate_hz": RATE_HZ,
    "bridge": PRESET,
}

ANCHORAGE = [anchorage_topic(c) for c in CABLES]
COMMAND = [command_topic(c) for c in CABLES]
STATUS = MONITOR_STATUS_TOPIC
MONITOR_INPUTS = [DECK_TOPIC, WIND_TOPIC, *ANCHORAGE, *COMMAND]


def _types():
    from rosgraph_msgs.msg import Clock

    from bridge_msgs.msg import AnchorageState, DeckState, MonitorStatus, TendonCommand, WindState

    types = {t: AnchorageState for t in ANCHORAGE}
    types.update({t: TendonCommand for t in COMMAND})
    types.update(
        {
            DECK_TOPIC: DeckState,
            WIND_TOPIC: WindState,
            STATUS: MonitorStatus,
            CLOCK_TOPIC: Clock,
        }
    )
    return types


def _stamp_ns(cdr: bytes) -> int:
    """The leading builtin_interfaces/Time of a message (a Header's stamp, or Clock.clock)."""
    assert cdr[1] == 1, "expected little-endian CDR"
    sec, nanosec = struct.unpack_from("<iI", cdr, 4)
    return sec * NS_PER_S + nanosec


def _tendon_params() -> dict[str, float | str]:
    return {
        k: float(v) if not isinstance(v, str) else v for k, v in fixture.tendon_overrides().items()
    }


def _tendon_node(cable: str, ctx, **kwargs) -> TendonNode:
    return active_tendon(ctx, cable, _tendon_params(), **kwargs)


def _monitor_node(ctx) -> MonitorNode:
    return MonitorNode(
        context=ctx,
        parameter_overrides=[
            Parameter("use_sim_time", value=True),
            Parameter("input_depth", value=20000),
            *[Parameter(k, value=v) for k, v in MONITOR.items()],
        ],
    )


class Graph:
    """One rclpy context with an executor and nodes, torn down in reverse order."""

    def __init__(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.nodes: list = []

    def add(self, node):
        self.nodes.append(node)
        self.ex.add_node(node)
        return node

    def spin_until(self, done: Callable[[], bool], timeout_s: float, what: str) -> None:
        end = time.monotonic() + timeout_s
        while not done():
            assert time.monotonic() < end, f"timed out waiting for {what}"
            self.ex.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        for n in reversed(self.nodes):
            self.ex.remove_node(n)
            n.destroy_node()
        self.ex.shutdown()
        rclpy.shutdown(context=self.ctx)


def _raw_probe(g: Graph, name: str, topics: list[str]) -> dict[str, list[bytes]]:
    """Raw (CDR) keep-all subscriptions on topics; returns topic -> received bytes."""
    got: dict[str, list[bytes]] = {t: [] for t in topics}
    probe = g.add(rclpy.create_node(name, context=g.ctx))
    types = _types()
    for t in topics:
        probe.create_subscription(types[t], t, got[t].append, KEEP_ALL, raw=True)
    return got


def _replay(
    g: Graph,
    bag: Path,
    topics: list[str],
    settled: Callable[[int], bool],
    batch_stamps: int = 1,
    timeout_s: float = 60.0,
) -> int:
    """Publish a bag's messages on `topics` (+ /clock first at each stamp) from an in-process
    player node, batch_stamps stamps at a time; after each batch spin until settled(n) holds
    for n = messages published so far (not counting /clock). Returns n."""
    types = _types()
    player = g.add(rclpy.create_node("replay", context=g.ctx))
    pubs = {t: player.create_publisher(types[t], t, KEEP_ALL) for t in [*topics, CLOCK_TOPIC]}
    g.spin_until(  # /clock too where a node takes it (the tendons on the stamps do not)
        lambda: all(pubs[t].get_subscription_count() > 0 for t in topics),
        20.0,
        "replay subscribers",
    )
    by_stamp: dict[int, list[bag_reader.BagMessage]] = defaultdict(list)
    for m in bag_reader.iter_messages(bag, [*topics, CLOCK_TOPIC]):
        by_stamp[m.timestamp_ns].append(m)
    n = 0
    stamps = sorted(by_stamp)
    for i in range(0, len(stamps), batch_stamps):
        for stamp in stamps[i : i + batch_stamps]:
            group = sorted(by_stamp[stamp], key=lambda m: m.topic != CLOCK_TOPIC)  # clock first
            for m in group:
                pubs[m.topic].publish(m.data)
                n += m.topic != CLOCK_TOPIC
        g.spin_until(lambda n=n: settled(n), timeout_s, f"replay at {stamps[i]} ns")
    return n


@pytest.fixture(scope="module")
def lockstep_bag(tmp_path_factory) -> dict:
    """Record a lockstep closed-loop run (plant + four tendons + monitor) with bag_writer."""
    from bridge_plant.plant_node import PlantNode

    bag = tmp_path_factory.mktemp("playback") / "lockstep"
    types = _types()
    g = Graph()
    t0 = time.monotonic()
    try:
        plant = g.add(
            PlantNode(
                context=g.ctx,
                parameter_overrides=[
                    Parameter("preset", value=PRESET),
                    Parameter("seed", value=SEED),
                    Parameter("rate_hz", value=RATE_HZ),
                    Parameter("wind_mps", value=WIND_MPS),
                    Parameter("duration_s", value=STEPS / RATE_HZ),
                    Parameter("startup_wait_s", value=20.0),
                    Parameter("command_timeout_s", value=10.0),
                ],
            )
        )
        for c in CABLES:
            g.add(_tendon_node(c, g.ctx))
        monitor = g.add(_monitor_node(g.ctx))
        writer = bag_writer.BagWriter(bag)
        writer.open()
        recorder = g.add(rclpy.create_node("bag_recorder", context=g.ctx))
        for topic, cls in types.items():
            writer.add_topic(
                topic, f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}", [bag_writer.make_qos()]
            )
            recorder.create_subscription(
                cls,
                topic,
                lambda data, t=topic: writer.write(t, _stamp_ns(data), data),
                KEEP_ALL,
                raw=True,
            )
        g.spin_until(
            lambda: (
                all(plant.count_subscribers(t) >= 3 for t in ANCHORAGE)
                and all(recorder.count_publishers(t) >= 1 for t in types)
            ),
            20.0,
            "graph discovery",
        )
        plant.start()
        g.spin_until(lambda: plant.finished, 120.0, "the lockstep run")
        assert plant.exit_code == 0 and sum(plant.timeouts.values()) == 0
        # the last answers and the monitor's statuses still in flight
        g.spin_until(
            lambda: writer.topics[COMMAND[-1]].count >= writer.topics[ANCHORAGE[-1]].count,
            10.0,
            "the last commands",
        )
        g.spin_until(
            lambda: writer.topics[STATUS].count >= monitor.statuses_published,
            10.0,
            "the last statuses",
        )
        late = monitor.feed.late
        writer.close()
    finally:
        g.close()
    return {"bag": bag, "live_late": late, "record_s": time.monotonic() - t0}


def _recorded(bag: Path, topic: str) -> list[bytes]:
    return [m.data for m in bag_reader.iter_messages(bag, [topic])]


def test_a_lockstep_bag_replayed_into_fresh_tendons_gives_identical_commands(lockstep_bag):
    from bridge_msgs.msg import TendonCommand

    bag = lockstep_bag["bag"]
    counts = {t.name: t.count for t in bag_reader.summarize(bag).topics}
    assert all(counts[t] >= STEPS for t in ANCHORAGE)
    g = Graph()
    try:
        tendons = [g.add(_tendon_node(c, g.ctx)) for c in CABLES]
        got = _raw_probe(g, "replay_probe", COMMAND)
        # lockstep replay: the next stamp once every tendon answered this one
        _replay(g, bag, ANCHORAGE, lambda n: sum(len(v) for v in got.values()) >= n)
        assert all(t.published == counts[a] for t, a in zip(tendons, ANCHORAGE, strict=True))
    finally:
        g.close()
    for topic in COMMAND:
        recorded = _recorded(bag, topic)
        assert (
            len(recorded) == counts[topic.replace("tendon", "anchorage").removesuffix("/command")]
        )
        assert got[topic] == recorded, topic  # every field of every sample, byte for byte
        cmds = [deserialize_message(d, TendonCommand) for d in recorded]
        assert all(c.mode == TendonCommand.MODE_ACTIVE for c in cmds)
        assert sum(c.ram_displacement_m != 0.0 for c in cmds) > 0.9 * len(cmds)
        assert [_stamp_ns(d) for d in recorded] == sorted({_stamp_ns(d) for d in recorded})


def test_b_lockstep_bag_replayed_into_fresh_monitor_gives_identical_status(lockstep_bag):
    from bridge_msgs.msg import MonitorStatus

    bag = lockstep_bag["bag"]
    recorded = _recorded(bag, STATUS)
    # 2 Hz over 6 s of stamps, the first sample only starts the count, the last 0.1 s buffered
    assert len(recorded) == 11
    assert lockstep_bag["live_late"] == 0  # the live monitor applied every sample in order
    g = Graph()
    try:
        monitor = g.add(_monitor_node(g.ctx))
        got = _raw_probe(g, "status_probe", [STATUS])
        n = _replay(g, bag, MONITOR_INPUTS, lambda n: monitor.feed.received >= n, batch_stamps=5)
        g.spin_until(lambda: len(got[STATUS]) >= monitor.statuses_published, 10.0, "the statuses")
        assert monitor.feed.received == n and monitor.feed.late == 0
    finally:
        g.close()
    assert got[STATUS] == recorded  # byte for byte, NaN fields included
    msgs = [deserialize_message(d, MonitorStatus) for d in recorded]
    assert [_stamp_ns(d) for d in recorded] == [k * NS_PER_S // 2 for k in range(1, 12)]
    assert all(m.sigma_z_left_m > 0 and m.total_mean_power_w != 0 for m in msgs)
    assert msgs[-1].window_filled_s == pytest.approx(5.5 + 1 / RATE_HZ)


def _stop(proc: subprocess.Popen) -> bool:
    """SIGINT, then SIGKILL after 10 s; True if it had to be killed."""
    if proc.poll() is not None:
        return False
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
        return False
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return True


def _imu_tendon_args(cable: str) -> list[str]:
    """Command-line arguments pointing a tendon at its anchorage's IMU driver topic."""
    args = [
        "--ros-args",
        "-r",
        f"{anchorage_topic(cable)}:={fixture.imu_topic(cable)}",
        "-p",
        f"cable:={cable}",
        "-p",
        "input_type:=imu",
        "-p",
        "input_qos:=best_effort",
        "-p",
        "imu_axis:=z",
        "-p",
        f"imu_sign:={fixture.IMU_SIGN[cable]!r}",
        "-p",
        f"imu_gravity_mps2:={G_MPS2!r}",
        "-p",
        "t0_n:=0.0",  # no load cell and no displacement: slack protection off
        "-p",
        "use_sim_time:=true",
        "-p",
        "auto_activate:=true",
    ]
    for k, v in _tendon_params().items():
        if k != "t0_n":
            args += ["-p", f"{k}:={v!r}" if isinstance(v, float) else f"{k}:={v}"]
    return args


def test_c_imu_fixture_played_drives_remapped_tendons(tmp_path):
    from bridge_msgs.msg import TendonCommand

    bag = fixture.FIXTURE
    size = sum(p.stat().st_size for p in bag.iterdir())
    assert size < 1_000_000
    summary = bag_reader.summarize(bag)
    assert {t.name: t.msgtype for t in summary.topics} == {
        fixture.imu_topic(c): "sensor_msgs/msg/Imu" for c in CABLES
    }
    assert all(q.reliability == QosReliability.BEST_EFFORT for t in summary.topics for q in t.qos)
    # decoded with rosbags (not rclpy): the readings and what the tendons must compute
    readings: dict[str, list[tuple[int, float]]] = {c: [] for c in CABLES}
    cable_of = {fixture.imu_topic(c): c for c in CABLES}
    for topic, _, msg in bag_reader.read_messages(bag):
        st = msg.header.stamp
        readings[cable_of[topic]].append((time_ns(st), msg.linear_acceleration.z))
    # the fixture is physical: sign and gravity undone, the simulator's accelerations
    truth = fixture.simulate_accelerations()
    for c in CABLES:
        assert [s for s, _ in readings[c]] == [s for s, _ in truth[c]]
        for (_, r), (_, a) in zip(readings[c], truth[c], strict=True):
            assert fixture.IMU_SIGN[c] * r - G_MPS2 == pytest.approx(a, abs=1e-12)
    g = Graph()
    shm_before = shm_names()
    player, killed = None, False
    try:
        tendons = []
        for c in CABLES:
            node = g.add(TendonNode(f"tendon_{c}", context=g.ctx, cli_args=_imu_tendon_args(c)))
            node.start()
            tendons.append(node)
        got: dict[str, list] = {c: [] for c in CABLES}
        probe = g.add(rclpy.create_node("imu_probe", context=g.ctx))
        for c in CABLES:
            probe.create_subscription(TendonCommand, command_topic(c), got[c].append, KEEP_ALL)
        # the project's player, as a user runs it: real timing, /clock at 200 Hz of bag time
        player = subprocess.Popen(
            [str(ROS2), "bag", "play", str(bag), "--clock", "200", "--wait-for-subscribers", "-q"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        g.spin_until(lambda: player.poll() is not None, 60.0, "the player")
        assert player.returncode == 0, player.stderr.read()
        n = len(readings[CABLES[0]])
        g.spin_until(
            lambda: all(len(got[c]) >= t.published for c, t in zip(CABLES, tendons, strict=True)),
            5.0,
            "the commands",
        )
    finally:
        if player is not None:
            killed = _stop(player)
        g.close()
        if killed:
            cleanup_shm(shm_before)
    for c, node in zip(CABLES, tendons, strict=True):
        assert node.get_parameter("input_type").value == "imu"
        cmds = got[c]
        # best effort may drop a sample: at least 95 % answered, and compared sample by sample
        assert 0.95 * n <= len(cmds) <= n, c
        cfg = config_from_params({k: v for k, v in _tendon_params().items()} | {"t0_n": 0.0})
        plain = TendonController(cfg, c)
        plain.activate()
        by_stamp = dict(readings[c])
        for m in cmds:
            stamp = time_ns(m.header.stamp)
            a_up = fixture.IMU_SIGN[c] * by_stamp[stamp] - G_MPS2
            want = plain.update(stamp_to_s(stamp), None, None, a_up)
            assert (m.ram_displacement_m, m.ram_velocity_mps, m.mode) == (
                want.ram_displacement_m,
                want.ram_velocity_mps,
                int(want.mode),
            ), (c, stamp)
            assert m.cable_id == c and m.header.frame_id == f"tendon_{c}"
        assert all(m.mode == TendonCommand.MODE_ACTIVE for m in cmds)
        assert sum(m.ram_displacement_m != 0.0 for m in cmds) > 0.9 * len(cmds)
        assert max(abs(m.ram_displacement_m) for m in cmds) > 1e-6


def test_c_fixture_script_regenerates_the_fixture(tmp_path):
    out = fixture.make_fixture(tmp_path / "again")
    for topic in (fixture.imu_topic(c) for c in CABLES):
        assert _recorded(out, topic) == _recorded(fixture.FIXTURE, topic), topic
