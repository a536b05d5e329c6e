#!/usr/bin/env python3
"""The floor of a lockstep step in rclpy: the graph's topology with nodes that do no work.
A script, not a test (results: BENCHMARKS.md, "The floor of a lockstep step").

    source ros_ws/activate
    python tests/benchmarks/bench_floor.py                 # about 4 min
    python tests/benchmarks/bench_floor.py --steps 4000 --pings 4000

An echo plant publishes what the plant publishes at each step (the four anchorages, the deck,
the wind, /clock: the real message types, topics and QoS) and waits for one command from each
of four echo tendons, which answer each anchorage sample at once with a TendonCommand (the
tendons' QoS, their 0.5 s liveliness lease included). Nothing else happens: no physics, no law,
no guard, no statistics. Whatever a step of the real graph costs above this is the nodes' own
work; the floor itself is what rclpy and Fast DDS take to move one step's messages.

Variants: all five in one process on one EventsExecutor; the same with an observer that takes
the ten per-step topics the monitor takes (empty callbacks); the tendons in four processes of
their own; and each without the commands' liveliness lease, to show its share. Beside them, the
real plant and tendons of bench_graph.py's lockstep rows (the storm's law with its dither,
Bridge 2 at 45 m/s, 200 Hz) on the same executor. Then the echo graph in realtime (the plant on
a 200 Hz wall timer, the tendons in processes of their own): each command's delay from its
sample's publish, the floor of the sensor-to-ram latency. Ratios are against the
EventsExecutor ping-pong (bench_graph.py's, two processes) of the same run.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))  # bench_graph beside this script
sys.path.insert(0, str(HERE.parents[1]))  # tests/, for support
from bench_graph import (  # noqa: E402
    Bench,
    Children,
    end_group,
    isolate_graph,
    load,
    machine,
    machine_line,
    make_executor,
    spin_batches_until,
    spin_child,
    spin_until,
)

from bridge_graph.realtime import enter_fifo, leave_fifo  # noqa: E402
from support.latency import percentiles_us  # noqa: E402

RATE_HZ = 200.0
#: The main job's sample rate, Hz: a step floor F us allows at most 1e6 / (F x this) x real time.
MAIN_JOB_RATE_HZ = 100.0


def qos_sets(lease: bool) -> tuple[Any, Any, Any]:
    """(sample QoS, the plant's command QoS, the tendons' command QoS) as the nodes make them;
    lease False: the same without the commands' liveliness lease."""
    from rclpy.qos import LivelinessPolicy, QoSProfile

    from bridge_controller.tendon_node import COMMAND_DEPTH
    from bridge_plant.plant_node import COMMAND_QOS, GRAPH_QOS, command_qos

    plant_in = command_qos(RATE_HZ, 0.1)
    tendon_out = QoSProfile(
        history=COMMAND_QOS.history,
        depth=COMMAND_DEPTH,
        reliability=COMMAND_QOS.reliability,
        liveliness=COMMAND_QOS.liveliness,
        liveliness_lease_duration=COMMAND_QOS.liveliness_lease_duration,
    )
    if not lease:
        for q in (plant_in, tendon_out):
            q.liveliness = LivelinessPolicy.SYSTEM_DEFAULT
            q.liveliness_lease_duration = QoSProfile(depth=1).liveliness_lease_duration
    return GRAPH_QOS, plant_in, tendon_out


def make_echo_tendon(context: Any, cable: str, lease: bool) -> Any:
    """A node that answers each sample on the cable's anchorage topic with a command, the
    sample's stamp on it."""
    import rclpy

    from bridge_graph.contract import anchorage_topic, command_topic
    from bridge_msgs.msg import AnchorageState, TendonCommand

    sample_qos, _, out_qos = qos_sets(lease)
    node = rclpy.create_node(f"echo_tendon_{cable}", context=context)
    pub = node.create_publisher(TendonCommand, command_topic(cable), out_qos)
    out = TendonCommand(cable_id=cable)

    def on_sample(msg: AnchorageState) -> None:
        out.header.stamp = msg.header.stamp
        out.ram_displacement_m = 0.0
        pub.publish(out)

    node.create_subscription(AnchorageState, anchorage_topic(cable), on_sample, sample_qos)
    return node


