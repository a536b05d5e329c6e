"""Plant node: the simulated bridge on the ROS graph (a thin adapter of timedomain.Plant).

Publishes, per sample k (stamp t_k = sample_stamp_ns(k, rate)):
  /bridge/anchorage/<cable>   bridge_msgs/AnchorageState   (4 cables)
  /bridge/deck/midspan        bridge_msgs/DeckState
  /bridge/wind                bridge_msgs/WindState
  /clock                      rosgraph_msgs/Clock
and /diagnostics once per wall second. Subscribes /bridge/tendon/<cable>/command.

Clock modes (bridge_plant/README.md, "The plant node"):
  lockstep  publish sample k, wait for the commands that answer stamp t_k from every tendon
            that is running (has a publisher on its command topic), then advance. A tendon that
            does not answer within command_timeout_s is reported and its last command held.
            The command age (wall time from a sample to its command: the loop's round trip)
            is measured as in realtime. Sample 0 waits (up to startup_wait_s) for a node per
            cable that publishes its command and subscribes to its anchorage, and for the
            startup_wait_for nodes; with bag_recorder among them, until the recorder
            reports on /bridge/recorder/matched that it has matched the command topic of
            every tendon found; with a tendon supervisor among them, until it reports on
            ~/tendons_reachable that it reaches every tendon's lifecycle services. A recorder
            that reports its progress on /bridge/recorder/progress (bridge_monitor record
            --progress) is waited for too: the plant runs at most recorder_max_lag_samples
            ahead of the bag (bridge_plant.recorder_pacing).
  realtime  step on a wall timer at the rate, holding the latest command of each tendon
            (zero-order hold), every command queued taken first at each tick; command age
            (sensor-to-ram latency) is measured. With startup_wait_for, sample 0 waits (up
            to startup_wait_s) for those nodes as in lockstep, not for the tendons.

Sensor noise (bridge_plant.sensors): `sensor_noise` off|typical picks a preset (default off);
`noise.<channel>.density|bias|quantum` (channels: anchorage_displacement, anchorage_velocity,
anchorage_acceleration, stay_tension, deck_displacement, deck_velocity; SI units, density per
sqrt(Hz)) override its values one by one (their defaults are the preset's). The anchorage and
deck topics carry the measured (noisy) values; the physics, slack flag and diagnostics the
true ones.

Exit codes: 0 run finished (duration reached or stopped), 2 bad parameters, 3 the response
diverged (flutter) and the plant stopped; nothing non-finite is ever published.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header, String

from bridge_graph import realtime, spinning
from bridge_graph.contract import (
    CABLES,
    CLOCK_TOPIC,
    COMMAND_LEASE_PARAMETER,
    COMMAND_LEASE_S,
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    RECORDER_MATCHED_TOPIC,
    RECORDER_NODE,
    RECORDER_PROGRESS_TOPIC,
    WIND_TOPIC,
    anchorage_topic,
    command_topic,
    node_topic,
    sample_index,
    sample_stamp_ns,
    split_stamp,
    stamp_to_s,
    supervisor_reachable_topic,
    time_ns,
)
from bridge_graph.loss import StampGaps
from bridge_graph.qos import READINESS_REPORT_QOS, RECORDER_PROGRESS_QOS, command_liveliness
from bridge_graph.ros_params import declare, reject_unknown
from bridge_graph.schema import SchemaError
from bridge_graph.subscriptions import subscribe_decoded, take_decoded
from bridge_graph.wire import topic_packer
from bridge_msgs.msg import AnchorageState, DeckState, TendonCommand, WindState
from bridge_plant.bridge import PresetError, load_bridge
from bridge_plant.command_age import CommandAgeHistogram
from bridge_plant.plant_status import plant_status
from bridge_plant.ram_guard import GuardMode, RamGuard, RamLimits
from bridge_plant.recorder_pacing import RecorderPacing
from bridge_plant.schema import NOISE_PARAMETERS, PLANT, realtime_priority_conflict
from bridge_plant.sensors import SensorNoiseConfig, SensorNoiseError, check_value
from bridge_plant.timedomain import Plant
from bridge_plant.wind import WindSchedule, WindScheduleError

#: The fields of the plant's messages after their stamp, in the order publish_sample packs them.
ANCHORAGE_FIELDS = (
    "displacement_m",
    "velocity_mps",
    "acceleration_mps2",
    "stay_tension_n",
    "slack",
)
DECK_FIELDS = (
    "station_x_m",
    "z_left_m",
    "z_right_m",
    "z_left_velocity_mps",
    "z_right_velocity_mps",
)
WIND_FIELDS = ("height_m", "mean_speed_mps", "u_fluctuation_mps", "w_fluctuation_mps")

#: Reliable, deep enough that no lockstep message is ever dropped.
GRAPH_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE
)
#: How often (wall s) the plant counts each ram's command publishers from the graph: a second
#: publisher trips the ram's guard within this long of the plant learning of it.
PUBLISHERS_RECOUNT_S = 0.05
#: The commands: GRAPH_QOS with the tendons' liveliness lease (a dead tendon is known in time).
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    **command_liveliness(True),
)
#: The longest the plant holds a sample back for a recorder (wall s): well inside the tendons'
#: liveliness lease, which lapses without a command (bridge_plant.recorder_pacing).
RECORDER_KEEPALIVE_S = 0.4 * COMMAND_LEASE_S
#: The fewest commands per ram the plant's command subscriptions keep (keep-last).
COMMAND_DEPTH_MIN = 10


def full_node_name(namespace: str, name: str) -> str:
    """A node's fully qualified name (`/ns/name`, `/name` at the root)."""
    return f"{namespace.rstrip('/')}/{name}"


