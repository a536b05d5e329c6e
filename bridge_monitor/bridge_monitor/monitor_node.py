"""Monitor node: a thin rclpy adapter around bridge_monitor.monitor_core.MonitorCore.

    ros2 run bridge_monitor monitor [--ros-args -p window_s:=600.0 -p bridge:=flexible]

Subscribes ``/bridge/deck/midspan`` (DeckState), ``/bridge/wind`` (WindState),
``/bridge/anchorage/<cable>`` (AnchorageState) and ``/bridge/tendon/<cable>/command``
(TendonCommand) for the four cables; publishes ``/bridge/monitor/status`` (MonitorStatus) and
``/diagnostics`` (DiagnosticArray: inputs, deck motion, stays, flutter margin) at
``publish_rate_hz``. Input QoS reliability is the ``input_qos`` parameter (reliable, or
best_effort for sensor drivers). All statistics use the samples' header stamps; staleness in
/diagnostics uses the node clock (sim time under use_sim_time).

MonitorStatus is driven by the data, not by a timer, so that a replayed bag gives the same
messages as the live run (monitor_core.StampOrderedFeed): samples are applied in stamp order
once the newest deck stamp is ``reorder_lag_s`` past them, and a status is published when a
deck sample's stamp enters a new period of 1/``publish_rate_hz`` (in stamp time), stamped
with that sample's stamp; its level and message use sample-time ages. /diagnostics stays on a
node-clock timer at ``publish_rate_hz`` (it must report inputs that stop arriving).

Parameters are declared from bridge_monitor.schema.MONITOR; the structural ones (window, rates,
bridge) are read-only after start, the thresholds can be changed at run time and are validated
together by an on-set callback (MonitorConfig.validate).

Run with OPENBLAS_NUM_THREADS=1: the identification's matrices are small and a multi-threaded
BLAS on a busy machine is several times slower (bridge_monitor/benchmarks).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from bridge_controller.node_main import spin_node
from bridge_graph.contract import (
    BRIDGE_FRAME,
    CABLES,
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    MONITOR_STATUS_TOPIC,
    WIND_TOPIC,
    anchorage_topic,
    command_topic,
    law_topic,
    node_topic,
    s_to_stamp_ns,
    split_stamp,
    stamp_to_s,
    time_ns,
)
from bridge_graph.graph_clock import GraphClock
from bridge_graph.loss import StampGaps
from bridge_graph.qos import LAW_QOS
from bridge_graph.ros_params import declare
from bridge_graph.schema import SchemaError
from bridge_graph.subscriptions import subscribe_decoded
from bridge_monitor.closed_loop_id import law_fields, law_from_fields
from bridge_monitor.monitor_core import MonitorConfig, MonitorCore, StampOrderedFeed
from bridge_monitor.offload import Offload
from bridge_monitor.schema import MONITOR, RUNTIME
from bridge_msgs.msg import (
    AnchorageState,
    DeckState,
    MonitorStatus,
    TendonCommand,
    TendonLaw,
    WindState,
)
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz


def _stamp_ns(msg: Any) -> int:
    return time_ns(msg.header.stamp)


class MonitorNode(Node):
    """The monitor (see the module docstring)."""

    def __init__(self, node_name: str = "monitor", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        try:
            v = declare(self, MONITOR)
        except SchemaError as err:
            raise ValueError(str(err)) from None
        expected = {"bending": v["expected_bending_hz"], "torsion": v["expected_torsion_hz"]}
        if min(expected.values()) <= 0.0:
            expected = mode_frequencies_hz(load_bridge(v["bridge"]))
        cfg = MonitorConfig(
            expected_hz=expected,
            deck_rate_hz=v["deck_rate_hz"],
            window_s=v["window_s"],
            identify_period_s=v["identify_period_s"],
            target_fs_hz=v["target_fs_hz"],
            identify_lag_s=v["identify_lag_s"],
            **{n: v[n] for n in RUNTIME},
        )
        self.offload = Offload(v["identify_worker"])
        self.offload.start()  # its worker ready before the first update
        self._broken_logged = False
        self.core = MonitorCore(cfg, self.offload)  # validates
        self.feed = StampOrderedFeed(self.core, 1.0 / v["publish_rate_hz"], v["reorder_lag_s"])
        self.statuses_published = 0
        self.add_on_set_parameters_callback(self._on_set)

        rel = (
            ReliabilityPolicy.BEST_EFFORT
            if v["input_qos"] == "best_effort"
            else ReliabilityPolicy.RELIABLE
        )
        qin = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=int(v["input_depth"]), reliability=rel
        )
        # every input is a stream at the plant's rate, numbered by its stamps
        inputs = (
            DECK_TOPIC,
            WIND_TOPIC,
            *map(anchorage_topic, CABLES),
            *map(command_topic, CABLES),
        )
        self.graph_clock = GraphClock()  # from the deck samples' stamps
        self.input_gaps = {t: StampGaps(float(v["deck_rate_hz"])) for t in inputs}
        subscribe_decoded(self, DeckState, node_topic(DECK_TOPIC), self._on_deck, qin)
        subscribe_decoded(self, WindState, node_topic(WIND_TOPIC), self._on_wind, qin)
        for cab in CABLES:
            subscribe_decoded(
                self,
                AnchorageState,
                node_topic(anchorage_topic(cab)),
                functools.partial(self._on_anchorage, cab),
                qin,
            )
            subscribe_decoded(
                self,
                TendonCommand,
                node_topic(command_topic(cab)),
                functools.partial(self._on_command, cab),
                qin,
            )
            self.create_subscription(
                TendonLaw, node_topic(law_topic(cab)), functools.partial(self._on_law, cab), LAW_QOS
            )
        qout = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
        )
        self._pub = self.create_publisher(MonitorStatus, node_topic(MONITOR_STATUS_TOPIC), qout)
        self._diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_timer(1.0 / v["publish_rate_hz"], self.publish_diagnostics)
        self.get_logger().info(
            f"monitor: window {cfg.window_s} s, identification every {cfg.identify_period_s} s "
            f"({v['identify_worker']}, results after {cfg.identify_lag_s} s), "
            f"expected {expected['bending']:.4f} / {expected['torsion']:.4f} Hz"
        )

    # -- parameters ---------------------------------------------------------------------------
    def _on_set(self, params: list) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in RUNTIME}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            MONITOR.check_all(changes)
            trial = dataclasses.replace(self.core.cfg, **changes)
            trial.validate()
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self.core.cfg = trial
        return SetParametersResult(successful=True)

    # -- inputs -------------------------------------------------------------------------------
    def _now(self) -> float:
        return stamp_to_s(self.get_clock().now().nanoseconds)

    def _count(self, topic: str, m: Any) -> None:
        stamp_ns = _stamp_ns(m)
        if not self.feed.is_late(stamp_ns):  # a late one is dropped and counted as such: it
            self.input_gaps[topic].observe(stamp_ns)  # came, and it moves no stream back

    def _on_deck(self, m: Any) -> None:
        self._count(DECK_TOPIC, m)
        now_s = self._now()
        self.graph_clock.observe(stamp_to_s(_stamp_ns(m)), now_s)
        self._publish(self.feed.add("deck", _stamp_ns(m), (m.z_left_m, m.z_right_m), now_s=now_s))

    def _on_wind(self, m: Any) -> None:
        self._count(WIND_TOPIC, m)
        self._publish(
            self.feed.add(
                "wind", _stamp_ns(m), (m.mean_speed_mps + m.u_fluctuation_mps,), now_s=self._now()
            )
        )

    def _on_anchorage(self, cable: str, m: Any) -> None:
        self._count(anchorage_topic(cable), m)
        self._publish(
            self.feed.add(
                "anchorage",
                _stamp_ns(m),
                (m.stay_tension_n, m.slack, m.displacement_m),
                cable,
                now_s=self._now(),
            )
        )

    def _on_command(self, cable: str, m: Any) -> None:
        self._count(command_topic(cable), m)
        self._publish(
            self.feed.add(
                "command",
                _stamp_ns(m),
                (m.ram_velocity_mps, m.ram_displacement_m, m.mode),
                cable,
                now_s=self._now(),
            )
        )

    def _on_law(self, cable: str, m: Any) -> None:
        law, dither = law_from_fields(law_fields(m))
        self.core.set_law(cable, law, dither)
        self.get_logger().info(
            f"law of {cable}: {law.sensor}, R1 {law.r1_per_s:.4g} 1/s, "
            f"R0 {law.r0:.4g}, dither {'on' if dither else 'off'}"
        )

    # -- outputs ------------------------------------------------------------------------------
    def flush(self) -> None:
        """Apply every buffered sample and publish the statuses that become due (end of data)."""
        self._publish(self.feed.flush())

    def status_message(self, stamp_ns: int, st: dict) -> Any:
        """A MonitorStatus from the core's status fields, stamped stamp_ns."""
        msg = MonitorStatus()
        msg.header.stamp.sec, msg.header.stamp.nanosec = split_stamp(stamp_ns)
        msg.header.frame_id = BRIDGE_FRAME
        for key, value in st.items():
            setattr(msg, key, value)  # MonitorStatus.level (byte) is an int in Python
        return msg

    def _publish(self, due: list[tuple[int, dict]]) -> None:
        for stamp_ns, st in due:
            self._pub.publish(self.status_message(stamp_ns, st))
            self.statuses_published += 1

    def publish_diagnostics(self) -> None:
        """Publish the diagnostics (input ages in the node clock)."""
        arr = DiagnosticArray()
        arr.header.stamp.sec, arr.header.stamp.nanosec = split_stamp(
            s_to_stamp_ns(self.graph_clock.now(self._now()))
        )
        lost = {t: g.lost for t, g in sorted(self.input_gaps.items()) if g.lost}
        for d in self.core.diagnostics(now_s=self._now()):
            s = DiagnosticStatus()
            s.level = bytes([d.level])
            s.name = f"monitor: {d.name}"
            s.hardware_id = "bridge"
            s.message = d.message
            values = dict(d.values)
            if d.name == "inputs" and lost:
                values.update({f"lost {t}": str(n) for t, n in lost.items()})
                if s.level == DiagnosticStatus.OK:
                    s.level = DiagnosticStatus.WARN
                    s.message = (
                        f"{sum(lost.values())} input samples lost in transport on "
                        f"{len(lost)} topics"
                    )
            if d.name == "inputs" and self.feed.late:
                values["late_dropped"] = str(self.feed.late)
                if s.level == DiagnosticStatus.OK:
                    s.level = DiagnosticStatus.WARN
                    s.message = (
                        f"{self.feed.late} input samples dropped: stamped before what was "
                        "already applied (a longer reorder_lag_s, or a publisher repeating "
                        "old stamps)"
                    )
            if d.name == "flutter margin":  # where its updates run
                values["identify_worker"] = self.offload.kind
                values["identify_updates"] = str(self.offload.submitted)
                if self.offload.broken is not None:
                    values["identify_worker_broken"] = self.offload.broken
            s.values = [KeyValue(key=k, value=val) for k, val in values.items()]
            arr.status.append(s)
        if self.offload.broken is not None and not self._broken_logged:
            self._broken_logged = True
            self.get_logger().error(f"identification: {self.offload.broken}")
        self._diag.publish(arr)

    def destroy_node(self) -> None:
        """Stop the identification's worker with the node."""
        self.offload.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run bridge_monitor monitor``."""
    spin_node(MonitorNode, "monitor", args)


if __name__ == "__main__":
    main()
