"""Tendon and supervisor nodes, launch-free: explicit Context, nodes and executor per test,
spun in a thread, torn down in order. Needs the built workspace (source ros_ws/activate)."""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections.abc import Callable

import pytest

pytestmark = pytest.mark.ros
# No skipping: without the built workspace these imports fail, and so does the run.
import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.lifecycle import TransitionCallbackReturn  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

import bridge_msgs.msg as bridge_msgs_msg  # noqa: E402
from bridge_controller.params import config_from_params  # noqa: E402
from bridge_controller.supervisor_node import SupervisorNode  # noqa: E402
from bridge_controller.tendon import Mode, TendonController  # noqa: E402
from bridge_controller.tendon_node import TendonNode  # noqa: E402
from bridge_graph.contract import (  # noqa: E402
    CLOCK_TOPIC,
    DIAGNOSTICS_TOPIC,
    split_stamp,
    time_ns,
    time_s,
)

AnchorageState = bridge_msgs_msg.AnchorageState
TendonCommand = bridge_msgs_msg.TendonCommand
WindState = bridge_msgs_msg.WindState
_ids = itertools.count()


class Ros:
    """One context, one executor spun in a daemon thread, nodes destroyed in reverse order."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.02)

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def helper(self):
        return self.add(rclpy.create_node(f"test_helper_{next(_ids)}", context=self.context))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for node in reversed(self.nodes):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def ros():
    r = Ros()
    yield r
    r.close()


def wait_for(pred: Callable[[], bool], timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def tendon(ros: Ros, **params) -> tuple[TendonNode, str, str]:
    """A configured tendon node on private topics; returns (node, input, output topic)."""
    n = next(_ids)
    topics = {"input_topic": f"/t{n}/anchorage", "command_topic": f"/t{n}/command"}
    values = {"cable": "a_left", "watchdog_timeout_s": 5.0, **topics, **params}
    overrides = [Parameter(k, value=v) for k, v in values.items()]
    node = ros.add(
        TendonNode(f"tendon_test_{n}", context=ros.context, parameter_overrides=overrides)
    )
    return node, topics["input_topic"], topics["command_topic"]


def sample(t_ns: int, z: float, v: float, a: float, tension: float = math.nan):
    m = AnchorageState()
    m.header.stamp.sec, m.header.stamp.nanosec = split_stamp(t_ns)
    m.cable_id = "a_left"
    m.displacement_m, m.velocity_mps, m.acceleration_mps2 = z, v, a
    m.stay_tension_n = tension
    return m


def lockstep(ros: Ros, in_topic: str, out_topic: str, msgs: list, qos=None) -> list:
    """Publish each sample and wait for the command answering its stamp (like the plant)."""
    h = ros.helper()
    got: list = []
    h.create_subscription(TendonCommand, out_topic, got.append, 1000)
    pub = h.create_publisher(AnchorageState, in_topic, qos or 1000)
    assert wait_for(
        lambda: (
            pub.get_subscription_count() > 0 and len(h.get_publishers_info_by_topic(out_topic)) > 0
        )
    )
    time.sleep(0.2)
    answers = []
    for m in msgs:
        pub.publish(m)
        stamp = (m.header.stamp.sec, m.header.stamp.nanosec)
        assert wait_for(
            lambda s=stamp: any((c.header.stamp.sec, c.header.stamp.nanosec) == s for c in got), 5.0
        )
        answers.append(
            next(c for c in got if (c.header.stamp.sec, c.header.stamp.nanosec) == stamp)
        )
    return answers


def test_tendon_node_answers_every_stamp_like_the_plain_controller(ros: Ros) -> None:
    node, tin, tout = tendon(ros, sensor="acceleration", eps=0.3, tau=5.0)
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    msgs = [
        sample(
            100_000_000_000 + k * 5_000_000,
            0.01 * math.sin(k / 7),
            0.0,
            math.sin(k / 5),
            2.772e6 + 1e4 * math.cos(k / 3),
        )
        for k in range(60)
    ]
    answers = lockstep(ros, tin, tout, msgs)
    ref = TendonController(
        config_from_params(
            {"sensor": "acceleration", "eps": 0.3, "tau": 5.0, "watchdog_timeout_s": 5.0}
        )
    )
    ref.activate()
    for m, c in zip(msgs, answers, strict=True):
        t = time_s(m.header.stamp)
        r = ref.update(t, m.displacement_m, m.velocity_mps, m.acceleration_mps2, m.stay_tension_n)
        assert (c.ram_displacement_m, c.ram_velocity_mps, c.mode) == (
            r.ram_displacement_m,
            r.ram_velocity_mps,
            int(r.mode),
        )
        assert c.cable_id == "a_left" and c.header.frame_id == "tendon_a_left"
    assert any(c.ram_displacement_m != 0.0 for c in answers)


def test_inactive_node_answers_with_neutral_ram(ros: Ros) -> None:
    node, tin, tout = tendon(ros, sensor="velocity", eps=0.5, tau=1.0)
    node.trigger_configure()
    msgs = [sample(1_000_000_000 + k * 10_000_000, 0.0, 0.3, 0.0) for k in range(10)]
    answers = lockstep(ros, tin, tout, msgs)
    assert all(
        c.mode == TendonCommand.MODE_INACTIVE and c.ram_displacement_m == 0.0 for c in answers
    )


def test_parameters_validated_at_start_and_on_change(ros: Ros) -> None:
    bad, _, _ = tendon(ros, sensor="displacement", eps=1.0, tau=15.0)  # eq 135: tau <= 0
    assert bad.trigger_configure() == TransitionCallbackReturn.FAILURE
    assert bad.controller is None
    node, _, _ = tendon(ros, sensor="acceleration", eps=0.1, tau=10.0)
    node.trigger_configure()
    res = node.set_parameters([Parameter("tau", value=-2.0)])[0]
    assert not res.successful and "eq 135" in res.reason
    res = node.set_parameters([Parameter("eps", value=-0.5)])[0]  # descriptor range
    assert not res.successful
    res = node.set_parameters([Parameter("sensor", value="velocity")])[0]  # read-only
    assert not res.successful
    res = node.set_parameters(
        [
            Parameter("gain_form", value="direct"),
            Parameter("r1_per_s", value=2.0),
            Parameter("r0", value=0.25),
        ]
    )
    assert all(r.successful for r in res)
    assert node.controller.gains == (2.0, 0.25)
    assert node.set_parameters([Parameter("stroke_m", value=0.1)])[0].successful
    assert node.controller.limits.stroke_m == 0.1


def test_imu_input_axis_and_sign(ros: Ros) -> None:
    node, tin, tout = tendon(
        ros, input_type="imu", imu_axis="x", imu_sign=-1.0, sensor="acceleration", eps=0.3, tau=5.0
    )
    node.trigger_configure()
    node.trigger_activate()
    h = ros.helper()
    got: list = []
    h.create_subscription(TendonCommand, tout, got.append, 100)
    pub = h.create_publisher(Imu, tin, 100)
    assert wait_for(lambda: pub.get_subscription_count() > 0)
    time.sleep(0.2)
    ref = TendonController(config_from_params({"sensor": "acceleration", "eps": 0.3, "tau": 5.0}))
    ref.activate()
    expected = []
    for k in range(20):
        m = Imu()
        m.header.stamp.sec, m.header.stamp.nanosec = 5, k * 10_000_000
        m.linear_acceleration.x = 0.5 + 0.1 * k  # x points DOWN: the deck accelerates down
        m.linear_acceleration.z = 99.0  # ignored
        pub.publish(m)
        expected.append(ref.update(5 + k * 0.01, None, None, -(0.5 + 0.1 * k)))
        assert wait_for(lambda n=k + 1: len(got) >= n, 5.0)
    assert [c.ram_displacement_m for c in got] == [e.ram_displacement_m for e in expected]
    assert got[-1].ram_displacement_m > 0.0  # downward (nu'' > 0), tau > 0: more tension


def test_best_effort_input_and_watchdog_on_diagnostics(ros: Ros) -> None:
    node, tin, tout = tendon(
        ros,
        input_qos="best_effort",
        watchdog_timeout_s=0.3,
        watchdog_period_s=0.05,
        diagnostics_period_s=0.1,
    )
    node.trigger_configure()
    node.trigger_activate()
    h = ros.helper()
    diags: list = []
    cmds: list = []
    h.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, diags.append, 100)
    h.create_subscription(TendonCommand, tout, cmds.append, 100)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    pub = h.create_publisher(AnchorageState, tin, qos)
    assert wait_for(lambda: pub.get_subscription_count() > 0)
    time.sleep(0.2)
    for k in range(10):
        pub.publish(sample(k * 10_000_000, 0.0, 0.0, 1.0))
        time.sleep(0.01)
    assert wait_for(lambda: any(c.mode == TendonCommand.MODE_ACTIVE for c in cmds))
    # the sensor goes silent: FAULT on the command topic and on /diagnostics

    def faulted() -> bool:
        return any(
            s.level == DiagnosticStatus.ERROR and node.get_name() in s.name
            for d in diags
            for s in d.status
        )

    assert wait_for(faulted, 5.0)
    assert node.controller.mode == Mode.FAULT
    assert any(c.mode == TendonCommand.MODE_FAULT for c in cmds)
    # valid data again: recovery
    for k in range(10):
        pub.publish(sample(1_000_000_000 + k * 10_000_000, 0.0, 0.0, 1.0))
        time.sleep(0.01)
    assert wait_for(lambda: node.controller.mode == Mode.ACTIVE, 5.0)


def test_supervisor_activates_on_wind_with_hysteresis_and_on_operator_call(ros: Ros) -> None:
    from std_srvs.srv import Trigger

    tendons = [tendon(ros, watchdog_timeout_s=100.0)[0] for _ in range(2)]
    names = [t.get_name() for t in tendons]
    n = next(_ids)
    sup = ros.add(
        SupervisorNode(
            f"sup_{n}",
            context=ros.context,
            parameter_overrides=[
                Parameter("tendon_nodes", value=names),
                Parameter("wind_topic", value=f"/w{n}"),
                Parameter("activate_above_mps", value=30.0),
                Parameter("deactivate_below_mps", value=25.0),
                Parameter("mean_window_s", value=0.0),
                Parameter("reconcile_period_s", value=0.1),
            ],
        )
    )
    h = ros.helper()
    pub = h.create_publisher(WindState, f"/w{n}", 10)
    # unconfigured tendons get configured, then stay inactive in light wind
    assert wait_for(lambda: all(t.controller is not None for t in tendons))

    def wind(t: int, u: float) -> None:
        m = WindState()
        m.header.stamp.sec = t
        m.mean_speed_mps = u
        pub.publish(m)

    assert wait_for(lambda: pub.get_subscription_count() > 0)
    wind(1, 20.0)
    time.sleep(0.3)
    assert not any(t.controller.active_requested for t in tendons)
    wind(2, 35.0)
    assert wait_for(lambda: all(t.controller.active_requested for t in tendons))
    wind(3, 27.0)  # between the thresholds: stays active
    time.sleep(0.3)
    assert all(t.controller.active_requested for t in tendons)
    wind(4, 20.0)
    assert wait_for(lambda: not any(t.controller.active_requested for t in tendons))
    # operator override through the service
    cli = h.create_client(Trigger, f"/sup_{n}/activate")
    assert cli.wait_for_service(timeout_sec=5.0)
    fut = cli.call_async(Trigger.Request())
    assert wait_for(fut.done) and fut.result().success
    assert wait_for(lambda: all(t.controller.active_requested for t in tendons))
    assert any("operator: on" in e for e in sup.transitions_log)
    # the supervisor's record catches up when the change_state answers arrive
    assert wait_for(lambda: sup.diagnostic_status().level == DiagnosticStatus.OK)
    assert "wanted active" in sup.diagnostic_status().message


def test_supervisor_reports_the_tendons_whose_lifecycle_services_it_reaches(ros: Ros) -> None:
    """Latched, on ~/tendons_reachable (what a lockstep plant waits for at start): a tendon
    that starts late is added when its services appear. On the wall clock: with use_sim_time
    and no /clock yet (a lockstep plant publishes its first /clock with the sample that waits
    for this report)."""
    from std_msgs.msg import String

    from bridge_graph.contract import supervisor_reachable_topic
    from bridge_graph.qos import READINESS_REPORT_QOS

    first = tendon(ros)[0].get_name()
    late = f"tendon_late_{next(_ids)}"
    n = next(_ids)
    ros.add(
        SupervisorNode(
            f"sup_{n}",
            context=ros.context,
            parameter_overrides=[
                Parameter("tendon_nodes", value=[first, late]),
                Parameter("wind_topic", value=f"/w{n}"),
                Parameter("reconcile_period_s", value=100.0),
                Parameter("use_sim_time", value=True),
            ],
        )
    )
    reports: list[str] = []
    ros.helper().create_subscription(
        String, supervisor_reachable_topic(f"sup_{n}"), lambda m: reports.append(m.data),
        READINESS_REPORT_QOS,
    )  # fmt: skip
    assert wait_for(lambda: bool(reports) and reports[-1] == f"/{first}"), reports
    params = [Parameter(k, value=v) for k, v in {"cable": "a_right", "input_topic": f"/t{n}/a",
              "command_topic": f"/t{n}/c", "watchdog_timeout_s": 5.0}.items()]  # fmt: skip
    ros.add(TendonNode(late, context=ros.context, parameter_overrides=params))
    assert wait_for(lambda: reports[-1] == f"/{first},/{late}"), reports


def test_use_sim_time_watchdog_follows_the_simulation_clock(ros: Ros) -> None:
    """With use_sim_time, a lockstep plant that pauses (clock frozen) does not trip the
    watchdog; silence while simulated time runs does."""
    from rosgraph_msgs.msg import Clock

    node, tin, tout = tendon(ros, watchdog_timeout_s=0.3, watchdog_period_s=0.05, use_sim_time=True)
    node.trigger_configure()
    h = ros.helper()
    clock = h.create_publisher(Clock, CLOCK_TOPIC, 10)

    def set_clock(t_ns: int) -> None:
        c = Clock()
        c.clock.sec, c.clock.nanosec = split_stamp(t_ns)
        clock.publish(c)

    assert wait_for(lambda: clock.get_subscription_count() > 0)
    set_clock(10_000_000_000)
    assert wait_for(lambda: node.get_clock().now().nanoseconds == 10_000_000_000)
    node.trigger_activate()
    msgs = [sample(10_000_000_000 + k * 5_000_000, 0.0, 0.0, 1.0) for k in range(20)]
    answers = lockstep(ros, tin, tout, msgs)
    assert answers[-1].mode == TendonCommand.MODE_ACTIVE
    time.sleep(1.0)  # wall time passes, simulated time does not
    assert node.controller.mode == Mode.ACTIVE
    set_clock(11_000_000_000)  # one simulated second of silence
    assert wait_for(lambda: node.controller.mode == Mode.FAULT, 5.0)


def test_on_stamps_the_samples_are_the_time_and_no_clock_is_taken(ros: Ros) -> None:
    """time_source stamps: no /clock subscription and no watchdog timer; a paused input (wall
    time passing, no sample) does not fault, a gap in the stamps longer than the watchdog's
    timeout does, on the sample after it; diagnostics and the law are stamped in graph time."""
    node, tin, tout = tendon(
        ros, watchdog_timeout_s=0.3, time_source="stamps", diagnostics_period_s=0.05
    )
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    topics = {t for t, _types in node.get_subscriber_names_and_types_by_node(
        node.get_name(), node.get_namespace())}  # fmt: skip
    assert CLOCK_TOPIC not in topics and tin in topics, topics
    assert node._tendon_timers == []  # neither the watchdog's nor the diagnostics'
    h = ros.helper()
    diags: list = []
    h.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, diags.append, 100)
    node.trigger_activate()
    msgs = [sample(10_000_000_000 + k * 5_000_000, 0.0, 0.0, 1.0) for k in range(20)]
    answers = lockstep(ros, tin, tout, msgs)
    assert answers[-1].mode == TendonCommand.MODE_ACTIVE
    # every 0.05 s of the stamps (0.095 s of them), stamped in graph time
    assert wait_for(lambda: any(time_s(d.header.stamp) >= 10.05 for d in diags))
    n_diags = len(diags)
    time.sleep(1.5)  # wall time passes: more than three timeouts and a diagnostics period
    assert node.controller.mode == Mode.ACTIVE
    assert len(diags) == n_diags  # the diagnostics come with the samples' time
    assert node._now() == time_s(msgs[-1].header.stamp)
    assert node.graph_clock.now(node._now()) == time_s(msgs[-1].header.stamp)
    late = sample(10_095_000_000 + 400_000_000, 0.0, 0.0, 1.0)  # 0.4 s after the last
    (answer,) = lockstep(ros, tin, tout, [late])
    assert node.controller.mode == Mode.FAULT
    assert answer.mode == TendonCommand.MODE_FAULT
    assert node.diagnostic_status().level == DiagnosticStatus.ERROR


def test_on_stamps_bad_samples_fault_in_stamp_time(ros: Ros) -> None:
    """time_source stamps: NaN samples whose stamps run past the watchdog's timeout fault the
    tendon, as silence on the node's clock would."""
    node, tin, tout = tendon(ros, watchdog_timeout_s=0.3, time_source="stamps")
    node.trigger_configure()
    node.trigger_activate()
    good = [sample(1_000_000_000 + k * 10_000_000, 0.0, 0.0, 1.0) for k in range(5)]
    bad = [sample(1_050_000_000 + k * 10_000_000, 0.0, 0.0, math.nan) for k in range(40)]
    answers = lockstep(ros, tin, tout, good + bad)
    modes = [a.mode for a in answers]
    assert modes[4] == TendonCommand.MODE_ACTIVE and modes[5] == TendonCommand.MODE_HOLD
    first_fault = modes.index(TendonCommand.MODE_FAULT)
    # the last good sample at 1.04 s; past 0.3 s of stamps without one: from 1.35 s on
    assert time_s(answers[first_fault].header.stamp) == pytest.approx(1.35, abs=0.011)


