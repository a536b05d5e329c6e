"""The plant node in lockstep equals the in-process Plant number for number (with the sensor
noise off and on); it refuses bad parameters, and it stops cleanly (exit 3, nothing non-finite
published) when the deck flutters."""

from __future__ import annotations

import contextlib
import math
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor

from bridge_graph.contract import (
    CABLES,
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    NS_PER_S,
    sample_stamp_ns,
    stamp_to_s,
    time_ns,
)
from bridge_msgs.msg import AnchorageState, DeckState, TendonCommand
from bridge_plant.bridge import load_bridge
from bridge_plant.command_age import parse_histogram
from bridge_plant.plant_node import (
    COMMAND_QOS,
    GRAPH_QOS,
    PlantNode,
    anchorage_topic,
    command_topic,
)
from bridge_plant.sensors import SensorNoiseConfig
from bridge_plant.timedomain import Plant

pytestmark = pytest.mark.ros


def start_plant(*params: str) -> subprocess.Popen:
    args = [sys.executable, "-m", "bridge_plant.plant_node", "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop(proc: subprocess.Popen) -> tuple[str, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()


def spin_while_running(
    node, context, proc: subprocess.Popen, timeout_s: float, period_s: float = 0.05, drain: int = 0
) -> None:
    """Spin `node` while the plant process runs (at most timeout_s), then `drain` more spins of
    10 ms for the last messages; then shut the executor down and destroy the node."""
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout_s
    while proc.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=period_s)
    for _ in range(drain):
        executor.spin_once(timeout_sec=0.01)
    executor.shutdown()
    node.destroy_node()


def answer_every_sample(tendons, pubs: dict[str, Any]) -> None:
    """Make `tendons` a stand-in tendon per cable: each anchorage sample is answered at once on
    that cable's command publisher (`pubs`) with a neutral command stamped as the sample."""
    for c in CABLES:
        tendons.create_subscription(
            AnchorageState, anchorage_topic(c),
            lambda m, c=c: pubs[c].publish(TendonCommand(header=m.header, cable_id=c)),
            GRAPH_QOS,
        )  # fmt: skip


class Beside:
    """Nodes beside a plant process: one context and executor, spun while the plant runs.
    close() ends both and returns the plant's (stdout, stderr)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc = proc
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)

    def node(self, name: str):
        node = rclpy.create_node(name, context=self.context)
        self.executor.add_node(node)
        return node

    def spin(self, seconds: float, period_s: float = 0.05) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and self.proc.poll() is None:
            self.executor.spin_once(timeout_sec=period_s)

    def drain(self) -> None:
        """What the plant sent last (20 spins of 10 ms)."""
        for _ in range(20):
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> tuple[str, str]:
        rclpy.shutdown(context=self.context)
        return stop(self.proc)


def stand_in_tendons(beside: Beside) -> None:
    """A node that answers every sample on each cable's command topic (answer_every_sample)."""
    tendons = beside.node("fake_tendons")
    pubs = {c: tendons.create_publisher(TendonCommand, command_topic(c), COMMAND_QOS)
            for c in CABLES}  # fmt: skip
    answer_every_sample(tendons, pubs)


def ram_schedule(k: int) -> float:
    """A ram displacement (m) that moves, so the command path is exercised too."""
    return 0.002 * math.sin(0.05 * k)


