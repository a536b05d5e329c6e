#!/usr/bin/env python3
"""The data path's messages as bytes: what a message costs taken as an rclpy message, taken
raw, and taken raw and decoded by rosbags (bridge_graph.subscriptions.subscribe_decoded). A
script, not a test (results: BENCHMARKS.md, "The data path's messages as bytes").

    source ros_ws/activate
    python tests/benchmarks/bench_wire.py [--messages 3000] [--rounds 5]

One process, one EventsExecutor (spun with spin_once, as the nodes are), one publisher of
bridge_msgs/AnchorageState (the tendons' input, as the plant publishes it) and one subscriber
per variant. Each message is published and then spun for until its callback has run, so a
figure is the cost of one publish, one take and one callback. The variants run in turn, one
block of --messages each, for --rounds rounds (the machine's speed moves between blocks);
figures are each variant's median over the rounds, and ratios are against "rclpy message" in
the same round. The publish is the same in every variant, so the differences are the take's.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))
from bench_graph import graph_qos, isolate_graph, spin_until  # noqa: E402

VARIANTS = ("rclpy message", "raw bytes", "raw, decoded (subscribe_decoded)")


def run(messages: int, rounds: int) -> dict[str, list[float]]:
    import rclpy

    from bridge_graph import spinning
    from bridge_graph.subscriptions import subscribe_decoded
    from bridge_msgs.msg import AnchorageState

    spinning.init([])
    node = rclpy.create_node("bench_wire")
    executor = spinning.make_executor("events")
    executor.add_node(node)
    heard = [0]

    def count(_msg: Any) -> None:
        heard[0] += 1

    makers: dict[str, Callable[[str], Any]] = {
        VARIANTS[0]: lambda t: node.create_subscription(AnchorageState, t, count, graph_qos()),
        VARIANTS[1]: lambda t: node.create_subscription(
            AnchorageState, t, count, graph_qos(), raw=True
        ),
        VARIANTS[2]: lambda t: subscribe_decoded(node, AnchorageState, t, count, graph_qos()),
    }
    msg = AnchorageState(cable_id="a_left", displacement_m=0.01, velocity_mps=0.02)
    msg.header.frame_id = "anchorage_a_left"
    us: dict[str, list[float]] = {v: [] for v in VARIANTS}
    try:
        for r in range(rounds):
            for i, variant in enumerate(VARIANTS):
                topic = f"bench_wire_{r}_{i}"
                sub = makers[variant](topic)
                pub = node.create_publisher(AnchorageState, topic, graph_qos())
                if not spin_until(executor, lambda p=pub: p.get_subscription_count() > 0, 5.0):
                    raise RuntimeError(f"{variant}: the subscription never matched")
                for _ in range(200):  # warm-up
                    heard[0] = 0
                    pub.publish(msg)
                    spin_until(executor, lambda: heard[0] > 0, 1.0, 0.1)
                start = time.perf_counter()
                for _ in range(messages):
                    heard[0] = 0
                    pub.publish(msg)
                    while heard[0] == 0:
                        executor.spin_once(timeout_sec=0.1)
                us[variant].append(1e6 * (time.perf_counter() - start) / messages)
                node.destroy_publisher(pub)
                node.destroy_subscription(sub)
            print(
                f"round {r + 1}: " + ", ".join(f"{v} {us[v][-1]:.1f} us" for v in VARIANTS),
                flush=True,
            )
    finally:
        spinning.close(executor, [node])
    return us


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=3000, help="messages per block (3000)")
    ap.add_argument("--rounds", type=int, default=5, help="rounds of the three variants (5)")
    args = ap.parse_args()
    isolate_graph()
    us = run(args.messages, args.rounds)
    base = us[VARIANTS[0]]
    print(f"\n{'variant':34} {'us a message (median)':>22} {'/ rclpy message (median)':>25}")
    for v in VARIANTS:
        ratios = [x / b for x, b in zip(us[v], base, strict=True)]
        print(f"{v:34} {statistics.median(us[v]):22.1f} {statistics.median(ratios):25.2f}")
    saved = [b - x for x, b in zip(us[VARIANTS[2]], base, strict=True)]
    print(f"\ndecoded saves {statistics.median(saved):.1f} us a message (median of the rounds)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