def test_on_stamps_with_use_sim_time_is_refused(ros: Ros) -> None:
    """time_source stamps with use_sim_time would take /clock anyway: configure says so."""
    node, _tin, _tout = tendon(ros, time_source="stamps", use_sim_time=True)
    assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
    assert "set use_sim_time false" in node.configure_error


def test_bad_samples_on_the_wire(ros: Ros) -> None:
    """NaN sample -> HOLD answer for its stamp; duplicate stamp -> no second answer; counted."""
    node, tin, tout = tendon(ros, sensor="velocity", eps=0.5, tau=1.0)
    node.trigger_configure()
    node.trigger_activate()
    good = [sample(2_000_000_000 + k * 10_000_000, 0.0, -0.1, 0.0) for k in range(5)]
    answers = lockstep(ros, tin, tout, good)
    assert answers[-1].mode == TendonCommand.MODE_ACTIVE
    nan = sample(2_050_000_000, 0.0, math.nan, 0.0)
    hold = lockstep(ros, tin, tout, [nan])[0]
    assert hold.mode == TendonCommand.MODE_HOLD and hold.ram_velocity_mps == 0.0
    assert hold.ram_displacement_m == answers[-1].ram_displacement_m
    h = ros.helper()
    got: list = []
    h.create_subscription(TendonCommand, tout, got.append, 100)
    pub = h.create_publisher(AnchorageState, tin, 100)
    assert wait_for(lambda: pub.get_subscription_count() > 0)
    time.sleep(0.2)
    pub.publish(good[-1])  # duplicate of an answered stamp
    pub.publish(sample(2_060_000_000, 0.0, -0.1, 0.0))
    assert wait_for(lambda: len(got) >= 1)
    time.sleep(0.2)
    assert [(c.header.stamp.nanosec, c.mode) for c in got] == [
        (60_000_000, TendonCommand.MODE_ACTIVE)
    ]
    c = node.controller.counters
    assert (c.nonfinite, c.duplicate) == (1, 1)
    values = {kv.key: kv.value for kv in node.diagnostic_status().values}
    assert values["rejected_duplicate"] == "1" and values["rejected_nonfinite"] == "1"