def command_qos(rate_hz: float, max_command_age_s: float, lease: bool = True) -> QoSProfile:
    """COMMAND_QOS for the plant's own command subscriptions (without the liveliness lease when
    `lease` is false: command_lease), keeping only the commands the ram could still apply:
    ceil(max_command_age_s x rate_hz) + 1, at least COMMAND_DEPTH_MIN (11 at 100 Hz with the
    default 0.1 s). A deeper queue held the backlog that reliable delivery
    brings after a partition (hundreds of stale commands a ram), and a plant busy at the
    limit of its machine takes one command per ram per turn of its executor, about as many as
    arrive: it never caught up, and its commands stayed 1.2 to 1.5 s old for 15 to 20 s after
    a 5 s partition at load 10 on 2 cores (tests/test_partition.py)."""
    depth = max(COMMAND_DEPTH_MIN, math.ceil(max_command_age_s * rate_hz) + 1)
    return QoSProfile(
        history=COMMAND_QOS.history,
        depth=depth,
        reliability=COMMAND_QOS.reliability,
        **command_liveliness(lease),
    )


#: The node name the rmw gives an endpoint whose node it does not know (yet).
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
#: Samples per batch while the plant runs without tendons: small, so that the subscribers in
#: the same process (monitor, recorder) take each batch before the next one.
FREE_RUN_BATCH = 8
EXIT_BAD_PARAMETERS = 2
EXIT_DIVERGED = 3
#: The command ages behind the diagnostics' percentiles are those of the samples of the last
#: this many seconds (at the rate), so that the record stays bounded however long the plant
#: runs.
LATENCY_WINDOW_S = 10.0
#: At the end of a run, how long the plant waits for its samples to be acknowledged, s.
FLUSH_TIMEOUT_S = 2.0
#: At most one log line per ram about refused commands in this long (wall s).
REFUSAL_LOG_PERIOD_S = 2.0


class ParameterError(ValueError):
    """A parameter value the plant cannot run with (message says which and why)."""


@dataclass
class PlantConfig:
    """The plant node's parameters, validated."""

    preset: str
    wind_mps: float
    wind_schedule: str
    seed: int
    rate_hz: float
    clock_mode: str
    duration_s: float
    command_timeout_s: float
    startup_wait_s: float
    startup_wait_for: tuple[str, ...]
    recorder_max_lag_samples: int
    sensor_noise: SensorNoiseConfig
    ram_limits: RamLimits