def make_observer(context: Any) -> Any:
    """A node that takes the ten per-step topics the monitor takes, with empty callbacks."""
    import rclpy

    from bridge_graph.contract import (
        CABLES,
        DECK_TOPIC,
        WIND_TOPIC,
        anchorage_topic,
        command_topic,
    )
    from bridge_msgs.msg import AnchorageState, DeckState, TendonCommand, WindState

    sample_qos, _, _ = qos_sets(True)
    node = rclpy.create_node("echo_observer", context=context)
    taken = node.taken = [0]  # type: ignore[attr-defined]

    def take(_msg: Any) -> None:
        taken[0] += 1

    node.create_subscription(DeckState, DECK_TOPIC, take, sample_qos)
    node.create_subscription(WindState, WIND_TOPIC, take, sample_qos)
    for c in CABLES:
        node.create_subscription(AnchorageState, anchorage_topic(c), take, sample_qos)
        node.create_subscription(TendonCommand, command_topic(c), take, sample_qos)
    return node


class EchoPlant:
    """Publishes a step's seven messages, then waits for the four commands of that step."""

    def __init__(self, context: Any, lease: bool) -> None:
        import rclpy
        from rosgraph_msgs.msg import Clock

        from bridge_graph.contract import (
            CABLES,
            CLOCK_TOPIC,
            DECK_TOPIC,
            WIND_TOPIC,
            anchorage_topic,
            command_topic,
            sample_stamp_ns,
            split_stamp,
            time_ns,
        )
        from bridge_msgs.msg import AnchorageState, DeckState, TendonCommand, WindState

        self._stamp = sample_stamp_ns
        self._split = split_stamp
        sample_qos, in_qos, _ = qos_sets(lease)
        self.node = rclpy.create_node("echo_plant", context=context)
        n = self.node
        self.pubs = [
            (n.create_publisher(AnchorageState, anchorage_topic(c), sample_qos), AnchorageState())
            for c in CABLES
        ]
        self.pubs += [
            (n.create_publisher(DeckState, DECK_TOPIC, sample_qos), DeckState()),
            (n.create_publisher(WindState, WIND_TOPIC, sample_qos), WindState()),
        ]
        self.clock_pub, self.clock = n.create_publisher(Clock, CLOCK_TOPIC, sample_qos), Clock()
        self.k = -1
        self.answered = 0
        self.waiting_ns = -1
        #: realtime: wall time (perf_counter, s) each stamp went out, and the commands' delays
        self.sent_s: dict[int, float] = {}
        self.delays_s: list[float] = []
        self.realtime = False

        def on_command(msg: TendonCommand) -> None:
            if self.realtime:
                sent = self.sent_s.get(time_ns(msg.header.stamp))
                if sent is not None:
                    self.delays_s.append(time.perf_counter() - sent)
                return
            if time_ns(msg.header.stamp) == self.waiting_ns:
                self.answered += 1
                if self.answered == len(CABLES):
                    self.publish_next()

        self.subs = [
            n.create_subscription(TendonCommand, command_topic(c), on_command, in_qos)
            for c in CABLES
        ]

    def publish_next(self) -> None:
        self.k += 1
        self.answered = 0
        self.waiting_ns = self._stamp(self.k, RATE_HZ)
        sec, nsec = self._split(self.waiting_ns)
        for pub, msg in self.pubs:
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
            pub.publish(msg)
        self.clock.clock.sec, self.clock.clock.nanosec = sec, nsec
        self.clock_pub.publish(self.clock)
        if self.realtime:
            self.sent_s[self.waiting_ns] = time.perf_counter()
            self.sent_s.pop(self._stamp(self.k - 1000, RATE_HZ), None)

    def connected(self, observer: bool) -> bool:
        """Every echo tendon (and the observer) matched with the plant both ways."""
        sample_readers = 2 if observer else 1
        return all(p.get_subscription_count() >= sample_readers for p, _ in self.pubs[:4]) and all(
            s.get_publisher_count() >= 1 for s in self.subs
        )


def role_tendon(cable: str, lease: bool, max_s: float, priority: int) -> int:
    """One echo tendon in a process of its own (EventsExecutor) until SIGINT or max_s, its
    threads under SCHED_FIFO at `priority` above 0."""
    import rclpy

    fifo = enter_fifo(priority)
    if fifo.refused:
        print(f"echo tendon: SCHED_FIFO refused: {fifo.refused}", file=sys.stderr)
        return 2
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    return spin_child(ctx, make_echo_tendon(ctx, cable, lease), "events", max_s)


