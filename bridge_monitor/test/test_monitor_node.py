"""Monitor node adapter: messages in, MonitorStatus and /diagnostics out (needs ROS 2)."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from bridge_graph.contract import (  # noqa: E402  # noqa: E402
    CABLES,  # noqa: E402
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    MONITOR_STATUS_TOPIC,
    WATTS_PER_HP,
    s_to_stamp_ns,
    split_stamp,
)
from bridge_monitor.monitor_node import MonitorNode  # noqa: E402
from bridge_msgs.msg import AnchorageState, DeckState, MonitorStatus, TendonCommand, WindState

pytestmark = pytest.mark.ros


@pytest.fixture()
def ctx():
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    context = rclpy.context.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def _stamp(msg, t):
    msg.header.stamp.sec, msg.header.stamp.nanosec = split_stamp(s_to_stamp_ns(t))
    return msg


def _monitor(ctx, **extra: float) -> MonitorNode:
    """A monitor for 50 Hz samples, a 20 s window, no identification in the test's time."""
    values = {"window_s": 20.0, "deck_rate_hz": 50.0, "identify_period_s": 100.0, **extra}
    return MonitorNode(
        context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]
    )


def test_status_and_diagnostics_from_messages(ctx):
    node = _monitor(ctx, sigma_z_warn_m=0.05)
    probe = rclpy.create_node("probe", context=ctx)
    got_status, got_diag = [], []
    probe.create_subscription(MonitorStatus, MONITOR_STATUS_TOPIC, got_status.append, 10)
    probe.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, got_diag.append, 10)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(probe)
    try:
        zl = 0.1 * np.sin(np.arange(500) * 0.3)
        for k in range(500):
            t = (k + 1) / 50.0
            node._on_deck(_stamp(DeckState(z_left_m=zl[k], z_right_m=-zl[k]), t))
            node._on_wind(_stamp(WindState(mean_speed_mps=30.0, u_fluctuation_mps=1.0), t))
            for cab in CABLES:
                node._on_anchorage(
                    cab, _stamp(AnchorageState(cable_id=cab, stay_tension_n=2e6, slack=False), t)
                )
                node._on_command(
                    cab, _stamp(TendonCommand(cable_id=cab, ram_velocity_mps=-1e-3), t)
                )
        # rejected at run time: warn above error
        res = node.set_parameters([Parameter("sigma_z_warn_m", value=10.0)])
        assert not res[0].successful and "sigma_z" in res[0].reason
        # statuses are driven by the data: one per 1 s of stamps (the first deck sample only
        # starts the count), the last ones once the buffered samples are flushed
        assert node.statuses_published == 9  # 1.0 .. 9.0 s; 10.0 s is within the lag
        node.flush()
        assert node.statuses_published == 10
        for _ in range(50):
            node.publish_diagnostics()
            ex.spin_once(timeout_sec=0.1)
            if len(got_status) == 10 and got_diag:
                break
        assert len(got_status) == 10 and got_diag
        assert [(s.header.stamp.sec, s.header.stamp.nanosec) for s in got_status] == [
            (k, 0) for k in range(1, 11)
        ]
        st = got_status[-1]
        assert st.header.stamp.sec == 10
        assert st.mean_wind_mps == pytest.approx(31.0)
        assert st.sigma_z_left_m == pytest.approx(np.std(zl[-1000:]), rel=1e-6)
        assert st.total_mean_power_w == pytest.approx(4 * 2e6 * 1e-3)
        assert st.total_mean_power_hp == pytest.approx(8000 / WATTS_PER_HP)
        assert list(st.cable_ids) == list(CABLES)
        assert not st.prediction_valid and math.isnan(st.predicted_flutter_speed_mps)
        names = {s.name: s.level for s in got_diag[-1].status}
        assert names["monitor: deck motion"] == bytes([1])  # WARN: sigma above 0.05 m
        assert names["monitor: stays"] == bytes([0])
    finally:
        ex.shutdown()
        probe.destroy_node()
        node.destroy_node()


def _small_monitor(ctx) -> tuple[MonitorNode, list[DiagnosticArray]]:
    """_monitor, and the diagnostics it publishes (as it builds them)."""
    node = _monitor(ctx)
    published: list[DiagnosticArray] = []
    node._diag.publish = published.append
    return node, published


def _every_input(node: MonitorNode, t: float) -> None:
    """One sample of each of the monitor's ten inputs, stamped t (s)."""
    node._on_deck(_stamp(DeckState(z_left_m=0.01, z_right_m=-0.01), t))
    node._on_wind(_stamp(WindState(mean_speed_mps=30.0, u_fluctuation_mps=1.0), t))
    for cab in CABLES:
        node._on_anchorage(
            cab, _stamp(AnchorageState(cable_id=cab, stay_tension_n=2e6, slack=False), t)
        )
        node._on_command(cab, _stamp(TendonCommand(cable_id=cab, ram_velocity_mps=0.0), t))


def _inputs_diagnostic(node: MonitorNode, published: list[DiagnosticArray]) -> Any:
    node.publish_diagnostics()
    (inputs,) = [s for s in published[-1].status if s.name == "monitor: inputs"]
    return inputs


def test_a_stale_stamp_from_a_second_publisher_is_dropped_and_reported(ctx):
    """Samples stamped before what the monitor has applied (a rogue or repeating publisher)
    leave the node running: they are dropped, counted (not as lost in transport: they came),
    and the inputs diagnostic says so."""
    node, published = _small_monitor(ctx)
    try:
        for k in range(200):
            _every_input(node, (k + 1) / 50.0)
            if k == 150:
                _every_input(node, 0.5)  # every input again, 2.5 s after its stamp
        assert node.feed.late == 10
        node.flush()
        assert node.statuses_published == 4  # 1.0 .. 4.0 s, as without the stale stamp
        inputs = _inputs_diagnostic(node, published)
        values = {kv.key: kv.value for kv in inputs.values}
        assert values["late_dropped"] == "10" and not any(k.startswith("lost") for k in values)
        assert inputs.level == bytes([1]) and "10 input samples dropped" in inputs.message
    finally:
        node.destroy_node()


def test_samples_lost_in_transport_raise_the_inputs_diagnostic_to_warn(ctx):
    node, published = _small_monitor(ctx)
    try:
        for k in range(100):
            if k not in (40, 41, 42):  # three stamps that never came, on every input
                _every_input(node, (k + 1) / 50.0)
        inputs = _inputs_diagnostic(node, published)
        values = {kv.key: kv.value for kv in inputs.values}
        assert values[f"lost {DECK_TOPIC}"] == "3"
        assert inputs.level == bytes([1])  # all inputs fresh (OK), raised to WARN
        assert inputs.message == "30 input samples lost in transport on 10 topics"
    finally:
        node.destroy_node()