def test_dithered_commands_carry_the_dither_and_a_late_subscriber_gets_the_law(ros: Ros) -> None:
    """With the dither on, every ACTIVE command says how much of it is dither (as the plain
    controller computes it), and the law is latched: a subscriber created after the node was
    configured still receives it, with the gains and the dither settings."""
    from bridge_graph.qos import LAW_QOS

    dither = {
        "dither_bending_rms_m": 0.002,
        "dither_torsion_rms_m": 0.004,
        "dither_fade_s": 0.0,
        "dither_period_s": 50.0,
    }
    node, tin, tout = tendon(ros, sensor="acceleration", eps=0.3, tau=5.0, **dither)
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    laws: list = []
    h = ros.helper()
    h.create_subscription(
        bridge_msgs_msg.TendonLaw, tout.rsplit("/", 1)[0] + "/law", laws.append, LAW_QOS
    )
    assert wait_for(lambda: len(laws) == 1)
    law = laws[0]
    r1, r0 = node.controller.gains
    assert (law.sensor, law.r1_per_s, law.r0) == ("acceleration", r1, r0)
    assert (law.dither_bending_rms_m, law.dither_torsion_rms_m) == (0.002, 0.004)
    assert list(law.dither_torsion_band_hz) == [1.285, 1.449]
    msgs = [sample(100_000_000_000 + k * 10_000_000, 0.0, 0.0, 0.0) for k in range(40)]
    answers = lockstep(ros, tin, tout, msgs)
    ref = TendonController(
        config_from_params(
            {"sensor": "acceleration", "eps": 0.3, "tau": 5.0, "watchdog_timeout_s": 5.0, **dither}
        ),
        "a_left",
    )
    ref.activate()
    for m, c in zip(msgs, answers, strict=True):
        t = time_s(m.header.stamp)
        r = ref.update(t, 0.0, 0.0, 0.0, None)
        assert c.dither_m == r.dither_m
    assert max(abs(c.dither_m) for c in answers) > 1e-4


