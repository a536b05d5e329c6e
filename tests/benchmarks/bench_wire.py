#!/usr/bin/env python3
"""The data path's messages as bytes: what a message costs published as an rclpy message or as
bytes packed by bridge_graph.wire.FixedCdr (as the plant and the tendons publish), and taken as
an rclpy message, raw, raw and decoded by rosbags alone, or raw and decoded as the nodes take
(bridge_graph.subscriptions.subscribe_decoded: rosbags for a first message, then the layout it
learned). Then decoding alone, without rclpy, for each per-sample topic. A script, not a test
(results: BENCHMARKS.md, "The data path's messages as bytes" and "The data path's messages
decoded by their layout").

    source ros_ws/activate
    python tests/benchmarks/bench_wire.py [--messages 3000] [--rounds 5]

One process, one EventsExecutor (spun with spin_once, as the nodes are), one publisher of
bridge_msgs/AnchorageState (the tendons' input, as the plant publishes it) and one subscriber
per variant. Each message is published and then spun for until its callback has run, so a
figure is the cost of one publish, one take and one callback. The variants run in turn, one
block of --messages each, for --rounds rounds (the machine's speed moves between blocks);
figures are each variant's median over the rounds, and ratios are against the first (an rclpy
message both ways: the data path before) in the same round.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))
from bench_graph import graph_qos, isolate_graph, spin_until  # noqa: E402

#: (what is published, how it is taken)
VARIANTS = (
    ("message", "message"),
    ("message", "raw"),
    ("message", "decoded"),
    ("FixedCdr bytes", "raw"),
    ("FixedCdr bytes", "decoded by rosbags alone"),
    ("FixedCdr bytes", "decoded"),
)


def label(variant: tuple[str, str]) -> str:
    return f"{variant[0]} -> {variant[1]}"


def run(messages: int, rounds: int) -> dict[str, list[float]]:
    import rclpy

    from bridge_graph import contract, spinning
    from bridge_graph.subscriptions import subscribe_decoded
    from bridge_graph.wire import Decoder, msgtype_of, topic_packer
    from bridge_msgs.msg import AnchorageState

    slow = Decoder(msgtype_of(AnchorageState), None, learn_layout=False)

    spinning.init([])
    node = rclpy.create_node("bench_wire")
    executor = spinning.make_executor("events")
    executor.add_node(node)
    heard = [0]

    def count(_msg: Any) -> None:
        heard[0] += 1

    makers: dict[str, Callable[[str], Any]] = {
        "message": lambda t: node.create_subscription(AnchorageState, t, count, graph_qos()),
        "raw": lambda t: node.create_subscription(AnchorageState, t, count, graph_qos(), raw=True),
        "decoded": lambda t: subscribe_decoded(node, AnchorageState, t, count, graph_qos()),
        # as subscribe_decoded before its Decoder learned layouts (no error handling)
        "decoded by rosbags alone": lambda t: node.create_subscription(
            AnchorageState, t, lambda data: count(slow(data)), graph_qos(), raw=True
        ),
    }
    topic0 = contract.anchorage_topic("a_left")
    msg = AnchorageState(displacement_m=0.01, velocity_mps=0.02)
    for path, value in contract.fixed_strings(topic0).items():
        *parents, name = path.split(".")
        setattr(functools.reduce(getattr, parents, msg), name, value)
    packer = topic_packer(topic0)
    values = tuple(functools.reduce(getattr, path.split("."), msg) for path in packer.fields)

    def publish_message(pub: Any) -> None:
        pub.publish(msg)

    def publish_bytes(pub: Any) -> None:
        pub.publish(packer.pack(*values))

    publishers = {"message": publish_message, "FixedCdr bytes": publish_bytes}
    us: dict[tuple[str, str], list[float]] = {v: [] for v in VARIANTS}
    try:
        for r in range(rounds):
            for i, variant in enumerate(VARIANTS):
                topic = f"bench_wire_{r}_{i}"
                sub = makers[variant[1]](topic)
                pub = node.create_publisher(AnchorageState, topic, graph_qos())
                publish = publishers[variant[0]]
                if not spin_until(executor, lambda p=pub: p.get_subscription_count() > 0, 5.0):
                    raise RuntimeError(f"{label(variant)}: the subscription never matched")
                for _ in range(200):  # warm-up
                    heard[0] = 0
                    publish(pub)
                    spin_until(executor, lambda: heard[0] > 0, 1.0, 0.1)
                start = time.perf_counter()
                for _ in range(messages):
                    heard[0] = 0
                    publish(pub)
                    while heard[0] == 0:
                        executor.spin_once(timeout_sec=0.1)
                us[variant].append(1e6 * (time.perf_counter() - start) / messages)
                node.destroy_publisher(pub)
                node.destroy_subscription(sub)
            print(
                f"round {r + 1}: " + ", ".join(f"{label(v)} {us[v][-1]:.1f} us" for v in VARIANTS),
                flush=True,
            )
    finally:
        spinning.close(executor, [node])
    return us


def decode_only(rounds: int, n: int = 20000) -> None:
    """Decoding alone, no rclpy: each per-sample topic's bytes (as the plant and the tendons
    publish them) by rosbags' deserializer and by the layout a Decoder learns, alternated for
    `rounds` rounds of n messages; medians, and the ratio in each round."""
    from bridge_graph import contract
    from bridge_graph.wire import Decoder, topic_packer

    topics = [
        contract.CLOCK_TOPIC,
        contract.anchorage_topic("a_left"),
        contract.DECK_TOPIC,
        contract.WIND_TOPIC,
        contract.command_topic("a_left"),
    ]
    print(f"\n{'decoding alone (us a message)':34} {'rosbags':>9} {'layout':>9} {'ratio':>7}")
    for topic in topics:
        packer = topic_packer(topic)
        data = packer.pack(
            *(0.25 + i if t.startswith("float") else 1 for i, t in enumerate(packer._types))
        )
        slow, fast = Decoder(packer.msgtype, None, False), Decoder(packer.msgtype)
        assert slow(data) == fast(data) and fast.layout is not None
        times: dict[str, list[float]] = {"rosbags": [], "layout": []}
        for _ in range(rounds):
            for name, decode in (("rosbags", slow), ("layout", fast)):
                start = time.perf_counter()
                for _ in range(n):
                    decode(data)
                times[name].append(1e6 * (time.perf_counter() - start) / n)
        ratio = statistics.median(
            f / r for f, r in zip(times["layout"], times["rosbags"], strict=True)
        )
        print(
            f"{packer.msgtype:34} {statistics.median(times['rosbags']):9.2f} "
            f"{statistics.median(times['layout']):9.2f} {ratio:7.2f}"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=3000, help="messages per block (3000)")
    ap.add_argument("--rounds", type=int, default=5, help="rounds of the variants (5)")
    args = ap.parse_args()
    isolate_graph()
    us = run(args.messages, args.rounds)
    base = us[VARIANTS[0]]
    print(f"\n{'published -> taken':44} {'us a message (median)':>22} {'/ first (median)':>18}")
    for v in VARIANTS:
        ratios = [x / b for x, b in zip(us[v], base, strict=True)]
        print(f"{label(v):44} {statistics.median(us[v]):22.1f} {statistics.median(ratios):18.2f}")
    saved = [b - x for x, b in zip(us[VARIANTS[-1]], base, strict=True)]
    print(f"\nthe data path now saves {statistics.median(saved):.1f} us a message (median)")
    decode_only(args.rounds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
