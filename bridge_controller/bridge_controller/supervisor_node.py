"""Supervisor node: activates the four tendon lifecycle nodes in a storm, deactivates after.

    ros2 run bridge_controller supervisor --ros-args -p activate_above_mps:=30.0

- subscribes ``/bridge/wind`` (bridge_msgs/WindState) and feeds ``mean_speed_mps`` to an
  ActivationPolicy (sliding mean over ``mean_window_s``, hysteresis between
  ``activate_above_mps`` and ``deactivate_below_mps``);
- operator override: services ``~/activate``, ``~/deactivate`` and ``~/automatic``
  (std_srvs/Trigger), or the parameter ``operator_mode`` (auto | on | off);
- drives the tendons through their lifecycle services (``/<tendon>/get_state`` and
  ``/<tendon>/change_state``, lifecycle_msgs): configures unconfigured ones (if
  ``configure_unconfigured``), activates or deactivates them to match the wanted state, and
  re-checks every ``reconcile_period_s`` so late starters and failed calls are caught up;
- reports, latched on ``~/tendons_reachable`` (std_msgs/String), the tendon nodes whose
  lifecycle services it reaches, whenever that set changes: a lockstep plant that names the
  supervisor in ``startup_wait_for`` starts once it lists every tendon, so that a storm at the
  first sample switches the tendons at a sample that does not depend on service discovery;
- logs every decision and every tendon transition, and reports them on ``/diagnostics``.
"""

from __future__ import annotations

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from lifecycle_msgs.msg import State as LcState
from lifecycle_msgs.msg import Transition as LcTransition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger

from bridge_graph.contract import (
    DIAGNOSTICS_TOPIC,
    SUPERVISOR_REACHABLE_TOPIC,
    s_to_stamp_ns,
    split_stamp,
    stamp_to_s,
    time_s,
)
from bridge_graph.graph_clock import GraphClock
from bridge_graph.qos import READINESS_REPORT_QOS
from bridge_graph.ros_params import declare
from bridge_graph.subscriptions import subscribe_decoded
from bridge_msgs.msg import WindState

from .activation import ActivationPolicy, Decision
from .node_main import spin_node
from .schema import SUPERVISOR

#: How often the supervisor looks for its tendons' lifecycle services until it reaches them all,
#: s of wall time (also with use_sim_time); after that the reconcile check keeps its report
#: current.
REACH_POLL_S = 0.02

STATE_NAMES = {
    LcState.PRIMARY_STATE_UNKNOWN: "unknown",
    LcState.PRIMARY_STATE_UNCONFIGURED: "unconfigured",
    LcState.PRIMARY_STATE_INACTIVE: "inactive",
    LcState.PRIMARY_STATE_ACTIVE: "active",
    LcState.PRIMARY_STATE_FINALIZED: "finalized",
}