@pytest.mark.parametrize("noise", ["off", "typical"])
def test_lockstep_node_equals_in_process_plant(noise: str) -> None:
    steps, rate, seed, wind = 300, 200.0, 7, 40.0
    proc = start_plant(
        "preset:=flexible",
        f"seed:={seed}",
        f"rate_hz:={rate}",
        f"wind_mps:={wind}",
        f"duration_s:={steps / rate}",
        "startup_wait_s:=5.0",
        "command_timeout_s:=5.0",
        f"sensor_noise:={noise}",
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    anchorage: dict[str, dict[int, AnchorageState]] = {c: {} for c in CABLES}
    decks: dict[int, DeckState] = {}
    try:
        node = rclpy.create_node("fake_tendons", context=context)
        pubs = {
            c: node.create_publisher(TendonCommand, command_topic(c), COMMAND_QOS) for c in CABLES
        }

        def on_sample(cable: str, msg: AnchorageState) -> None:
            stamp = time_ns(msg.header.stamp)
            k = round(stamp * rate / NS_PER_S)
            anchorage[cable][k] = msg
            cmd = TendonCommand(cable_id=cable, mode=TendonCommand.MODE_ACTIVE)
            cmd.header.stamp = msg.header.stamp
            cmd.ram_displacement_m = ram_schedule(k) if cable == "a_left" else 0.0
            pubs[cable].publish(cmd)

        for c in CABLES:
            node.create_subscription(
                AnchorageState, anchorage_topic(c), lambda m, c=c: on_sample(c, m), GRAPH_QOS
            )
        node.create_subscription(
            DeckState,
            DECK_TOPIC,
            lambda m: decks.setdefault(round(time_ns(m.header.stamp) * rate / NS_PER_S), m),
            GRAPH_QOS,
        )
        diag: dict[str, str] = {}

        def on_diag(msg: DiagnosticArray) -> None:
            for st in msg.status:
                if st.name.startswith("bridge_plant"):
                    diag.update({kv.key: kv.value for kv in st.values})

        node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on_diag, 50)
        spin_while_running(node, context, proc, 120, drain=20)
    finally:
        rclpy.shutdown(context=context)
        out, err = stop(proc)
    assert proc.returncode == 0, err
    assert "timeout" not in err.lower() or "no command" not in err, err
    # the loop's round trip is measured in lockstep too (wall time, sample to command)
    assert 0.0 < float(diag["command_age_p50_ms"]) <= float(diag["command_age_max_ms"])
    hist = parse_histogram(diag)  # and counted since start, in the fixed bins
    assert hist is not None and hist.sum() > 0

    plant = Plant(
        load_bridge("flexible"),
        rate_hz=rate,
        seed=seed,
        wind=wind,
        sensor_noise=SensorNoiseConfig.preset(noise),
    )
    noisy = 0
    for k in range(steps):
        ref = plant.outputs()
        noisy += ref != plant.outputs(measured=False)
        for c in CABLES:
            msg = anchorage[c][k]
            stamp = time_ns(msg.header.stamp)
            assert stamp == sample_stamp_ns(k, rate)
            a = ref.anchorage[c]
            got = (msg.displacement_m, msg.velocity_mps, msg.acceleration_mps2, msg.stay_tension_n)
            assert got == (a.displacement_m, a.velocity_mps, a.acceleration_mps2, a.tension_n), (
                k,
                c,
            )
        assert (decks[k].z_left_m, decks[k].z_right_m) == (ref.z_left_m, ref.z_right_m)
        plant.step({"a_left": ram_schedule(k), "a_right": 0.0, "b_left": 0.0, "b_right": 0.0})
    assert noisy == (steps if noise == "typical" else 0)  # the node published measured values


@pytest.mark.parametrize(
    "param, needle",
    [
        ("clock_mode:=fast", "clock_mode"),
        ("rate_hz:=-5.0", "rate_hz"),
        ("preset:=no_such_bridge", "no_such_bridge"),
        ("sensor_noise:=loud", "sensor_noise"),
        ("noise.anchorage_acceleration.density:=-1.0", "noise.anchorage_acceleration.density"),
        ("noise.stay_tension.bias:=.inf", "noise.stay_tension.bias"),
    ],
)
def test_bad_parameters_are_refused_in_one_line(param: str, needle: str) -> None:
    proc = start_plant(param)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in err