class Floor:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.children = Children()
        self.logdir = Path(tempfile.mkdtemp(prefix="bench_floor_"))

    def say(self, text: str) -> None:
        print(f"[bench] {time.strftime('%H:%M:%S')} {text}", file=sys.stderr, flush=True)

    def run(self, tendons_apart: bool, observer: bool, lease: bool) -> dict[str, Any]:
        """Steps of the echo graph: the plant in this process; the tendons in it too or in
        processes of their own; the observer beside the plant."""
        import rclpy

        from bridge_graph.contract import CABLES

        self.say(
            f"echo graph: tendons {'in 4 processes' if tendons_apart else 'in this process'}"
            f"{', observer' if observer else ''}, lease {'on' if lease else 'off'}"
        )
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        ex = make_executor("events", ctx)
        nodes: list[Any] = []
        try:
            plant = EchoPlant(ctx, lease)
            nodes.append(plant.node)
            if tendons_apart:
                for c in CABLES:
                    argv = [sys.executable, str(HERE), "--role", "tendon", "--cable", c]
                    argv += [] if lease else ["--no-lease"]
                    self.children.start(argv, self.logdir / f"tendon_{c}.log")
            else:
                nodes += [make_echo_tendon(ctx, c, lease) for c in CABLES]
            obs = make_observer(ctx) if observer else None
            if obs is not None:
                nodes.append(obs)
            for node in nodes:
                ex.add_node(node)
            if not spin_until(
                ex, lambda: self.children.check() or plant.connected(observer), 60.0, 0.05
            ):
                raise RuntimeError("the echo graph did not connect in 60 s")
            spin_until(ex, lambda: False, 0.5, 0.05)
            warm, steps = 200, self.args.steps
            plant.publish_next()
            # in the batches a node group spins in
            if not spin_batches_until(ex, plant.node, lambda: plant.k >= warm, 60.0):
                raise RuntimeError("the echo graph did not step")
            t0, k0 = time.perf_counter(), plant.k
            if not spin_batches_until(ex, plant.node, lambda: plant.k >= warm + steps, 600.0):
                raise RuntimeError(f"the echo graph stalled at step {plant.k}")
            wall = time.perf_counter() - t0
            n = plant.k - k0
            res = {"steps": n, "step_us": 1e6 * wall / n}
            if obs is not None:
                res["observer_taken_per_step"] = obs.taken[0] / max(1, plant.k)
            return res
        finally:
            end_group(ctx, ex, nodes)
            self.children.stop()  # SIGINT first, then SIGTERM, then SIGKILL

    def run_realtime(self, seconds: float) -> dict[str, Any]:
        """The echo plant ticking at RATE_HZ on a wall timer, the four echo tendons in processes
        of their own: each command's delay from its sample's publish (after the first 2 s)."""
        import rclpy
        from rclpy.clock import Clock, ClockType

        from bridge_graph.contract import CABLES

        self.say(f"echo graph in realtime at {RATE_HZ:g} Hz, tendons in 4 processes, {seconds:g} s")
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        ex = make_executor("events", ctx)
        plant = EchoPlant(ctx, lease=True)
        fifo = enter_fifo(self.args.priority)
        if fifo.refused:
            raise RuntimeError(f"SCHED_FIFO refused: {fifo.refused}")
        try:
            for c in CABLES:
                argv = [sys.executable, str(HERE), "--role", "tendon", "--cable", c]
                argv += ["--priority", str(self.args.priority)]
                self.children.start(argv, self.logdir / f"rt_tendon_{c}.log")
            ex.add_node(plant.node)
            if not spin_until(
                ex, lambda: self.children.check() or plant.connected(False), 60.0, 0.05
            ):
                raise RuntimeError("the echo graph did not connect in 60 s")
            spin_until(ex, lambda: False, 0.5, 0.05)
            plant.realtime = True
            period = 1.0 / RATE_HZ
            start = time.perf_counter()
            plant.node.create_timer(
                period, plant.publish_next, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )
            spin_until(ex, lambda: time.perf_counter() - start > 2.0, 10.0, 0.01)
            plant.delays_s.clear()
            t0, k0 = time.perf_counter(), plant.k
            spin_until(ex, lambda: time.perf_counter() - t0 > seconds, seconds + 10, 0.01)
            res = percentiles_us(plant.delays_s)
            res["ticks"] = plant.k - k0
            res["ticks_due"] = round((time.perf_counter() - t0) / period)
            return res
        finally:
            end_group(ctx, ex, [plant.node])
            self.children.stop()
            leave_fifo()