class SupervisorNode(Node):
    """Activation supervisor for the tendon nodes (see the module docstring)."""

    def __init__(self, node_name: str = "tendon_supervisor", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.graph_clock = GraphClock()  # from the wind samples' stamps
        declare(self, SUPERVISOR)
        p = self._p
        self.policy = ActivationPolicy(
            p("activate_above_mps"), p("deactivate_below_mps"), p("mean_window_s")
        )
        mode = p("operator_mode")
        self.policy.operator = mode
        self.policy.active = mode == "on"
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        rel = (
            ReliabilityPolicy.BEST_EFFORT
            if p("wind_qos") == "best_effort"
            else ReliabilityPolicy.RELIABLE
        )
        subscribe_decoded(
            self,
            WindState,
            p("wind_topic"),
            self._on_wind,
            QoSProfile(depth=100, reliability=rel),
        )
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._reachable_pub = self.create_publisher(
            String, SUPERVISOR_REACHABLE_TOPIC, READINESS_REPORT_QOS
        )
        #: the tendon nodes (fully qualified) whose lifecycle services are reached, as reported
        self.reachable: list[str] | None = None
        # on the wall clock: with use_sim_time, /clock only starts with the sample it waits for
        self._reach_timer = self.create_timer(
            REACH_POLL_S, self.report_reachable, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.tendon_states: dict[str, str] = {}
        self.transitions_log: list[str] = []
        self._tendon_clients: dict[str, tuple[Any, Any]] = {}
        self._pending: set[str] = set()
        self._set_tendons(p("tendon_nodes"))
        self.create_service(Trigger, "~/activate", self._srv("on"))
        self.create_service(Trigger, "~/deactivate", self._srv("off"))
        self.create_service(Trigger, "~/automatic", self._srv("auto"))
        self.create_timer(p("reconcile_period_s"), self.reconcile)
        self.create_timer(p("diagnostics_period_s"), self._publish_diagnostics)

    def _p(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _set_tendons(self, names: list[str]) -> None:
        self._tendon_clients = {}
        for name in names:
            # a tendon's services resolve beside the supervisor (same namespace) unless the
            # name given is absolute
            self._tendon_clients[name] = (
                self.create_client(GetState, f"{name}/get_state"),
                self.create_client(ChangeState, f"{name}/change_state"),
            )
            self.tendon_states.setdefault(name, "unknown")
        self._reach_timer.reset()  # look for the new set's services until all are reached

    # -- parameters ---------------------------------------------------------------------------
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        vals = {
            n: self._p(n)
            for n in (
                "activate_above_mps",
                "deactivate_below_mps",
                "mean_window_s",
                "operator_mode",
            )
        }
        try:
            for prm in params:
                if prm.name in SUPERVISOR:
                    SUPERVISOR.check(prm.name, prm.value)
                vals[prm.name] = prm.value
            ActivationPolicy(
                vals["activate_above_mps"], vals["deactivate_below_mps"], vals["mean_window_s"]
            )
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params: list) -> None:
        names = {prm.name for prm in params}
        self.policy.set_thresholds(
            self._p("activate_above_mps"), self._p("deactivate_below_mps"), self._p("mean_window_s")
        )
        if "tendon_nodes" in names:
            self._set_tendons(self._p("tendon_nodes"))
        if "operator_mode" in names:
            self._apply(self.policy.set_operator(self._p("operator_mode"), self._now()))

    # -- inputs ----------------------------------------------------------------------------------
    def _now(self) -> float:
        """Graph time now, s (bridge_graph.graph_clock: from the wind samples' stamps)."""
        return self.graph_clock.now(stamp_to_s(self.get_clock().now().nanoseconds))

    def _on_wind(self, msg) -> None:
        t = time_s(msg.header.stamp)
        self.graph_clock.observe(t, stamp_to_s(self.get_clock().now().nanoseconds))
        self._apply(self.policy.update(t, msg.mean_speed_mps))

    def _srv(self, mode: str):
        def handle(request, response):
            decision = self.policy.set_operator(mode, self._now())
            self._apply(decision)
            response.success = True
            state = "active" if self.policy.active else "inactive"
            response.message = f"operator mode {mode}: tendons wanted {state}"
            return response

        return handle

    def _apply(self, decision: Decision | None) -> None:
        if decision is None:
            return
        word = "ACTIVATE" if decision.active else "DEACTIVATE"
        self._log(f"{word} tendons at t={decision.t_s:.3f} s: {decision.reason}")
        self.reconcile()
        self._publish_diagnostics()

    def _log(self, text: str) -> None:
        self.transitions_log.append(text)
        self.get_logger().info(text)

    # -- lifecycle driving ---------------------------------------------------------------------
    def tendon_node(self, name: str) -> str:
        """The fully qualified node name of tendon `name` (as tendon_nodes gives it)."""
        return self.resolve_service_name(f"{name}/get_state").removesuffix("/get_state")

    def report_reachable(self) -> None:
        """Publish the tendon nodes whose get_state and change_state services are reached
        (contract.SUPERVISOR_REACHABLE_TOPIC) when that set has changed; stop polling once
        every tendon is reached."""
        reached = [
            self.tendon_node(name)
            for name, (get_c, change_c) in self._tendon_clients.items()
            if get_c.service_is_ready() and change_c.service_is_ready()
        ]
        if len(reached) == len(self._tendon_clients):
            self._reach_timer.cancel()
        if reached == self.reachable:
            return
        self.reachable = reached
        self._reachable_pub.publish(String(data=",".join(reached)))

    def reconcile(self) -> None:
        """Ask every tendon for its state and move it towards the wanted one."""
        self.report_reachable()
        for name, (get_c, _) in self._tendon_clients.items():
            if name in self._pending or not get_c.service_is_ready():
                continue
            self._pending.add(name)
            fut = get_c.call_async(GetState.Request())
            fut.add_done_callback(lambda f, n=name: self._on_state(n, f))

    def _on_state(self, name: str, fut) -> None:
        self._pending.discard(name)
        res = fut.result()
        if res is None:
            return
        label = STATE_NAMES.get(res.current_state.id, res.current_state.label)
        self.tendon_states[name] = label
        want = self.policy.active
        if label == "unconfigured" and self._p("configure_unconfigured"):
            self._change(name, LcTransition.TRANSITION_CONFIGURE, "configure")
        elif want and label == "inactive":
            self._change(name, LcTransition.TRANSITION_ACTIVATE, "activate")
        elif not want and label == "active":
            self._change(name, LcTransition.TRANSITION_DEACTIVATE, "deactivate")

    def _change(self, name: str, transition_id: int, word: str) -> None:
        _, change_c = self._tendon_clients[name]
        if not change_c.service_is_ready():
            return
        self._pending.add(name)
        req = ChangeState.Request()
        req.transition.id = transition_id
        fut = change_c.call_async(req)
        fut.add_done_callback(lambda f: self._on_changed(name, word, f))

    def _on_changed(self, name: str, word: str, fut) -> None:
        self._pending.discard(name)
        res = fut.result()
        ok = res is not None and res.success
        self._log(f"{name}: {word} {'done' if ok else 'FAILED'}")
        if ok:
            self.tendon_states[name] = {
                "configure": "inactive",
                "activate": "active",
                "deactivate": "inactive",
            }[word]
            # chain: a freshly configured tendon may need activating straight away
            if word == "configure" and self.policy.active:
                self._change(name, LcTransition.TRANSITION_ACTIVATE, "activate")
        self._publish_diagnostics()

    # -- diagnostics ---------------------------------------------------------------------------
    def diagnostic_status(self) -> DiagnosticStatus:
        """The supervisor's DiagnosticStatus now."""
        pol = self.policy
        st = DiagnosticStatus(
            name=f"{self.get_name()}: tendon activation", hardware_id="tendon_supervisor"
        )
        want = "active" if pol.active else "inactive"
        behind = [n for n, s in self.tendon_states.items() if s != want]
        st.level = DiagnosticStatus.WARN if behind else DiagnosticStatus.OK
        mean = pol.mean_mps
        wind = "no wind data" if mean is None else f"mean wind {mean:.2f} m/s"
        st.message = f"tendons wanted {want} ({pol.operator}, {wind})"
        if behind:
            st.message += f"; not yet: {', '.join(behind)}"
        values = {
            "wanted": want,
            "operator_mode": pol.operator,
            "mean_wind_mps": "nan" if mean is None else f"{mean:.6g}",
            "activate_above_mps": f"{pol.activate_above_mps:g}",
            "deactivate_below_mps": f"{pol.deactivate_below_mps:g}",
            "decisions": str(len(pol.decisions)),
            "wind_rejected": str(pol.rejected),
        }
        if self.transitions_log:
            values["last_event"] = self.transitions_log[-1]
        values.update({f"state/{n}": s for n, s in self.tendon_states.items()})
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        return st

    def _publish_diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp.sec, arr.header.stamp.nanosec = split_stamp(s_to_stamp_ns(self._now()))
        arr.status = [self.diagnostic_status()]
        self._diag_pub.publish(arr)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run bridge_controller supervisor``."""
    spin_node(SupervisorNode, "supervisor", args)


if __name__ == "__main__":
    main()