class PlantNode(Node):
    """Publishes the simulated bridge's sensors and applies the tendons' ram commands."""

    def __init__(self, **kwargs) -> None:
        super().__init__("bridge_plant", **kwargs)
        self.config = self._declare_parameters()
        cfg = self.config
        try:
            bridge = load_bridge(cfg.preset)
            wind = (
                WindSchedule.from_file(cfg.wind_schedule)
                if cfg.wind_schedule
                else WindSchedule.constant(cfg.wind_mps)
            )
        except (PresetError, WindScheduleError, OSError) as exc:
            raise ParameterError(str(exc)) from exc
        self.bridge = bridge
        self.plant = Plant(
            bridge, rate_hz=cfg.rate_hz, seed=cfg.seed, wind=wind, sensor_noise=cfg.sensor_noise
        )
        self.pub_anchorage = {
            c: self.create_publisher(AnchorageState, node_topic(anchorage_topic(c)), GRAPH_QOS)
            for c in CABLES
        }
        self.pub_deck = self.create_publisher(DeckState, node_topic(DECK_TOPIC), GRAPH_QOS)
        self.pub_wind = self.create_publisher(WindState, node_topic(WIND_TOPIC), GRAPH_QOS)
        self.pub_clock = self.create_publisher(Clock, CLOCK_TOPIC, GRAPH_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        #: What the plant publishes for each sample, as resolved (namespace and remaps applied):
        #: the topics that startup_wait_for's nodes must take.
        self.sample_topics = [
            pub.topic_name
            for pub in (*self.pub_anchorage.values(), self.pub_deck, self.pub_wind, self.pub_clock)
        ]
        # each sample's messages as bytes (bridge_graph.wire.FixedCdr), packed from their numbers
        # in these fields' order; rclpy would build and convert a message object for each
        stamp = ("header.stamp.sec", "header.stamp.nanosec")
        self._clock_cdr = topic_packer(CLOCK_TOPIC, ("clock.sec", "clock.nanosec"))
        self._anchorage_cdr = {
            c: topic_packer(anchorage_topic(c), (*stamp, *ANCHORAGE_FIELDS)) for c in CABLES
        }
        self._deck_cdr = topic_packer(DECK_TOPIC, (*stamp, *DECK_FIELDS))
        self._wind_cdr = topic_packer(WIND_TOPIC, (*stamp, *WIND_FIELDS))
        self._station_x_m = 0.5 * self.bridge.span_m
        self._height_m = self.bridge.deck_height_m
        self.latest: dict[str, TendonCommand | None] = dict.fromkeys(CABLES)
        self.ram = dict.fromkeys(CABLES, 0.0)
        #: Each ram's own guard: what it accepts, and its safe state when it refuses.
        self.guard = {c: RamGuard(c, cfg.ram_limits, 1.0 / cfg.rate_hz) for c in CABLES}
        #: Tendons whose command publisher is alive (liveliness within its lease); None: not
        #: heard of yet.
        self.alive: dict[str, bool | None] = dict.fromkeys(CABLES)
        self.lost: list[tuple[float, str]] = []  # (sim time s, cable) of every tendon lost
        self.incompatible = dict.fromkeys(CABLES, 0)  # publishers refused for their QoS
        #: Publishers on each ram's command topic, counted from the graph at most every
        #: PUBLISHERS_RECOUNT_S (`count_command_publishers`).
        self.command_publishers = dict.fromkeys(CABLES, 0)
        self._recount_at = -math.inf  # time.monotonic() of the next count
        #: Each ram's command topic, as resolved (the graph queries name it so).
        self.command_topic: dict[str, str] = {}
        #: whether the commands carry their liveliness lease (COMMAND_LEASE_PARAMETER)
        self.command_lease = bool(self.get_parameter(COMMAND_LEASE_PARAMETER).value)
        commands_in = command_qos(cfg.rate_hz, cfg.ram_limits.max_command_age_s, self.command_lease)
        self._command_subs: dict[str, Subscription] = {}
        for cable in CABLES:
            sub = self._command_subs[cable] = subscribe_decoded(
                self,
                TendonCommand,
                node_topic(command_topic(cable)),
                functools.partial(self._on_command, cable),
                commands_in,
                event_callbacks=SubscriptionEventCallbacks(
                    liveliness=functools.partial(self._on_liveliness, cable),
                    incompatible_qos=functools.partial(self._on_incompatible, cable),
                ),
            )
            self.command_topic[cable] = sub.topic_name
        self.timeouts = dict.fromkeys(CABLES, 0)
        #: back-pressure from a recorder that reports its progress (lockstep only)
        lockstep = cfg.clock_mode == "lockstep"
        self.recorder_pacing = RecorderPacing(
            cfg.recorder_max_lag_samples if lockstep else 0,
            cfg.command_timeout_s,
            keepalive_s=RECORDER_KEEPALIVE_S,
        )
        self.progress_topic = ""
        self._progress_publishers = 0  # recorders on the progress topic (counted with the rams')
        if self.recorder_pacing.enabled:
            sub = self.create_subscription(
                Header,
                node_topic(RECORDER_PROGRESS_TOPIC),
                self._on_recorder_progress,
                RECORDER_PROGRESS_QOS,
            )
            self.progress_topic = sub.topic_name
        #: the cables whose commands a recorder named in startup_wait_for has matched (None: no
        #: report yet); the lockstep start waits for every tendon found to be among them
        self.recorder_matched: set[str] | None = None
        if RECORDER_NODE in cfg.startup_wait_for:
            self.create_subscription(
                String,
                node_topic(RECORDER_MATCHED_TOPIC),
                self._on_recorder_matched,
                READINESS_REPORT_QOS,
            )
        #: per node of startup_wait_for, the tendon nodes it reports reaching, should it be a
        #: supervisor (contract.SUPERVISOR_REACHABLE_TOPIC; no entry: no report yet)
        self.supervisor_reached: dict[str, set[str]] = {}
        self._reach_subs = {
            name: self.create_subscription(
                String,
                supervisor_reachable_topic(name),
                functools.partial(self._on_supervisor_reached, name),
                READINESS_REPORT_QOS,
            )
            for name in cfg.startup_wait_for
            if name != RECORDER_NODE
        }
        self._refusal_logged_at = dict.fromkeys(CABLES, -math.inf)  # time.monotonic(), s
        self._refused_unlogged = dict.fromkeys(CABLES, 0)
        # commands answer samples with their stamps: a gap in those is a command lost
        self.command_gaps = {c: StampGaps(cfg.rate_hz) for c in CABLES}
        self.stamp_ns = 0
        self.published_at: deque[tuple[int, float]] = deque(maxlen=4096)
        # command ages, s (both modes): the recent ones (four commands a sample), the largest and
        # how many over the run; latency_record, None here, is a harness's full record
        # (tests/benchmarks/bench_graph.py sets a list)
        window = max(1, round(len(CABLES) * cfg.rate_hz * LATENCY_WINDOW_S))
        self.latency_s: deque[float] = deque(maxlen=window)
        self.latency_max_s = 0.0
        self.latency_count = 0
        self.latency_record: list[float] | None = None
        self.age_histogram = CommandAgeHistogram()  # every command age, for the diagnostics
        self.missed_steps = 0
        self.finished = False
        self.exit_code = 0
        self._last_diag = 0.0
        #: how the process is scheduled (bridge_graph.realtime), on /diagnostics; main() sets it
        self.realtime_guard: realtime.CpuGuard | None = None
        self._waiting: list[str] = []
        self._startup_deadline: float | None = None
        self._startup_timer: Timer | None = None  # realtime: the wait for startup_wait_for
        self._free_running = False
        self.get_logger().info(
            f"plant: preset {bridge.name}, {cfg.clock_mode} at {cfg.rate_hz:g} Hz, seed "
            f"{cfg.seed}, wind {'schedule ' + cfg.wind_schedule if cfg.wind_schedule else f'{cfg.wind_mps:g} m/s'}, "  # noqa: E501
            f"duration {cfg.duration_s:g} s (0 = until stopped), sensor noise "
            f"{cfg.sensor_noise.label}"
        )

    # -- parameters ------------------------------------------------------------------------
    def _declare_parameters(self) -> PlantConfig:
        """Declare the parameters from the schema (bridge_plant.schema.PLANT); check them.

        The noise values are declared after the preset, with its values as their defaults.
        """
        try:
            v = declare(self, PLANT, names=[n for n in PLANT.names if n not in NOISE_PARAMETERS])
            base = SensorNoiseConfig.preset(v["sensor_noise"])
            preset = {n: getattr(base.channel(ch), f) for n, (ch, f) in NOISE_PARAMETERS.items()}
            given = declare(self, PLANT, names=NOISE_PARAMETERS, defaults=preset)
            reject_unknown(self, PLANT)
            noise = {
                NOISE_PARAMETERS[n]: check_value(n, NOISE_PARAMETERS[n][1], x)
                for n, x in given.items()
            }
        except (SchemaError, SensorNoiseError) as exc:
            raise ParameterError(str(exc)) from None
        conflict = realtime_priority_conflict(v["clock_mode"], v[realtime.PARAMETER])
        if conflict:
            raise ParameterError(conflict)
        return PlantConfig(
            v["preset"],
            float(v["wind_mps"]),
            v["wind_schedule"],
            v["seed"],
            float(v["rate_hz"]),
            v["clock_mode"],
            float(v["duration_s"]),
            float(v["command_timeout_s"]),
            float(v["startup_wait_s"]),
            tuple(n.strip() for n in v["startup_wait_for"].split(",") if n.strip()),
            int(v["recorder_max_lag_samples"]),
            base.with_values(noise),
            RamLimits(
                stroke_m=v["ram_stroke_m"],
                velocity_mps=v["ram_velocity_mps"],
                hold_s=v["ram_hold_s"],
                neutral_ramp_s=v["ram_neutral_ramp_s"],
                max_command_age_s=v["ram_max_command_age_s"],
            ),
        )

    # -- commands --------------------------------------------------------------------------
    def _on_command(self, cable: str, msg: TendonCommand) -> None:
        self.command_gaps[cable].observe(time_ns(msg.header.stamp))
        # its age on the plant's own sample clock: the latest sample's stamp minus the stamp of
        # the sample it answers
        reason = self.guard[cable].command(
            msg.cable_id,
            msg.ram_displacement_m,
            msg.ram_velocity_mps,
            stamp_s=stamp_to_s(time_ns(msg.header.stamp)),
            now_s=stamp_to_s(self.stamp_ns),
        )
        if reason is not None:
            self._log_refusal(cable, reason)
        self.latest[cable] = msg
        stamp = time_ns(msg.header.stamp)
        for published_stamp, wall in reversed(self.published_at):
            if published_stamp == stamp:
                self._command_age(time.monotonic() - wall)
                break
        if self.config.clock_mode == "lockstep":
            self._lockstep_answer(cable)

    def _log_refusal(self, cable: str, reason: str) -> None:
        """Log a refused command, at most once per ram every REFUSAL_LOG_PERIOD_S, with the
        number refused since the last line. (Throttled here: rclpy's own throttle inspects the
        caller's frames on every call, 0.54 ms a call measured on the test machine, and the
        stale commands after a partition come hundreds a second: up to a quarter of a core
        taken from a realtime plant that was then too slow to keep up with its commands.)"""
        self._refused_unlogged[cable] += 1
        now = time.monotonic()
        if now - self._refusal_logged_at[cable] < REFUSAL_LOG_PERIOD_S:
            return
        n, self._refused_unlogged[cable] = self._refused_unlogged[cable], 0
        self._refusal_logged_at[cable] = now
        more = f" ({n} refused since the last line)" if n > 1 else ""
        self.get_logger().error(
            f"ram {cable}: command refused ({reason}){more}; safe state: hold, then neutral"
        )

    def flush(self, timeout_s: float = FLUSH_TIMEOUT_S) -> bool:
        """Wait (at most timeout_s in all, wall s) until every reliable subscriber has
        acknowledged the samples published so far, so that the last samples of a run reach
        the recorder before the plant goes. True if all were acknowledged in time."""
        end = time.monotonic() + timeout_s
        pubs = [*self.pub_anchorage.values(), self.pub_deck, self.pub_wind, self.pub_clock]
        ok = True
        for pub in pubs:
            left = max(0.0, end - time.monotonic())
            ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
        return ok

    def _command_age(self, age_s: float) -> None:
        """Record one command age (s, wall time from the sample to its command; in lockstep the
        loop's round trip): recent window, run maximum, count."""
        self.latency_s.append(age_s)
        self.latency_max_s = max(self.latency_max_s, age_s)
        self.latency_count += 1
        self.age_histogram.add(age_s)
        if self.latency_record is not None:
            self.latency_record.append(age_s)

    def running_tendons(self) -> list[str]:
        """Tendons with a live publisher on their command topic (the ones to wait for)."""
        self.count_command_publishers()
        return [c for c in CABLES if self.alive[c] is not False and self.command_publishers[c] > 0]

    def count_command_publishers(self, now: bool = False) -> None:
        """Count the publishers on each ram's command topic (and the recorders reporting
        progress) from the graph, if PUBLISHERS_RECOUNT_S has passed since the last count (or
        now). Nine graph queries were 13 % of a lockstep step when made for every sample.
        (Not from the subscriptions' matched events: with the EventsExecutor, taking such an
        event can deadlock against Fast DDS's receive thread in rmw_fastrtps 8.4.3, as seen
        in a lockstep benchmark here; ros2/rmw_fastrtps pull request 890 fixes it.)"""
        t = time.monotonic()
        if not now and t < self._recount_at:
            return
        self._recount_at = t + PUBLISHERS_RECOUNT_S
        for c in CABLES:
            self.command_publishers[c] = self.count_publishers(self.command_topic[c])
        if self.progress_topic:
            self._progress_publishers = self.count_publishers(self.progress_topic)

    def _on_incompatible(self, cable: str, info: Any) -> None:
        """A command publisher the ram refuses for its QoS (e.g. no liveliness lease)."""
        self.incompatible[cable] += 1
        need = "reliable delivery"
        if self.command_lease:
            need += f" and automatic liveliness with a lease of at most {COMMAND_LEASE_S:g} s"
        self.get_logger().error(
            f"ram {cable}: a publisher on {self.command_topic[cable]} offers an incompatible QoS "
            f"(policy {info.last_policy_kind}); its commands are refused: a ram's commands need "
            f"{need}",
            throttle_duration_sec=5.0,
        )

    def _on_liveliness(self, cable: str, info: Any) -> None:
        """A tendon's command publisher became alive or was lost (its lease ran out)."""
        alive = info.alive_count > 0
        if alive == self.alive[cable] or self.finished:
            return  # no change, or the run is over and the graph is being taken down
        self.alive[cable] = alive
        if alive:
            self.get_logger().info(f"tendon {cable}: alive")
            return
        if self.plant.k > 0:  # before the first step it was only not up yet: not a loss
            self.lost.append((self.plant.t_s, cable))
            self.guard[cable].lost(f"tendon {cable} lost (no liveliness for {COMMAND_LEASE_S:g} s)")
            self.get_logger().error(
                f"tendon {cable} lost at t = {self.plant.t_s:.3f} s (liveliness lease "
                f"{COMMAND_LEASE_S:g} s): its ram holds, then returns to neutral; going on "
                "without it"
            )
            self.publish_diagnostics(force=True)
        if self.config.clock_mode == "lockstep" and cable in self._waiting:
            self._waiting.remove(cable)
            if not self._waiting:
                self._advance_lockstep()

    def answered(self, cable: str) -> bool:
        msg = self.latest[cable]
        if msg is None:
            return False
        return time_ns(msg.header.stamp) == self.stamp_ns

    def scheduling(self) -> str:
        """How the process is scheduled now (a /diagnostics value)."""
        guard = self.realtime_guard
        return "normal scheduler" if guard is None else guard.describe()

    # -- publishing ------------------------------------------------------------------------
    def publish_sample(self) -> None:
        """Publish the sensors of the plant's current sample (stamp t_k) and /clock."""
        # realtime command age is measured from here, the sensor sampling instant (not from
        # after the seven publishes, which would leave their cost out of the latency)
        sampled_at = time.monotonic()
        out = self.plant.outputs()
        self.stamp_ns = sample_stamp_ns(out.k, self.config.rate_hz)
        sec, nanosec = split_stamp(self.stamp_ns)
        self.pub_clock.publish(self._clock_cdr.pack(sec, nanosec))
        for cable in CABLES:
            a = out.anchorage[cable]
            self.pub_anchorage[cable].publish(
                self._anchorage_cdr[cable].pack(
                    sec,
                    nanosec,
                    a.displacement_m,
                    a.velocity_mps,
                    a.acceleration_mps2,
                    a.tension_n,
                    a.slack,
                )
            )
        self.pub_deck.publish(
            self._deck_cdr.pack(
                sec,
                nanosec,
                self._station_x_m,
                out.z_left_m,
                out.z_right_m,
                out.vz_left_mps,
                out.vz_right_mps,
            )
        )
        self.pub_wind.publish(
            self._wind_cdr.pack(
                sec, nanosec, self._height_m, out.wind_mean_mps, out.wind_u_mps, out.wind_w_mps
            )
        )
        self.published_at.append((self.stamp_ns, sampled_at))

    def guard_rams(self) -> None:
        """Each ram's position for the coming interval, from its guard (publishers counted)."""
        self.count_command_publishers()
        for c in CABLES:
            guard = self.guard[c]
            count = self.command_publishers[c]
            if count > 1:  # name them (a rare state: the lookup is not paid in normal running)
                infos = self.get_publishers_info_by_topic(self.command_topic[c])
                names = ", ".join(
                    sorted(full_node_name(i.node_namespace, i.node_name) for i in infos)
                )
                tripping = guard.mode is GuardMode.FOLLOW
                guard.publishers(count, names)
                if tripping:
                    self.get_logger().error(
                        f"ram {c}: {guard.reason}; safe state: hold, then neutral"
                    )
            else:
                guard.publishers(count)
            self.ram[c] = guard.step(stamp_to_s(self.stamp_ns))

    def advance(self) -> bool:
        """Step the plant with the rams in effect; False (and a report) on divergence."""
        self.guard_rams()
        if self.plant.step(dict(self.ram)):
            return True
        div = self.plant.divergence
        assert div is not None  # step returned False
        self.get_logger().error(
            f"the response diverged (flutter) at t = {div.t_s:.3f} s, mean wind "
            f"{div.wind_mps:.2f} m/s: {div.reason}; the plant stopped"
        )
        self.exit_code = EXIT_DIVERGED
        self.finished = True
        self.publish_diagnostics(force=True)
        return False

    def finish(self) -> None:
        """End of the run (duration reached): log, report, and let the spinner stop."""
        self.finished = True
        self.get_logger().info(f"finished at t = {self.plant.t_s:.3f} s")
        self.publish_diagnostics(force=True)

    def duration_reached(self) -> bool:
        d = self.config.duration_s
        return d > 0.0 and self.plant.t_s >= d - 0.5 / self.config.rate_hz

    def publish_diagnostics(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_diag < 1.0:
            return
        self._last_diag = now
        st = plant_status(
            self.plant,
            self.config.clock_mode,
            self.timeouts,
            {c: g.rejected for c, g in self.guard.items()},
            self.missed_steps,
            self.latency_s,
            latency_max_s=self.latency_max_s,
            age_histogram=self.age_histogram,
            guards=self.guard,
            lost=self.lost,
            incompatible=self.incompatible,
            commands_lost={c: g.lost for c, g in self.command_gaps.items()},
            recorder=self.recorder_pacing,
        )
        status = DiagnosticStatus(
            level=bytes([st.level]),
            name=st.name,
            message=st.message,
            hardware_id=st.hardware_id,
            values=[KeyValue(key=k, value=v) for k, v in st.values.items()]
            + [KeyValue(key="scheduling", value=self.scheduling())],
        )
        arr = DiagnosticArray(status=[status])
        # graph time: the stamp of the latest sample (bridge_graph.graph_clock)
        arr.header.stamp.sec, arr.header.stamp.nanosec = split_stamp(self.stamp_ns)
        self.pub_diag.publish(arr)

    # -- lockstep (event driven, so that other nodes can share the executor) ----------------
    def start_lockstep(self) -> None:
        """Wait up to startup_wait_s for the tendons (and the startup_wait_for nodes), then
        publish sample 0 and go."""
        self._startup_deadline = time.monotonic() + self.config.startup_wait_s
        self._waiting = []
        self._deadline = math.inf
        self._lockstep_timer = self.create_timer(0.02, self._lockstep_poll)

    def _subscriber_nodes(self, topic: str) -> set[tuple[str, str]]:
        """(namespace, name) of the nodes known to subscribe to `topic`."""
        infos = self.get_subscriptions_info_by_topic(topic)
        return {(i.node_namespace, i.node_name) for i in infos if i.node_name != UNKNOWN_NODE}

    def _tendons_connected(self) -> bool:
        """Each cable's tendon is there: a node that publishes its command topic subscribes to
        its anchorage topic. (By node: a recorder or a monitor subscribed to the anchorage
        topics does not stand for a tendon whose subscription is not matched yet, which
        would miss sample 0 and leave the plant waiting for its answer.)"""
        for c in CABLES:
            publishers = self._command_publisher_nodes(c)
            if not publishers & self._subscriber_nodes(self.pub_anchorage[c].topic_name):
                return False
        return True

    def _command_publisher_nodes(self, cable: str) -> set[tuple[str, str]]:
        """(namespace, name) of the nodes known to publish `cable`'s command topic."""
        infos = self.get_publishers_info_by_topic(self.command_topic[cable])
        return {(i.node_namespace, i.node_name) for i in infos if i.node_name != UNKNOWN_NODE}

    def _on_recorder_matched(self, msg: String) -> None:
        self.recorder_matched = {c for c in msg.data.split(",") if c}

    def _unrecorded_tendons(self) -> list[str]:
        """The cables with a tendon in the graph whose commands a recorder named in
        startup_wait_for has not reported matched yet (contract.RECORDER_MATCHED_TOPIC)."""
        if RECORDER_NODE not in self.config.startup_wait_for:
            return []
        self.count_command_publishers()
        matched = self.recorder_matched or set()
        return [c for c in CABLES if c not in matched and self.command_publishers[c] > 0]

    def _on_supervisor_reached(self, name: str, msg: String) -> None:
        self.supervisor_reached[name] = {n for n in msg.data.split(",") if n}

    def _tendon_nodes(self) -> set[str]:
        """The fully qualified names of the nodes that publish a command topic."""
        return {full_node_name(*n) for c in CABLES for n in self._command_publisher_nodes(c)}

    def _awaited_missing(self) -> dict[str, str]:
        """The nodes of startup_wait_for that are not ready yet, each with what it lacks. A
        supervisor (a node that publishes its SUPERVISOR_REACHABLE_TOPIC) is ready when it
        reports reaching every tendon node found; any other node when it subscribes to every
        sample topic."""
        wanted = self.config.startup_wait_for
        if not wanted:
            return {}
        subscribed = set(wanted)
        for topic in self.sample_topics:
            subscribed &= {name for _ns, name in self._subscriber_nodes(topic)}
        present = {name for name, _ns in self.get_node_names_and_namespaces()}
        missing: dict[str, str] = {}
        for name in wanted:
            sub = self._reach_subs.get(name)
            if name not in present:
                missing[name] = "not found in the graph"
            elif sub is not None and sub.get_publisher_count() > 0:
                unreached = self._tendon_nodes() - self.supervisor_reached.get(name, set())
                if unreached:
                    missing[name] = (
                        f"not reaching the lifecycle services of {', '.join(sorted(unreached))}"
                    )
            elif name not in subscribed:
                missing[name] = "not subscribed to every sample topic"
        return missing

    def _warn_unready(self) -> None:
        """At the end of the startup wait: a warning for each node of startup_wait_for that is
        not ready, and for the tendons whose commands the recorder has not matched."""
        absent = self._awaited_missing()
        if absent:
            self.get_logger().warn(
                "starting without "
                + "; ".join(f"{name} ({why})" for name, why in absent.items())
                + f" (startup_wait_for) after {self.config.startup_wait_s:g} s"
            )
        unrecorded = self._unrecorded_tendons()
        if unrecorded:
            self.get_logger().warn(
                f"starting before {RECORDER_NODE} has matched the commands of "
                f"{', '.join(unrecorded)} after {self.config.startup_wait_s:g} s: their "
                "first commands may be missing from the bag"
            )

    def _startup_wait_over(self, tendons: bool) -> bool:
        """Whether the startup wait ends now: the startup_wait_for nodes are ready, the
        recorder has matched the commands of the tendons found, and (with tendons) every
        cable's tendon is connected; or startup_wait_s has passed. Ends it if so."""
        assert self._startup_deadline is not None  # waiting
        ready = (
            (not tendons or self._tendons_connected())
            and not self._awaited_missing()
            and not self._unrecorded_tendons()
        )
        if not ready and time.monotonic() < self._startup_deadline:
            return False
        self._startup_deadline = None
        return True

    def _lockstep_poll(self) -> None:
        """Timer: the startup wait, then the command timeout of the current sample."""
        if self.finished:
            return
        if self._startup_deadline is not None:
            if not self._startup_wait_over(tendons=True):
                return
            self.count_command_publishers(now=True)
            missing = [c for c in CABLES if self.command_publishers[c] == 0]
            if missing:
                self.get_logger().warn(
                    f"running without tendon(s) {', '.join(missing)}: rams held at neutral"
                )
            self._warn_unready()
            self._publish_and_wait()
            return
        if self.recorder_pacing.waiting:
            self._recorder_check()
            return
        if self._waiting and time.monotonic() >= self._deadline:
            for c in self._waiting:
                self.timeouts[c] += 1
            self.get_logger().warn(
                f"no command from {', '.join(self._waiting)} within "
                f"{self.config.command_timeout_s:g} s for t = {stamp_to_s(self.stamp_ns):.3f} s;"
                " holding the last command",
                throttle_duration_sec=5.0,
            )
            self._waiting = []
            self._advance_lockstep()

    def _publish_and_wait(self) -> None:
        """Publish the current sample and wait for the running tendons' answers.

        With no tendon running the plant is `free_running`: whoever spins it then calls
        free_run_batch() between spins (main() here, or a node group), so that the executor
        (and a recorder beside it) gets its turn between batches. (Zero-period timers and
        guard conditions do not work on rclpy's EventsExecutor, so the plant cannot schedule
        itself that fast.)
        """
        if not self._hold_for_recorder():
            self._publish_sample_now()

    # -- the recorder's back-pressure ----------------------------------------------------------
    def _on_recorder_progress(self, msg: Header) -> None:
        """A recorder has written the deck samples up to msg.stamp."""
        self.recorder_pacing.progress(
            sample_index(time_ns(msg.stamp), self.config.rate_hz), time.monotonic()
        )
        if self.recorder_pacing.waiting and not self.finished:
            self._recorder_check()

    def _hold_for_recorder(self) -> bool:
        """True (and the plant waits) if publishing the current sample would put it more
        than recorder_max_lag_samples ahead of a recorder that reports its progress."""
        pacing = self.recorder_pacing
        if not pacing.ahead(self.plant.k) or not self._recorder_there():
            return False
        pacing.begin_wait(time.monotonic())
        self._free_running = False
        return True

    def _recorder_there(self) -> bool:
        """A recorder publishes its progress (one that went away is not waited for)."""
        self.count_command_publishers()
        return self._progress_publishers > 0

    def _recorder_check(self) -> None:
        """While waiting for the recorder: go on once it has caught up, has gone, or has made
        no progress for command_timeout_s (the bag may then miss messages: WARN); publish one
        sample at each RECORDER_KEEPALIVE_S of waiting."""
        pacing = self.recorder_pacing
        now = time.monotonic()
        caught_up = not pacing.ahead(self.plant.k)
        gone = not caught_up and not self._recorder_there()
        expired = not (caught_up or gone) and pacing.expired(now)
        keepalive = not (caught_up or gone or expired) and pacing.keepalive_due(now)
        if not (caught_up or gone or expired or keepalive):
            return
        pacing.end_wait(now, timed_out=expired, keepalive=keepalive)
        if expired:
            self.get_logger().warn(
                f"the recorder wrote nothing new for {pacing.timeout_s:g} s (it is "
                f"{pacing.lag(self.plant.k)} samples behind): going on without waiting for it "
                "until it reports progress again; the bag may miss messages",
                throttle_duration_sec=5.0,
            )
            self.publish_diagnostics(force=True)
        if gone:
            self.get_logger().warn("the recorder that reported its progress is gone")
        self._publish_sample_now()

    def _publish_sample_now(self) -> None:
        """Publish the held sample and wait for the tendons, past the recorder's check."""
        self.publish_sample()
        self._waiting = [c for c in self.running_tendons() if not self.answered(c)]
        self._free_running = not self._waiting
        if self._waiting:
            self._deadline = time.monotonic() + self.config.command_timeout_s

    @property
    def free_running(self) -> bool:
        """True while the plant steps without waiting for any tendon."""
        return self._free_running and not self.finished

    def free_run_batch(self) -> None:
        """Advance up to FREE_RUN_BATCH samples while no tendon is running."""
        if not self.free_running:
            return
        for _ in range(FREE_RUN_BATCH):
            if self.finished or not self._step_lockstep():
                return
            self._publish_and_wait()
            if not self._free_running:  # a tendon appeared: wait for its answers again
                return

    def _step_lockstep(self) -> bool:
        """Advance one sample; False when the run is over."""
        if self.duration_reached():
            self.finish()
        elif self.advance():
            self.publish_diagnostics()
            return True
        self.publish_diagnostics(force=True)
        return False

    def _advance_lockstep(self) -> None:
        if self._step_lockstep():
            self._publish_and_wait()

    def _lockstep_answer(self, cable: str) -> None:
        """A command arrived: advance once every running tendon has answered this sample."""
        if cable in self._waiting and self.answered(cable):
            self._waiting.remove(cable)
            if not self._waiting:
                self._advance_lockstep()

    def start(self) -> None:
        """Start stepping in the configured clock mode (spin the node's executor after)."""
        if self.config.clock_mode == "lockstep":
            self.start_lockstep()
        else:
            self.start_realtime()

    # -- realtime --------------------------------------------------------------------------
    def start_realtime(self) -> None:
        """Start the wall timer, once the startup_wait_for nodes are ready if it names any
        (at most startup_wait_s; the tendons are not waited for: a deck's sensors do not wait
        for its controllers, and the rams hold neutral until their commands come)."""
        if not self.config.startup_wait_for:
            self._start_ticking()
            return
        self._startup_deadline = time.monotonic() + self.config.startup_wait_s
        self._startup_timer = self.create_timer(0.02, self._realtime_startup_poll)

    def _realtime_startup_poll(self) -> None:
        if self._startup_deadline is None or self.finished:
            return
        if not self._startup_wait_over(tendons=False):
            return
        if self._startup_timer is not None:
            self._startup_timer.cancel()
        self._warn_unready()
        self._start_ticking()

    def _start_ticking(self) -> None:
        """Publish sample 0 and tick at the rate from now on."""
        period = 1.0 / self.config.rate_hz
        self._next_tick = time.monotonic() + period
        self.publish_sample()
        self.create_timer(period, self._tick)

    def take_queued_commands(self) -> int:
        """Take every command already queued for the rams (each through _on_command, oldest
        first); how many. An executor takes one message per subscription per turn: a realtime
        plant busy at its machine's limit turns about once a sample, so a backlog of commands,
        once built by a hiccup, stayed (measured at load 8 to 12 on 2 cores: commands 50 to
        100 ms old at the tick, the p99 70 ms, where the loop's own latency is a few ms)."""
        n = 0
        for cable, sub in self._command_subs.items():
            for msg in take_decoded(sub):
                self._on_command(cable, msg)
                n += 1
        return n

    def _tick(self) -> None:
        if self.finished:
            return
        self.take_queued_commands()  # the rams get what has arrived, all of it
        now = time.monotonic()
        period = 1.0 / self.config.rate_hz
        late = now - self._next_tick
        if late > period:
            self.missed_steps += int(late // period)
        self._next_tick += period * max(1, 1 + int(late // period))
        if self.duration_reached():
            self.finish()
            return
        if not self.advance():
            return
        self.publish_sample()
        self.publish_diagnostics()


def main(argv: list[str] | None = None) -> int:
    """Entry point of `ros2 run bridge_plant plant` (bridge_graph.spinning: the EventsExecutor
    unless BRIDGE_EXECUTOR says otherwise; Ctrl-C and SIGTERM end the run between callbacks)."""
    try:
        kind = spinning.executor_kind()
    except ValueError as exc:
        print(f"plant: error: {exc}", file=sys.stderr)
        return EXIT_BAD_PARAMETERS
    stop = spinning.StopRequest().install()
    spinning.init(argv if argv is not None else sys.argv)
    code = 0
    node: PlantNode | None = None
    executor = None
    try:
        try:
            node = PlantNode()
        except (ParameterError, ParameterException) as exc:
            # rclpy refuses out-of-range or mistyped values with ParameterException
            print(f"plant: error: {exc}", file=sys.stderr)
            return EXIT_BAD_PARAMETERS
        node.realtime_guard = spinning.enter_realtime(node)  # before the loop starts
        executor = spinning.make_executor(kind, context=node.context)
        executor.add_node(node)
        spinning.announce(node, kind)
        realtime.freeze_heap()  # before start(): a realtime plant's ticks are due from there
        node.start()
        while not stop.requested and rclpy.ok(context=node.context) and not node.finished:
            executor.spin_once(timeout_sec=0.0 if node.free_running else 0.1)
            node.free_run_batch()
        code = node.exit_code
        if node.finished:
            node.flush()  # the last samples reach the recorder before the plant goes
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
