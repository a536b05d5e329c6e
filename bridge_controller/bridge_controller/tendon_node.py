"""Tendon node: one lifecycle node per stay cable, a thin adapter around TendonController.

    ros2 run bridge_controller tendon --ros-args -p cable:=a_left
    ros2 run bridge_controller tendon --ros-args -r __node:=tendon_a_left \\
        --params-file <share>/bridge_controller/config/tendons.yaml

Interfaces (names relative to the node; remap to point it at a real sensor):

- subscribes ``/bridge/anchorage/<cable>`` (bridge_msgs/AnchorageState), or with
  ``input_type:=imu`` a sensor_msgs/Imu whose ``linear_acceleration.<imu_axis>`` times
  ``imu_sign`` is the upward acceleration (minus ``imu_gravity_mps2`` if the driver leaves
  gravity in); QoS reliability from ``input_qos`` (reliable; best_effort for drivers);
- publishes ``/bridge/tendon/<cable>/command`` (bridge_msgs/TendonCommand): one command per
  accepted sample, its header stamp = the sample's stamp, plus watchdog commands while faulted;
- publishes ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), periodically and on every mode
  change.

Lifecycle: unconfigured -> configure (controller built from the parameters; refused with a clear
message for gains outside eq 135) -> inactive (ram at neutral: commands with mode INACTIVE and
S = 0, or the smooth return to neutral after a deactivation) -> activate (servo) -> ... The
commands are published in the inactive state as well, so a lockstep plant always gets its answer.
``auto_configure`` (default true) configures at start; ``auto_activate`` also activates.

Parameters are declared from bridge_controller.schema.TENDON with descriptors and ranges;
an on-set callback checks every change (including eq 135 for the gains) against a trial
configuration and refuses it with the reason, and changes that pass are applied to the running
controller. Signs and timing: see bridge_controller.tendon.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    SetParametersResult,
)
from rclpy.exceptions import InvalidTopicNameException
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.lifecycle import State, TransitionCallbackReturn
from rclpy.publisher import Publisher
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from sensor_msgs.msg import Imu

from bridge_graph import ros_params
from bridge_graph.contract import (
    COMMAND_LEASE_PARAMETER,
    DIAGNOSTICS_TOPIC,
    anchorage_topic,
    command_topic,
    law_topic_beside,
    node_topic,
    s_to_stamp_ns,
    split_stamp,
    stamp_to_s,
    tendon_frame,
    time_s,
)
from bridge_graph.graph_clock import GraphClock
from bridge_graph.qos import LAW_QOS, command_liveliness
from bridge_graph.ros_params import declare
from bridge_graph.subscriptions import subscribe_decoded
from bridge_graph.wire import FixedCdr, topic_packer
from bridge_msgs.msg import AnchorageState, TendonCommand, TendonLaw

from .node_main import spin_node
from .params import config_from_params, tendon_law_fields
from .schema import TENDON
from .servo import nondimensional_from_gains
from .tendon import Command, Mode, TendonController, Transition

#: Keep-last depth of the command writer: what a reliable reader that was cut off gets again
#: once it is back (10 s of commands at 100 Hz, the plant's sample writers' depth): a recorder
#: whose link was down for a few seconds has every command in its bag. (With 100, a control
#: room cut off for 5 s lost 260 to 415 commands a cable, tests/test_partition.py.) The ram's
#: guard refuses the stale ones among them (the plant's ram_max_command_age_s).
COMMAND_DEPTH = 1000
#: The command's fields in the order _publish packs them.
COMMAND_FIELDS = (
    "header.stamp.sec",
    "header.stamp.nanosec",
    "ram_displacement_m",
    "ram_velocity_mps",
    "mode",
    "dither_m",
)

LEVEL = {
    Mode.INACTIVE: DiagnosticStatus.OK,
    Mode.ACTIVE: DiagnosticStatus.OK,
    Mode.HOLD: DiagnosticStatus.WARN,
    Mode.FAULT: DiagnosticStatus.ERROR,
}


def cable_from_args(argv: list[str]) -> str | None:
    """The value of a ``-p cable:=X`` (or ``--param cable:=X``) argument, if any."""
    for i, arg in enumerate(argv[:-1]):
        if arg in ("-p", "--param") and argv[i + 1].startswith("cable:="):
            return argv[i + 1].split(":=", 1)[1]
    return None


class TendonNode(LifecycleNode):
    """Lifecycle node for one tendon (see the module docstring)."""

    def __init__(self, node_name: str = "tendon", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        declare(self, TENDON, check=False)  # checked at configure, with the reason
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self.controller: TendonController | None = None
        self.graph_clock = GraphClock()  # from the accepted samples' stamps
        self.cable: str = self.get_parameter("cable").value
        self._sub: Subscription | None = None
        self._pub: Publisher | None = None
        self._command_cdr: FixedCdr | None = None
        self._law_pub: Publisher | None = None
        self._diag_pub: Publisher | None = None
        self._tendon_timers: list = []
        self._stamps = False  # time_source stamps (set at configure)
        self._latest_stamp_s = 0.0  # on stamps: the latest trusted sample's stamp, s
        self._last_published_stamp: float | None = None
        self.published = 0
        self.configure_error: str | None = None

    # -- parameters -------------------------------------------------------------------------
    def _values(self) -> dict[str, Any]:
        return ros_params.values(self, TENDON)

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        values = self._values()
        try:
            for p in params:
                if p.name not in TENDON:
                    continue
                TENDON.check(p.name, p.value)
                values[p.name] = p.value
            trial = config_from_params(values)
            if self.controller is not None:
                # what reconfigure would refuse, refused here (state unchanged)
                fixed = ("sensor", "hold", "derive_from", "derivative_filter_s")
                bad = [n for n in fixed if getattr(trial, n) != getattr(self.controller.config, n)]
                if bad:
                    raise ValueError(f"cannot change {', '.join(bad)} while configured")
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params: list) -> None:
        if self.controller is None:
            return
        self.controller.reconfigure(config_from_params(self._values()))
        self._publish_law()
        names = ", ".join(f"{p.name}={p.value!r}" for p in params)
        self.get_logger().info(f"parameters changed: {names}")
        self._publish_diagnostics()

    # -- lifecycle ----------------------------------------------------------------------------
    def start(self) -> None:
        """Configure (auto_configure) and activate (auto_activate) as the parameters ask.

        Called by main() and by a node group. Raises ValueError with the reason when the
        configuration is refused.
        """
        if self.get_parameter("auto_configure").value:
            self.trigger_configure()
            if self.controller is None:
                raise ValueError(f"configuration refused: {self.configure_error}")
            if self.get_parameter("auto_activate").value:
                self.trigger_activate()

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        values = self._values()
        try:
            cfg = config_from_params(values)
        except ValueError as err:
            self.configure_error = str(err)
            self.get_logger().error(f"configure refused: {err}")
            return TransitionCallbackReturn.FAILURE
        self._stamps = values["time_source"] == "stamps"
        if self._stamps and self.get_parameter("use_sim_time").value:
            self.configure_error = (
                "time_source stamps takes the time from the samples' stamps: set use_sim_time "
                "false (under use_sim_time the node would take /clock as well)"
            )
            self.get_logger().error(f"configure refused: {self.configure_error}")
            return TransitionCallbackReturn.FAILURE
        self._latest_stamp_s = 0.0
        self.configure_error = None
        self.cable = values["cable"]
        self.controller = TendonController(cfg, self.cable, on_transition=self._on_transition)
        reliability = (
            ReliabilityPolicy.BEST_EFFORT
            if values["input_qos"] == "best_effort"
            else ReliabilityPolicy.RELIABLE
        )
        qos_in = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=values["input_depth"], reliability=reliability
        )
        qos_out = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=COMMAND_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE,
            # the ram's side knows within the lease when this tendon is gone
            **command_liveliness(bool(values[COMMAND_LEASE_PARAMETER])),
        )
        in_topic = values["input_topic"] or node_topic(anchorage_topic(self.cable))
        out_topic = values["command_topic"] or node_topic(command_topic(self.cable))
        try:
            self._pub = self.create_publisher(TendonCommand, out_topic, qos_out)
            # its frame and cable id are the cable's wherever the topic is remapped to
            self._command_cdr = topic_packer(command_topic(self.cable), COMMAND_FIELDS)
            # the law beside the commands (a remapped command topic takes its law topic along)
            self._law_pub = self.create_publisher(TendonLaw, law_topic_beside(out_topic), LAW_QOS)
            kind = Imu if values["input_type"] == "imu" else AnchorageState
            handler = self._on_imu if values["input_type"] == "imu" else self._on_anchorage
            self._sub = subscribe_decoded(self, kind, in_topic, handler, qos_in)
        except InvalidTopicNameException as err:
            self._teardown()
            self.controller = None
            self.configure_error = f"invalid topic name ({err})".replace("\n", " ")
            self.get_logger().error(f"configure refused: {self.configure_error}")
            return TransitionCallbackReturn.FAILURE
        self._publish_law()
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._imu_axis = values["imu_axis"]
        self._imu_sign = float(values["imu_sign"])
        self._imu_gravity = float(values["imu_gravity_mps2"])
        # on stamps the samples carry the watchdog (update() faults on a gap in the stamps) and
        # the diagnostics' period (sample time, as the lockstep /clock gave it): no timer
        self._diag_period_s = float(values["diagnostics_period_s"])
        self._diag_due_s: float | None = None
        self._tendon_timers = []
        if not self._stamps:
            self._tendon_timers = [
                self.create_timer(values["watchdog_period_s"], self._on_watchdog),
                self.create_timer(self._diag_period_s, self._publish_diagnostics),
            ]
        self.get_logger().info(
            f"configured: cable {self.cable}, {cfg.sensor} sensor, R1={cfg.gains()[0]:.6g} 1/s, "
            f"R0i={cfg.gains()[1]:.6g}, input {in_topic} ({values['input_type']}, "
            f"{values['input_qos']}), output {out_topic}, time from "
            + ("the sample stamps" if self._stamps else "the node's clock")
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        assert self.controller is not None  # configured
        self.controller.activate(self._now())
        self._publish_diagnostics()
        return super().on_activate(state)

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        assert self.controller is not None  # configured
        self.controller.deactivate()
        self._publish_diagnostics()
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: State) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def _teardown(self) -> None:
        for timer in self._tendon_timers:
            self.destroy_timer(timer)
        self._tendon_timers = []
        if self._sub is not None:
            self.destroy_subscription(self._sub)
        for pub in (self._pub, self._diag_pub, self._law_pub):
            if pub is not None:
                self.destroy_publisher(pub)
        self._sub = self._pub = self._diag_pub = self._law_pub = None
        self.controller = None

    # -- data path ------------------------------------------------------------------------------
    def _now(self) -> float:
        """The tendon's time, s: on stamps the latest sample's stamp (0 before the first), else
        the node's ROS clock."""
        if self._stamps:
            return self._latest_stamp_s
        return stamp_to_s(self.get_clock().now().nanoseconds)

    def _on_anchorage(self, msg) -> None:
        tension = msg.stay_tension_n
        if not self.get_parameter("use_measured_tension").value or math.isnan(tension):
            tension = None  # NaN = no load cell: slack protection uses the stay model
        self._handle(
            msg.header, msg.displacement_m, msg.velocity_mps, msg.acceleration_mps2, tension
        )

    def _on_imu(self, msg) -> None:
        a = getattr(msg.linear_acceleration, self._imu_axis)
        self._handle(msg.header, None, None, self._imu_sign * a - self._imu_gravity, None)

    def _handle(
        self, header, z: float | None, v: float | None, a: float | None, tension: float | None
    ) -> None:
        if self.controller is None:
            return
        t = time_s(header.stamp)
        received = None if self._stamps else self._now()  # None: the stamp is the receipt time
        cmd = self.controller.update(t, z, v, a, tension, received_s=received)
        trusted = cmd.accepted or cmd.reject_reason in ("nonfinite", "missing")
        if trusted and self._stamps and math.isfinite(t):
            self._latest_stamp_s = max(self._latest_stamp_s, t)
        if cmd.accepted:
            self.graph_clock.observe(t, self._now() if received is None else received)
        if trusted:
            self._publish(cmd, header.stamp)
            if self._stamps and math.isfinite(t):
                if self._diag_due_s is None:
                    self._diag_due_s = t + self._diag_period_s
                elif t >= self._diag_due_s - 1e-9:
                    self._diag_due_s += self._diag_period_s * (
                        1 + math.floor((t - self._diag_due_s) / self._diag_period_s + 1e-9)
                    )
                    self._publish_diagnostics()

    def _on_watchdog(self) -> None:
        if self.controller is None:
            return
        cmd = self.controller.check(self._now())
        if cmd is not None:
            self._publish(cmd, None)

    def _publish(self, cmd: Command, stamp) -> None:
        if stamp is not None:
            sec, nanosec = stamp.sec, stamp.nanosec
        else:
            sec, nanosec = split_stamp(s_to_stamp_ns(cmd.stamp_s))
        assert self._pub is not None and self._command_cdr is not None  # configured
        # the command as bytes (bridge_graph.wire.FixedCdr), in COMMAND_FIELDS' order
        self._pub.publish(
            self._command_cdr.pack(
                sec,
                nanosec,
                float(cmd.ram_displacement_m),
                float(cmd.ram_velocity_mps),
                int(cmd.mode),
                float(cmd.dither_m),
            )
        )
        self.published += 1

    def _publish_law(self) -> None:
        """Latch the tendon's law and dither (bridge_msgs/TendonLaw) for the monitor."""
        if self.controller is None or self._law_pub is None:
            return
        msg = TendonLaw()
        # graph time (0 before the first sample, as the lockstep /clock gives it)
        graph_ns = s_to_stamp_ns(self.graph_clock.now(self._now()))
        msg.header.stamp.sec, msg.header.stamp.nanosec = split_stamp(graph_ns)
        msg.header.frame_id = tendon_frame(self.cable)
        msg.cable_id = self.cable
        for key, value in tendon_law_fields(self.controller.config, *self.controller.gains).items():
            setattr(msg, key, value)
        self._law_pub.publish(msg)

    # -- diagnostics ------------------------------------------------------------------------------
    def _on_transition(self, tr: Transition) -> None:
        text = f"{tr.old.name} -> {tr.new.name} at t={tr.t_s:.3f} s: {tr.reason}"
        if tr.new == Mode.FAULT:
            self.get_logger().error(text)
        elif tr.new == Mode.HOLD:
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)
        self._publish_diagnostics()

    def diagnostic_status(self) -> DiagnosticStatus:
        """The node's DiagnosticStatus now."""
        ctl = self.controller
        st = DiagnosticStatus(
            name=f"{self.get_name()}: tendon {self.cable}", hardware_id=f"tendon_{self.cable}"
        )
        if ctl is None:
            st.level, st.message = DiagnosticStatus.STALE, "unconfigured"
            return st
        c = ctl.counters
        st.level = LEVEL[ctl.mode]
        st.message = ctl.mode.name
        if ctl.mode == Mode.FAULT and ctl.transitions:
            st.message = f"FAULT: {ctl.transitions[-1].reason}"
        elif ctl.awaiting_first_sample and ctl.active_requested:
            st.message = f"{ctl.mode.name}; waiting for the first valid sample (ram at rest)"
        elif ctl.stats.slack_warnings and st.level == DiagnosticStatus.OK:
            st.level = DiagnosticStatus.WARN
            st.message = f"{ctl.mode.name}; stay near slack ({ctl.stats.slack_warnings} samples)"
        elif c.lost and st.level == DiagnosticStatus.OK:
            st.level = DiagnosticStatus.WARN
            st.message = (
                f"{ctl.mode.name}; {c.lost} input samples lost in transport (gaps in the "
                f"stamps; {c.accepted} accepted)"
            )
        elif (c.future or c.resyncs) and st.level == DiagnosticStatus.OK:
            st.level = DiagnosticStatus.WARN
            st.message = (
                f"{ctl.mode.name}; {c.future} samples stamped ahead of this node's clock, "
                f"stamps re-synchronized {c.resyncs} times"
            )
        r1, r0 = ctl.gains
        wf = ctl.config.omega_f_radps
        values = {
            "mode": ctl.mode.name,
            "active_requested": str(ctl.active_requested),
            "sensor": ctl.config.sensor,
            "R1_per_s": f"{r1:.9g}",
            "R0i": f"{r0:.9g}",
            "samples_accepted": str(c.accepted),
            "samples_rejected": str(c.rejected),
            "rejected_nonfinite": str(c.nonfinite),
            "rejected_missing": str(c.missing),
            "rejected_duplicate": str(c.duplicate),
            "rejected_out_of_order": str(c.out_of_order),
            "rejected_future": str(c.future),
            "stamp_resyncs": str(c.resyncs),
            "samples_lost": str(c.lost),
            "faults": str(ctl.stats.faults),
            "limited_stroke": str(ctl.stats.limited["stroke"]),
            "limited_velocity": str(ctl.stats.limited["velocity"]),
            "limited_slack": str(ctl.stats.limited["slack"]),
            "slack_warnings": str(ctl.stats.slack_warnings),
            "max_abs_tension_delta_n": f"{ctl.stats.max_abs_tension_delta_n:.6g}",
            "commands_published": str(self.published),
        }
        if wf:
            eps, tau = nondimensional_from_gains(r1, r0, wf)
            values["eps"], values["tau"] = f"{eps:.9g}", f"{tau:.9g}"
        # the sensor's clock against this node's: receipt minus stamp of the latest valid
        # sample (latency + offset), and the lead of the latest sample stamped too far ahead
        if ctl.stamp_lag_s is not None:
            values["stamp_lag_s"] = f"{ctl.stamp_lag_s:.6f}"
        if ctl.validator.last_lead_s is not None:
            values["stamp_lead_s"] = f"{ctl.validator.last_lead_s:.6f}"
        if ctl.last_command is not None:
            values["ram_displacement_m"] = f"{ctl.last_command.ram_displacement_m:.6g}"
            values["last_stamp_s"] = f"{ctl.last_command.stamp_s:.9f}"
        if ctl.transitions:
            tr = ctl.transitions[-1]
            values["last_transition"] = (
                f"{tr.old.name}->{tr.new.name} at t={tr.t_s:.3f} s ({tr.reason})"
            )
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        return st

    def _publish_diagnostics(self) -> None:
        if self._diag_pub is None:
            return
        arr = DiagnosticArray()
        graph_ns = s_to_stamp_ns(self.graph_clock.now(self._now()))
        arr.header.stamp.sec, arr.header.stamp.nanosec = split_stamp(graph_ns)
        arr.status = [self.diagnostic_status()]
        self._diag_pub.publish(arr)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run bridge_controller tendon`` (start() configures / activates)."""
    argv = sys.argv if args is None else args
    cable = cable_from_args(argv)
    spin_node(lambda: TendonNode(f"tendon_{cable}" if cable else "tendon"), "tendon", argv)


if __name__ == "__main__":
    main()
