"""The processes of the TLS-links test (ros_ws/src/bridge_bringup/test/test_tls_links.py).

    python -m support.tls_peer plant|tendons|intruder --out RESULT.json [--seconds S]
    (with tests/ on PYTHONPATH)

Each is one ROS participant whose transports come from the environment's Fast DDS profile
(`bridge-tls run BUNDLE -- ...` for the graph; a profile of the test's for an intruder), and
writes what it counted to RESULT.json when it ends:

- plant: the lockstep plant (Bridge 2, 30 m/s, seed 7, 100 Hz) and a witness node in the same
  participant that counts the commands arriving on the four command topics, the tendons' per
  cable and each intruder's (by its frame_id, INTRUDER_FRAME + its name) apart. Prints
  PLANT_RUNNING once the loop has advanced RUNNING_STEPS samples; runs until SIGINT or SIGTERM.
- tendons: the four tendon nodes (acceleration feedback, active) and a witness that counts the
  anchorage samples they receive; until SIGINT or SIGTERM.
- intruder: counts every sample of the plant's topics it receives (prints FIRST_SAMPLE at the
  first) and publishes a command for a_left at 20 Hz with the ram's QoS (so that only the link
  can refuse it), marked with its --name; for --seconds or until SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from bridge_graph.contract import (
    CABLES,
    CLOCK_TOPIC,
    COMMAND_LEASE_S,
    DECK_TOPIC,
    WIND_TOPIC,
    anchorage_topic,
    command_topic,
)
from bridge_graph.spinning import StopRequest
from bridge_msgs.msg import AnchorageState, DeckState, TendonCommand, WindState

PRESET, SEED, RATE_HZ, WIND_MPS = "flexible", 7, 100.0, 30.0
#: The plant's duration, s of simulated time: longer than any test lets it run.
RUN_S = 3600.0
#: The frame_id of an intruder's commands, before its name (the witness tells them apart).
INTRUDER_FRAME = "intruder:"
#: The line the plant prints once its loop is running, and after how many samples.
PLANT_RUNNING = "tls_peer: plant loop running"
RUNNING_STEPS = 50
#: The line an intruder prints when its first sample comes.
FIRST_SAMPLE = "tls_peer: intruder got a sample"
#: How often the intruder publishes its command, Hz.
INTRUDER_HZ = 20.0


def _qos(command: bool) -> QoSProfile:
    """The plant's GRAPH_QOS, or (`command`) its COMMAND_QOS: the same values, without importing
    the plant (two seconds of start-up that each intruder would spend)."""
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000)
    qos.reliability = ReliabilityPolicy.RELIABLE
    if command:
        qos.liveliness = LivelinessPolicy.AUTOMATIC
        qos.liveliness_lease_duration = Duration(seconds=COMMAND_LEASE_S)
    return qos


GRAPH, COMMAND = _qos(command=False), _qos(command=True)


def _plant(ctx: Any, name: str) -> tuple[list[Node], Any]:
    from support.lockstep_graph import lockstep_nodes

    steps = int(RUN_S * RATE_HZ)  # more than a test runs: it stops the plant
    plant, _ = lockstep_nodes(ctx, PRESET, SEED, RATE_HZ, WIND_MPS, steps, None, 60.0)
    witness = Node("tls_plant_witness", context=ctx)
    tendon = dict.fromkeys(CABLES, 0)
    intruders: dict[str, int] = {}

    def on_command(cable: str, msg: TendonCommand) -> None:
        frame = msg.header.frame_id
        if frame.startswith(INTRUDER_FRAME):
            name = frame[len(INTRUDER_FRAME) :]
            intruders[name] = intruders.get(name, 0) + 1
        else:
            tendon[cable] += 1

    for c in CABLES:
        witness.create_subscription(
            TendonCommand, command_topic(c), lambda m, c=c: on_command(c, m), COMMAND
        )
    announced = [False]

    def result() -> dict[str, Any]:
        return {
            "steps": plant.plant.k,
            "timeouts": sum(plant.timeouts.values()),
            "commands": tendon,
            "intruder_commands": intruders,
            "guard_trips": {c: plant.guard[c].trips for c in CABLES},
        }

    def poll() -> None:
        if not announced[0] and plant.plant.k >= RUNNING_STEPS:
            announced[0] = True
            print(PLANT_RUNNING, flush=True)
        if plant.free_running:
            plant.free_run_batch()

    plant.start()
    return [plant, witness], (result, poll, lambda: plant.free_running)


def _tendons(ctx: Any, name: str) -> tuple[list[Node], Any]:
    from bridge_plant.bridge import load_bridge
    from support.lockstep_graph import active_tendons, tendon_gains

    nodes: list[Node] = list(
        active_tendons(ctx, tendon_gains(load_bridge(PRESET), "acceleration", 0.1, 10.0))
    )
    witness = Node("tls_tendon_witness", context=ctx)
    samples = dict.fromkeys(CABLES, 0)
    for c in CABLES:
        witness.create_subscription(
            AnchorageState,
            anchorage_topic(c),
            lambda m, c=c: samples.__setitem__(c, samples[c] + 1),
            GRAPH,
        )
    return [*nodes, witness], (lambda: {"samples": samples}, lambda: None, lambda: False)


def _intruder(ctx: Any, name: str) -> tuple[list[Node], Any]:
    node = Node("tls_intruder", context=ctx)
    samples: dict[str, int] = {}
    started = time.monotonic()
    first: list[float] = []  # when the first sample came, s after the node was made

    def count(topic: str) -> Any:
        samples[topic] = 0

        def on_sample(msg: Any) -> None:
            samples[topic] += 1
            if not first:
                first.append(time.monotonic() - started)
                print(FIRST_SAMPLE, flush=True)

        return on_sample

    for c in CABLES:
        node.create_subscription(AnchorageState, anchorage_topic(c), count(c), GRAPH)
    node.create_subscription(DeckState, DECK_TOPIC, count(DECK_TOPIC), GRAPH)
    node.create_subscription(WindState, WIND_TOPIC, count(WIND_TOPIC), GRAPH)
    node.create_subscription(Clock, CLOCK_TOPIC, count(CLOCK_TOPIC), GRAPH)
    pub = node.create_publisher(TendonCommand, command_topic("a_left"), COMMAND)
    sent = [0]

    def attack() -> None:
        cmd = TendonCommand(cable_id="a_left", ram_displacement_m=0.0, mode=1)
        cmd.header.frame_id = INTRUDER_FRAME + name
        pub.publish(cmd)
        sent[0] += 1

    node.create_timer(1.0 / INTRUDER_HZ, attack)
    return [node], (
        lambda: {
            "samples": samples,
            "sent": sent[0],
            "first_sample_s": first[0] if first else None,
            "ran_s": time.monotonic() - started,
        },
        lambda: None,
        lambda: False,
    )


ROLES = {"plant": _plant, "tendons": _tendons, "intruder": _intruder}


def main(argv: list[str] | None = None) -> int:
    """Run one role until its time is up (--seconds) or SIGINT/SIGTERM; write its counts."""
    parser = argparse.ArgumentParser(prog="tls_peer")
    parser.add_argument("role", choices=sorted(ROLES))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--seconds", type=float, default=float("inf"))
    parser.add_argument("--name", default="", help="the intruder's name, in its commands")
    args = parser.parse_args(argv)
    # SIGINT and SIGTERM set a flag that ends the role's loop at its next turn (a
    # KeyboardInterrupt raised by a handler could land in an object's __del__, where Python
    # ignores it: the plant then ran on until the test killed it, without writing its counts)
    stop = StopRequest().install()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, signal_handler_options=rclpy.SignalHandlerOptions.NO)
    ex = SingleThreadedExecutor(context=ctx)
    nodes: list[Node] = []
    result: Any = dict
    try:
        nodes, (result, poll, busy) = ROLES[args.role](ctx, args.name)
        for n in nodes:
            ex.add_node(n)
        end = time.monotonic() + args.seconds
        while time.monotonic() < end and not stop.requested:
            ex.spin_once(timeout_sec=0.0 if busy() else 0.05)
            poll()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        args.out.write_text(json.dumps(result()))
        for n in reversed(nodes):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