def test_a_burst_into_a_shallow_queue_is_counted_as_lost(ros: Ros) -> None:
    """10 000 samples sent at once into a 5-deep best-effort queue: most never reach the
    controller; the tendon counts them from the gaps in the stamps, and the count agrees with
    the samples its commands answered. (The watchdog is set long: on a loaded machine the
    stream can settle later than its 0.5 s default, and a FAULT status would replace the WARN
    that reports the loss. The input's rate is given, as a scenario derives it from the
    plant's: with input_rate_hz 0 the period is the smallest step seen, which under-counts
    while no one-period step has been seen; once in CI the count was 9149 against 9508 gaps.)"""
    node, tin, tout = tendon(
        ros, input_qos="best_effort", input_depth=5, diagnostics_period_s=0.1,
        watchdog_timeout_s=60.0, input_rate_hz=100.0,
    )  # fmt: skip
    node.trigger_configure()
    node.trigger_activate()
    h = ros.helper()
    diags: list = []
    cmds: list = []
    h.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, diags.append, 100)
    h.create_subscription(TendonCommand, tout, cmds.append, 20000)
    pub = h.create_publisher(AnchorageState, tin, qos_profile_sensor_data)
    assert wait_for(lambda: pub.get_subscription_count() > 0)
    time.sleep(0.2)
    for k in range(1, 10001):
        pub.publish(sample(k * 10_000_000, 0.0, 0.0, 1.0))

    def gaps_in_answers() -> int:
        answered = sorted(time_ns(c.header.stamp) // 10_000_000 for c in cmds)
        return answered[-1] - answered[0] + 1 - len(answered) if answered else -1

    # settled: the burst's last sample is answered (a keep-last queue always keeps the newest),
    # every accepted sample is answered, and the count agrees (before the last sample is in,
    # samples still on their way can make both counts agree for a moment and then grow)
    assert wait_for(
        lambda: (
            any(time_ns(c.header.stamp) == 10000 * 10_000_000 for c in cmds[-10:])
            and node.controller.counters.accepted == len(cmds) > 0
            and node.controller.counters.lost == gaps_in_answers()
        ),
        10.0,
    ), (node.controller.counters, gaps_in_answers())
    missing = gaps_in_answers()
    assert missing > 0, "the burst should overflow a 5-deep queue"
    assert node.controller.counters.lost == missing

    def reported() -> bool:
        return any(
            s.level == DiagnosticStatus.WARN
            and node.get_name() in s.name
            and f"{missing} input samples lost" in s.message
            and any(kv.key == "samples_lost" and kv.value == str(missing) for kv in s.values)
            for d in diags
            for s in d.status
        )

    assert wait_for(reported, 5.0)


def test_the_commands_offer_the_lease_unless_command_lease_is_false(ros: Ros) -> None:
    """The commands offer automatic liveliness with the contract's lease; command_lease false
    (a node group holding the plant and the tendons) offers none."""
    from rclpy.duration import Infinite
    from rclpy.qos import LivelinessPolicy

    from bridge_graph.contract import COMMAND_LEASE_S

    offered = {}
    for lease in (True, False):
        node, _, out = tendon(ros, command_lease=lease)
        node.trigger_configure()
        (info,) = node.get_publishers_info_by_topic(out)
        offered[lease] = (info.qos_profile.liveliness, info.qos_profile.liveliness_lease_duration)
    assert offered[True] == (LivelinessPolicy.AUTOMATIC, Duration(seconds=COMMAND_LEASE_S))
    assert offered[False][1] == Infinite