VARIANTS = (
    # (label, tendons in processes of their own, observer, lease)
    ("1 process: plant + 4 tendons", False, False, True),
    ("1 process: plant + 4 tendons, no lease", False, False, False),
    ("1 process: plant + 4 tendons + observer", False, True, True),
    ("processes: plant, 4 tendons", True, False, True),
    ("processes: plant, 4 tendons, no lease", True, False, False),
)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_floor", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=3000, help="timed steps per variant (3000)")
    p.add_argument("--pings", type=int, default=2000, help="ping-pong round trips (2000)")
    p.add_argument(
        "--realtime-s", type=float, default=60.0, help="wall s of the realtime echo graph (60)"
    )
    p.add_argument(
        "--priority",
        type=int,
        default=0,
        help="SCHED_FIFO priority of the realtime echo graph's processes (0: normal scheduler)",
    )
    p.add_argument("--role", choices=("tendon",), help=argparse.SUPPRESS)
    p.add_argument("--cable", help=argparse.SUPPRESS)
    p.add_argument("--no-lease", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.role == "tendon":
        return role_tendon(args.cable, not args.no_lease, max_s=600.0, priority=args.priority)
    if args.steps < 100 or args.pings < 10:
        print("bench_floor: error: --steps >= 100 and --pings >= 10", file=sys.stderr)
        return 2
    try:
        import rclpy  # noqa: F401

        import bridge_msgs.msg  # noqa: F401
    except ImportError as exc:
        print(f"bench_floor: error: {exc}; source ros_ws/activate first", file=sys.stderr)
        return 2
    isolate_graph()
    f = Floor(args)
    start_load = load()
    rows = []
    real = Bench(args)
    runs: list[tuple[str, Any]] = [
        (label, lambda a=apart, o=observer, le=lease: f.run(a, o, le))
        for label, apart, observer, lease in VARIANTS
    ]
    runs += [
        (
            "the real nodes, 1 process: plant + 4 tendons",
            lambda: real.lockstep_one_process(args.steps, "events", full=False),
        ),
        (
            "the real nodes, processes: plant, 4 tendons",
            lambda: real.lockstep_processes(args.steps, full=False, kind="events"),
        ),
    ]
    rt: dict[str, Any] = {}
    try:
        ping = real.pingpong("events", args.pings)  # bench_graph's, the same executor
        for label, fn in runs:
            try:
                rows.append((label, fn()))
            except Exception as exc:  # one failed variant must not lose the others' figures
                f.say(f"failed: {exc!r}")
                rows.append((label, {"error": str(exc)[:120]}))
        if args.realtime_s > 0:
            try:
                rt = f.run_realtime(args.realtime_s)
            except Exception as exc:
                f.say(f"failed: {exc!r}")
                rt = {"error": str(exc)[:120]}
    finally:
        f.children.stop()
        real.children.stop()
    print(machine_line(machine()))
    print(f"load average (1/5/15 min): start {start_load}, end {load()}")
    print()
    print(
        f"ping-pong round trip, events executor, 2 processes: p50 {ping['p50_us']:.0f} us, "
        f"p99 {ping['p99_us']:.0f} us, lost {ping['lost']}"
    )
    print()
    print(
        "| echo graph (no work in any node) | steps | us/step | step / RTT p50 "
        "| x real time at 100 Hz, at most |"
    )
    print("|---|---|---|---|---|")
    for label, r in rows:
        if "error" in r:
            print(f"| {label} | failed: {r['error']} | | | |")
            continue
        ratio = r["step_us"] / ping["p50_us"]
        xrt = 1e6 / (r["step_us"] * MAIN_JOB_RATE_HZ)
        print(f"| {label} | {r['steps']} | {r['step_us']:.0f} | {ratio:.2f} | {xrt:.1f} |")
    if rt:
        print()
        if "error" in rt:
            print(f"realtime echo graph: failed: {rt['error']}")
        else:
            print(
                f"realtime echo graph, {RATE_HZ:g} Hz, plant + 4 tendon processes, "
                f"{rt['n']} commands: sample-to-command p50 {rt['p50_us']:.0f} us, "
                f"p99 {rt['p99_us']:.0f} us ({rt['p99_us'] / ping['p99_us']:.2f} x the "
                f"ping-pong p99), max {rt['max_us']:.0f} us; {rt['ticks']} ticks of "
                f"{rt['ticks_due']} due; SCHED_FIFO priority {args.priority}"
            )
    (f.logdir / "results.json").write_text(
        json.dumps({"pingpong": ping, "rows": dict(rows), "realtime": rt})
    )
    print(f"\n(logs in {f.logdir})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