@contextlib.contextmanager
def plant_in_process(params: dict[str, object]) -> Iterator[PlantNode]:
    """A PlantNode in this process, on a context of its own, with these parameter values."""
    from rclpy.parameter import Parameter

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = PlantNode(
            context=context,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_noise_parameters_override_the_preset() -> None:
    """sensor_noise picks the preset; noise.<channel>.<field> replace its values one by one."""
    overrides = {
        "sensor_noise": "typical",
        "noise.stay_tension.quantum": 10.0,
        "noise.deck_velocity.bias": -2e-4,
    }
    with plant_in_process(overrides) as node:
        want = SensorNoiseConfig.typical().with_values(
            {("stay_tension", "quantum"): 10.0, ("deck_velocity", "bias"): -2e-4}
        )
        assert node.config.sensor_noise == want and node.plant.sensor_noise == want
        assert node.get_parameter("noise.anchorage_acceleration.density").value == (
            SensorNoiseConfig.typical().anchorage_acceleration.density
        )
    with plant_in_process({}) as node:  # default: off
        assert node.plant.sensor_noise.is_off and not node.plant.noisy
        assert node.get_parameter("noise.anchorage_displacement.density").value == 0.0


def test_lockstep_starts_once_a_tendon_node_and_the_awaited_nodes_are_connected() -> None:
    """The lockstep plant's first sample waits for nodes that each publish a cable's command
    and subscribe to its anchorage (command publishers beside another node's anchorage
    subscriptions are no tendons), and for the startup_wait_for node on every sample topic;
    each condition alone holds the start, and the awaited node gets sample 0 of every topic."""
    from rosgraph_msgs.msg import Clock

    from bridge_msgs.msg import WindState
    from bridge_plant.plant_node import CLOCK_TOPIC, WIND_TOPIC

    proc = start_plant(
        "preset:=flexible", "rate_hz:=100.0", "duration_s:=0.2", "startup_wait_s:=30.0",
        "command_timeout_s:=5.0", "startup_wait_for:=late_witness",
    )  # fmt: skip
    context = rclpy.Context()
    rclpy.init(context=context)
    kinds = {anchorage_topic(c): AnchorageState for c in CABLES}
    kinds.update({DECK_TOPIC: DeckState, WIND_TOPIC: WindState, CLOCK_TOPIC: Clock})
    seen: dict[str, list[int]] = {t: [] for t in kinds}
    executor = SingleThreadedExecutor(context=context)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and proc.poll() is None:
            executor.spin_once(timeout_sec=0.05)

    def stamps_of(topic: str):  # the callback that keeps a topic's sample stamps
        def on(m) -> None:
            seen[topic].append(time_ns(m.clock if topic == CLOCK_TOPIC else m.header.stamp))

        return on

    def witness(record: bool):
        node = rclpy.create_node("late_witness", context=context)
        for topic in kinds:
            on = stamps_of(topic) if record else lambda m: None
            node.create_subscription(kinds[topic], topic, on, GRAPH_QOS)
        executor.add_node(node)
        return node

    try:
        watcher = rclpy.create_node("anchorage_watcher", context=context)
        tendons = rclpy.create_node("fake_tendons", context=context)
        for n in (watcher, tendons):
            executor.add_node(n)
        early: list[AnchorageState] = []  # what the watcher got: the plant has started
        for c in CABLES:
            watcher.create_subscription(AnchorageState, anchorage_topic(c), early.append, 10)
        pubs = {c: tendons.create_publisher(TendonCommand, command_topic(c), COMMAND_QOS)
                for c in CABLES}  # fmt: skip
        first = witness(record=False)
        deadline = time.monotonic() + 60.0
        while watcher.count_publishers(anchorage_topic(CABLES[0])) == 0:  # the plant is up
            assert time.monotonic() < deadline and proc.poll() is None, "no plant"
            executor.spin_once(timeout_sec=0.05)
        spin(2.0)  # the awaited node is there, the tendons only in part: no start
        assert proc.poll() is None and not early
        executor.remove_node(first)
        first.destroy_node()
        spin(1.0)
        answer_every_sample(tendons, pubs)
        spin(2.0)  # the tendons are there, the awaited node is gone: no start
        assert proc.poll() is None and not early
        witness(record=True)
        spin(60.0)
        for _ in range(20):
            executor.spin_once(timeout_sec=0.01)
    finally:
        rclpy.shutdown(context=context)
        out, err = stop(proc)
    assert proc.returncode == 0, err
    assert "starting without" not in err and "no command" not in err, err
    for topic, stamps in seen.items():
        assert stamps[:2] == [0, sample_stamp_ns(1, 100.0)] and len(stamps) == 21, topic


def test_lockstep_waits_until_the_recorder_has_matched_every_tendons_commands() -> None:
    """With the recorder in startup_wait_for, the first sample also waits until the recorder
    reports (contract.RECORDER_MATCHED_TOPIC) that its subscriptions are matched with the
    command writer of every tendon the plant found: commands a tendon publishes before the
    recorder has discovered it never reach the bag."""
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from bridge_graph.contract import RECORDER_MATCHED_TOPIC, RECORDER_NODE
    from bridge_graph.qos import READINESS_REPORT_QOS
    from bridge_msgs.msg import WindState
    from bridge_plant.plant_node import CLOCK_TOPIC, WIND_TOPIC

    beside = Beside(start_plant(
        "preset:=flexible", "rate_hz:=100.0", "duration_s:=0.2", "startup_wait_s:=30.0",
        "command_timeout_s:=5.0", f"startup_wait_for:={RECORDER_NODE}",
    ))  # fmt: skip
    try:
        recorder = beside.node(RECORDER_NODE)
        decks: list[DeckState] = []
        kinds = {anchorage_topic(c): AnchorageState for c in CABLES}
        kinds.update({WIND_TOPIC: WindState, CLOCK_TOPIC: Clock})
        for topic, kind in kinds.items():
            recorder.create_subscription(kind, topic, lambda m: None, GRAPH_QOS)
        recorder.create_subscription(DeckState, DECK_TOPIC, decks.append, GRAPH_QOS)
        matched = recorder.create_publisher(String, RECORDER_MATCHED_TOPIC, READINESS_REPORT_QOS)
        stand_in_tendons(beside)
        matched.publish(String(data=",".join(CABLES[:-1])))
        beside.spin(3.0)  # every node is there, but one tendon's commands are not matched
        assert beside.proc.poll() is None and not decks
        matched.publish(String(data=",".join(CABLES)))
        beside.spin(60.0)
        beside.drain()
    finally:
        out, err = beside.close()
    assert beside.proc.returncode == 0, err
    assert "starting before" not in err and "starting without" not in err, err
    assert len(decks) == 21 and time_ns(decks[0].header.stamp) == 0


def supervisor_beside(beside: Beside):
    """A stand-in supervisor node (`supervisor`) and its publisher of the tendons it reaches
    (contract.SUPERVISOR_REACHABLE_TOPIC)."""
    from std_msgs.msg import String

    from bridge_graph.contract import SUPERVISOR_REACHABLE_TOPIC
    from bridge_graph.qos import READINESS_REPORT_QOS

    supervisor = beside.node("supervisor")
    return supervisor, supervisor.create_publisher(
        String, SUPERVISOR_REACHABLE_TOPIC, READINESS_REPORT_QOS
    )


def test_lockstep_waits_until_the_supervisor_reaches_every_tendon() -> None:
    """With a tendon supervisor in startup_wait_for, the first sample waits until it reports
    (contract.SUPERVISOR_REACHABLE_TOPIC) that it reaches the lifecycle services of every node
    on the command topics: a storm from the start would otherwise switch the tendons only at
    the supervisor's next check, at a sample that depends on service discovery."""
    from std_msgs.msg import String

    beside = Beside(start_plant(
        "preset:=flexible", "rate_hz:=100.0", "duration_s:=0.2", "startup_wait_s:=30.0",
        "command_timeout_s:=5.0", "startup_wait_for:=supervisor",
    ))  # fmt: skip
    try:
        supervisor, reached = supervisor_beside(beside)
        decks: list[DeckState] = []
        supervisor.create_subscription(DeckState, DECK_TOPIC, decks.append, GRAPH_QOS)
        stand_in_tendons(beside)
        reached.publish(String(data="/tendon_a_left,/tendon_a_right"))
        beside.spin(3.0)  # the tendons are there, but the supervisor reaches other nodes
        assert beside.proc.poll() is None and not decks
        reached.publish(String(data="/fake_tendons"))
        beside.spin(60.0)
        beside.drain()
    finally:
        out, err = beside.close()
    assert beside.proc.returncode == 0, err
    assert "starting without" not in err, err
    assert len(decks) == 21 and time_ns(decks[0].header.stamp) == 0


def test_lockstep_says_which_supervisor_it_started_without() -> None:
    """A supervisor that never reaches the tendons: the plant starts after startup_wait_s and
    says what the supervisor lacked (startup_wait_s long enough for the plant to discover this
    process's nodes on a loaded machine: 2 s was not, once)."""
    from std_msgs.msg import String

    beside = Beside(start_plant(
        "preset:=flexible", "rate_hz:=100.0", "duration_s:=0.05", "startup_wait_s:=8.0",
        "command_timeout_s:=5.0", "startup_wait_for:=supervisor",
    ))  # fmt: skip
    try:
        supervisor_beside(beside)[1].publish(String(data=""))
        stand_in_tendons(beside)
        beside.spin(60.0)
    finally:
        out, err = beside.close()
    assert beside.proc.returncode == 0, err
    said = "starting without supervisor (not reaching the lifecycle services of /fake_tendons)"
    assert said in err, err


def test_flutter_is_detected_and_the_plant_stops_cleanly() -> None:
    """Flexible bridge at 60 m/s without control is above its flutter speed (46 m/s). The plant
    waits for the watcher on every sample topic (a free-running plant diverges within seconds:
    started at once, it once diverged before the watcher had matched its deck topic) and, for
    5 s, for tendons that never come."""
    from rosgraph_msgs.msg import Clock

    from bridge_graph.contract import CLOCK_TOPIC, WIND_TOPIC
    from bridge_msgs.msg import WindState

    context = rclpy.Context()
    rclpy.init(context=context)
    values: list[float] = []
    proc = None
    try:
        node = rclpy.create_node("watch_flutter", context=context)
        node.create_subscription(
            DeckState,
            DECK_TOPIC,
            lambda m: values.extend([m.z_left_m, m.z_right_m, m.z_left_velocity_mps]),
            GRAPH_QOS,
        )
        for kind, topic in (
            *((AnchorageState, anchorage_topic(c)) for c in CABLES),
            (WindState, WIND_TOPIC),
            (Clock, CLOCK_TOPIC),
        ):
            node.create_subscription(kind, topic, lambda _m: None, GRAPH_QOS)
        proc = start_plant(
            "preset:=flexible",
            "wind_mps:=60.0",
            "duration_s:=3000.0",
            "startup_wait_s:=5.0",  # for tendons, which never come: it then starts
            "startup_wait_for:=watch_flutter",
        )
        spin_while_running(node, context, proc, 240)
    finally:
        rclpy.shutdown(context=context)
        if proc is not None:
            out, err = stop(proc)
    assert proc is not None and proc.returncode == 3, err
    assert "diverged (flutter)" in err and "60.00 m/s" in err
    assert "starting without" not in err, err
    assert values and all(math.isfinite(v) for v in values)


def test_realtime_command_age_record_stays_bounded() -> None:
    """A realtime plant keeps the command ages of the last LATENCY_WINDOW_S only (it kept every
    one: 32 bytes a command, about 18 KiB/s of resident memory at 100 Hz in the soak, and a
    percentile over the whole run each second); the maximum stays the run's."""
    from bridge_plant.command_age import bin_index
    from bridge_plant.plant_node import LATENCY_WINDOW_S
    from bridge_plant.plant_status import plant_status

    with plant_in_process({"clock_mode": "realtime", "rate_hz": 100.0}) as node:
        window = round(len(CABLES) * 100.0 * LATENCY_WINDOW_S)
        samples = window // len(CABLES) + 250
        for k in range(samples):
            stamp = sample_stamp_ns(k, 100.0)
            # the first sample's commands are 5 s old: the run's largest age
            node.published_at.append((stamp, time.monotonic() - (5.0 if k == 0 else 0.0)))
            for cable in CABLES:
                cmd = TendonCommand(cable_id=cable, mode=TendonCommand.MODE_ACTIVE)
                cmd.header.stamp.sec, cmd.header.stamp.nanosec = divmod(stamp, NS_PER_S)
                node._on_command(cable, cmd)
        assert node.latency_count == len(CABLES) * samples
        assert len(node.latency_s) == window and node.latency_s.maxlen == window
        assert node.latency_max_s >= 5.0 > max(node.latency_s)
        values = plant_status(
            node.plant, "realtime", latency_s=node.latency_s, latency_max_s=node.latency_max_s
        ).values
        assert float(values["command_age_max_ms"]) >= 5000.0
        assert float(values["command_age_p99_ms"]) < 1000.0
        # the histogram counts every age since start, the 5 s ones too
        hist = node.age_histogram
        assert hist.total == node.latency_count
        assert sum(hist.counts[bin_index(5000.0) :]) >= len(CABLES)


def test_stale_commands_are_refused_at_the_ram_and_counted_on_diagnostics() -> None:
    """The plant's latest sample is t = 5 s (sample 500 at 100 Hz): a command answering
    t = 1 s (as a backlog after a partition delivers it) is 4 s old on the plant's own sample
    clock, beyond ram_max_command_age_s (0.05 s here): its ram refuses it and goes to its safe
    state, /diagnostics counts it (stale_commands_<c>) and names its age; an answer to the
    latest sample passes on another cable."""
    params = {"clock_mode": "realtime", "rate_hz": 100.0, "ram_max_command_age_s": 0.05}
    with plant_in_process(params) as node:
        assert node.config.ram_limits.max_command_age_s == 0.05
        node.stamp_ns = sample_stamp_ns(500, node.config.rate_hz)

        def command(cable: str, k: int) -> TendonCommand:
            cmd = TendonCommand(cable_id=cable, mode=TendonCommand.MODE_ACTIVE)
            stamp = sample_stamp_ns(k, node.config.rate_hz)
            cmd.header.stamp.sec, cmd.header.stamp.nanosec = divmod(stamp, NS_PER_S)
            return cmd

        node._on_command("a_left", command("a_left", 100))
        node._on_command("b_left", command("b_left", 500))
        sent: list[DiagnosticArray] = []
        node.pub_diag.publish = sent.append  # type: ignore[method-assign]
        node.publish_diagnostics(force=True)
    (status,) = sent[0].status
    values = {kv.key: kv.value for kv in status.values}
    assert values["stale_commands_a_left"] == "1" and values["stale_commands_b_left"] == "0"
    assert values["rejected_commands_a_left"] == "0" and values["ram_guard_a_left"] == "hold"
    assert values["ram_guard_b_left"] == "follow"
    assert status.level == DiagnosticStatus.ERROR
    assert "ram a_left hold: a stale command" in status.message and "4.000 s" in status.message


def test_realtime_mode_steps_on_the_wall_clock_and_measures_command_age() -> None:
    """realtime at 100 Hz for 5 s with one answering tendon: the samples arrive at the wall
    clock's pace, to the end of the run, and the plant reports the sensor-to-ram latency
    (command age) on /diagnostics. Without startup_wait_for the plant does not wait for
    subscribers in realtime mode, so the first samples may go before discovery ends; the run
    outlasts a missed first announcement (Fast DDS announces a participant again about 3 s
    later). The tendon leaves some samples unanswered: the plant counts those commands as
    lost."""

    proc = start_plant(
        "preset:=flexible",
        "clock_mode:=realtime",
        "rate_hz:=100.0",
        "duration_s:=5.0",
        "wind_mps:=30.0",
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    stamps: list[int] = []
    answered: list[int] = []  # sample numbers answered
    arrivals: list[float] = []
    diag: dict[str, str] = {}
    try:
        node = rclpy.create_node("fake_realtime_tendon", context=context)
        pub = node.create_publisher(TendonCommand, command_topic("a_left"), COMMAND_QOS)

        def answer(msg: AnchorageState) -> None:
            arrivals.append(time.monotonic())
            stamps.append(time_ns(msg.header.stamp))
            k = round(stamps[-1] * 1e-7)
            if 100 <= k < 400 and k % 10 == 5:
                return  # a command lost on its way: the plant counts it
            answered.append(k)
            cmd = TendonCommand(cable_id="a_left", mode=TendonCommand.MODE_ACTIVE)
            cmd.header.stamp = msg.header.stamp
            pub.publish(cmd)

        def on_diag(msg: DiagnosticArray) -> None:
            for st in msg.status:
                if st.name.startswith("bridge_plant"):
                    diag.update({kv.key: kv.value for kv in st.values})

        node.create_subscription(AnchorageState, anchorage_topic("a_left"), answer, GRAPH_QOS)
        node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on_diag, 50)
        spin_while_running(node, context, proc, 60, period_s=0.01, drain=50)
    finally:
        rclpy.shutdown(context=context)
        out, err = stop(proc)
    assert proc.returncode == 0, err
    assert 20 <= len(stamps) <= 502, len(stamps)
    assert stamps == sorted(stamps) and stamps[-1] >= 4_900_000_000, stamps[-1]
    # the wall clock paces it, not the tendon (lockstep would run as fast as the answers come)
    pace = stamp_to_s(stamps[-1] - stamps[0]) / (arrivals[-1] - arrivals[0])
    assert 0.7 < pace < 1.3, pace
    assert float(diag["command_age_p50_ms"]) > 0.0
    assert float(diag["command_age_max_ms"]) >= float(diag["command_age_p99_ms"])
    hist = parse_histogram(diag)
    assert hist is not None and hist.sum() > 0
    assert diag["missed_steps"].isdigit()  # reported (a count; its size is the benchmark's)
    # the plant counts the unanswered samples as commands lost (up to 4.5 s, the last skip)
    early = [k for k in answered if k < 450]
    assert int(diag["commands_lost_a_left"]) == early[-1] - early[0] + 1 - len(early) > 0


def test_realtime_waits_for_its_startup_wait_for_nodes_then_ticks_from_sample_0() -> None:
    """A realtime plant that names nodes in startup_wait_for publishes nothing until each of
    them subscribes to every sample topic, then ticks from sample 0 (its start-up's
    discovery is over before the ticks are due); the tendons are not waited for."""
    from rosgraph_msgs.msg import Clock

    from bridge_graph.contract import CLOCK_TOPIC, WIND_TOPIC
    from bridge_msgs.msg import WindState

    proc = start_plant(
        "preset:=flexible", "clock_mode:=realtime", "rate_hz:=100.0", "duration_s:=2.0",
        "wind_mps:=30.0", "startup_wait_for:=watcher", "startup_wait_s:=60.0",
    )  # fmt: skip
    beside = Beside(proc)
    stamps: list[int] = []
    try:
        probe = beside.node("probe")
        probe.create_subscription(
            AnchorageState, anchorage_topic("a_left"),
            lambda m: stamps.append(time_ns(m.header.stamp)), GRAPH_QOS,
        )  # fmt: skip
        beside.spin(4.0)  # the plant is up (its first log line comes within about 2 s)
        assert proc.poll() is None and stamps == []  # waiting, not ticking
        watcher = beside.node("watcher")
        topics: list[tuple[Any, str]] = [(AnchorageState, anchorage_topic(c)) for c in CABLES]
        topics += [(DeckState, DECK_TOPIC), (WindState, WIND_TOPIC), (Clock, CLOCK_TOPIC)]
        for msg_type, topic in topics:
            watcher.create_subscription(msg_type, topic, lambda m: None, GRAPH_QOS)
        beside.spin(60.0)
        beside.drain()
    finally:
        out, err = beside.close()
    assert proc.returncode == 0, err
    assert stamps and stamps[0] == 0, stamps[:3]  # sample 0, once the watcher was there
    assert len(stamps) >= 150, len(stamps)  # then the whole run (201 samples)
    assert "starting without" not in err + out


def test_realtime_starts_without_an_awaited_node_after_startup_wait_s() -> None:
    proc = start_plant(
        "preset:=flexible", "clock_mode:=realtime", "rate_hz:=100.0", "duration_s:=1.0",
        "wind_mps:=30.0", "startup_wait_for:=nobody", "startup_wait_s:=1.0",
    )  # fmt: skip
    try:
        proc.wait(timeout=60)
    finally:
        out, err = stop(proc)
    assert proc.returncode == 0, err
    assert "starting without nobody (not found in the graph) (startup_wait_for) after 1 s" in (
        out + err
    )


def test_lockstep_waits_for_a_recorder_that_reports_its_progress() -> None:
    """A lockstep plant runs at most recorder_max_lag_samples ahead of the deck sample that a
    recorder reports written (contract.RECORDER_PROGRESS_TOPIC), but for one sample at each
    RECORDER_KEEPALIVE_S of waiting (the tendons' liveliness); one that stops reporting holds
    it for command_timeout_s, then the run goes on to its end, with the timeout on
    /diagnostics (WARN)."""
    from std_msgs.msg import Header

    from bridge_graph.contract import RECORDER_PROGRESS_TOPIC, sample_index, split_stamp
    from bridge_graph.qos import RECORDER_PROGRESS_QOS
    from bridge_plant.plant_node import RECORDER_KEEPALIVE_S

    rate, lag, timeout = 100.0, 5, 4.0
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("fake_recorder", context=context)
    deck: list[tuple[float, int]] = []  # (wall s, sample index) as received
    node.create_subscription(
        DeckState, DECK_TOPIC,
        lambda m: deck.append((time.monotonic(), sample_index(time_ns(m.header.stamp), rate))),
        GRAPH_QOS,
    )  # fmt: skip
    statuses: list[DiagnosticStatus] = []
    node.create_subscription(
        DiagnosticArray, DIAGNOSTICS_TOPIC,
        lambda m: statuses.extend(s for s in m.status if s.name.startswith("bridge_plant")), 10,
    )  # fmt: skip
    progress = node.create_publisher(Header, RECORDER_PROGRESS_TOPIC, RECORDER_PROGRESS_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and proc.poll() is None:
            executor.spin_once(timeout_sec=0.01)

    def report(k: int) -> float:
        msg = Header()
        msg.stamp.sec, msg.stamp.nanosec = split_stamp(sample_stamp_ns(k, rate))
        progress.publish(msg)
        return time.monotonic()

    def newest_by(t: float) -> int:
        return max(k for at, k in deck if at <= t)

    proc = start_plant(
        "preset:=flexible", f"rate_hz:={rate}", "duration_s:=1.0", "startup_wait_s:=3.0",
        f"command_timeout_s:={timeout}", "startup_wait_for:=fake_recorder",
        f"recorder_max_lag_samples:={lag}",
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60.0
        while not deck:  # the plant is up and has waited for its tendons (there are none)
            assert time.monotonic() < deadline and proc.poll() is None, "no sample"
            executor.spin_once(timeout_sec=0.05)
        first = deck[0][0]
        spin(1.0)
        reported = report(20)
        spin(1.0)
        spin(2 * timeout)  # no more reports: the plant waits command_timeout_s, then goes on
        for _ in range(20):
            executor.spin_once(timeout_sec=0.01)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        out, err = stop(proc)
    assert proc.returncode == 0, err
    keepalives = 1.0 / RECORDER_KEEPALIVE_S + 1  # the most in 1 s of waiting
    # nothing written yet: samples 0 .. lag-1, then one a keepalive
    assert lag - 1 <= newest_by(first + 0.9) <= lag - 1 + keepalives, deck[:12]
    assert 20 + lag <= newest_by(reported + 0.9) <= 20 + lag + keepalives, deck
    assert [k for _, k in deck] == list(range(len(deck))) and deck[-1][1] == round(rate), deck
    assert f"the recorder wrote nothing new for {timeout:g} s" in err, err
    last = {kv.key: kv.value for kv in statuses[-1].values}
    assert statuses[-1].level == DiagnosticStatus.WARN, statuses[-1].message
    assert "recorder did not keep up 1 times" in statuses[-1].message
    assert last["recorder_timeouts"] == "1" and int(last["recorder_keepalives"]) >= 5, last


def test_a_second_publisher_on_a_rams_command_topic_trips_its_guard_by_name() -> None:
    """The plant counts each ram's command publishers from the graph at most every
    PUBLISHERS_RECOUNT_S (not for every sample): a second publisher is counted within that long
    and trips the ram's guard, which names it; the other rams follow on; once it is gone the
    count is back to one."""
    from bridge_plant.ram_guard import GuardMode

    with plant_in_process({"clock_mode": "lockstep", "rate_hz": 100.0}) as node:
        other = rclpy.create_node("second_commander", context=node.context)
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        executor.add_node(other)

        def counted(n: int, timeout_s: float = 10.0) -> bool:
            """Spin until the plant's count of a_left's publishers is n."""
            end = time.monotonic() + timeout_s
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.01)
                node.count_command_publishers()
                if node.command_publishers["a_left"] == n:
                    return True
            return False

        try:
            topic = node.command_topic["a_left"]
            other.create_publisher(TendonCommand, topic, COMMAND_QOS)
            assert counted(1)
            node.guard_rams()
            assert node.guard["a_left"].mode is GuardMode.FOLLOW
            second = other.create_publisher(TendonCommand, topic, COMMAND_QOS)
            assert counted(2)
            node.guard_rams()
            guard = node.guard["a_left"]
            assert guard.mode is not GuardMode.FOLLOW
            assert "2 publishers" in guard.reason and "second_commander" in guard.reason
            assert all(node.guard[c].mode is GuardMode.FOLLOW for c in CABLES[1:])
            other.destroy_publisher(second)
            assert counted(1)
        finally:
            executor.shutdown()
            other.destroy_node()


def test_without_the_lease_the_plant_takes_commands_that_offer_none() -> None:
    """command_lease false (a node group's plant, beside its tendons): a command publisher
    without a liveliness lease connects; with the lease (the default) the same publisher is
    refused as incompatible and counted."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    no_lease = QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
    )
    seen = {}
    for lease in (False, True):
        with plant_in_process({"clock_mode": "lockstep", "command_lease": lease}) as node:
            other = rclpy.create_node("no_lease_commander", context=node.context)
            executor = SingleThreadedExecutor(context=node.context)
            executor.add_node(node)
            executor.add_node(other)
            try:
                pub = other.create_publisher(TendonCommand, node.command_topic["a_left"], no_lease)
                end = time.monotonic() + 10.0
                while time.monotonic() < end:
                    executor.spin_once(timeout_sec=0.02)
                    if pub.get_subscription_count() or node.incompatible["a_left"]:
                        break
                for _ in range(20):  # an incompatible event may trail the match
                    executor.spin_once(timeout_sec=0.01)
                seen[lease] = (pub.get_subscription_count(), node.incompatible["a_left"])
            finally:
                executor.shutdown()
                other.destroy_node()
    assert seen[False] == (1, 0)
    assert seen[True][0] == 0 and seen[True][1] > 0
