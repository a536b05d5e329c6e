#!/usr/bin/env python3
"""What a callback costs on the EventsExecutor spun with spin_once, and in the batches a node
group spins in (bridge_graph.spinning.Batches). A script, not a test (results: BENCHMARKS.md,
"The node group's batches").

    source ros_ws/activate
    python tests/benchmarks/bench_batches.py                 # about 10 s
    python tests/benchmarks/bench_batches.py --rounds 9 --callbacks 20000

One node, one EventsExecutor, a subscription that answers each AnchorageState it takes with the
next one on the same topic (published as bytes, taken raw: the data path's way), so there is
always exactly one callback ready. Each round runs `--callbacks` callbacks with spin_once and
then as many batches of 20 ms as they take, alternately; the figure is the wall time per
callback (us), the median over the rounds, and the ratio batches / spin_once.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1]))  # tests/, for support

from support.ros_domain import claim_domain  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_batches", description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=5, help="alternated rounds (default 5)")
    p.add_argument("--callbacks", type=int, default=10000, help="callbacks a round and way")
    a = p.parse_args(argv)
    if a.rounds < 1 or a.callbacks < 100:
        p.error("--rounds must be >= 1 and --callbacks >= 100")
    import os

    os.environ["ROS_DOMAIN_ID"] = str(claim_domain())
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy

    from bridge_graph import spinning, wire
    from bridge_graph.contract import anchorage_topic
    from bridge_msgs.msg import AnchorageState

    context = rclpy.Context()
    spinning.init([], context=context)
    node = rclpy.create_node("bench_batches", context=context)
    topic = anchorage_topic("a_left")
    pack = wire.topic_packer(topic).pack
    pub = node.create_publisher(AnchorageState, topic, 10)
    count = {"n": 0}
    message = pack(0, 0, 0.0, 0.0, 0.0, 0.0, False)

    def answer(_data: bytes) -> None:
        count["n"] += 1
        pub.publish(message)

    node.create_subscription(AnchorageState, topic, answer, 10, raw=True)
    executor = spinning.make_executor("events", context=context)
    executor.add_node(node)
    batches = spinning.Batches(executor, node, 0.02)
    once_us: list[float] = []
    batch_us: list[float] = []
    try:
        pub.publish(message)
        for _ in range(200):  # the first callbacks of a connection
            executor.spin_once(timeout_sec=1.0)
        for _ in range(a.rounds):
            n0, t0 = count["n"], time.perf_counter()
            while count["n"] - n0 < a.callbacks:
                executor.spin_once(timeout_sec=1.0)
            once_us.append(1e6 * (time.perf_counter() - t0) / (count["n"] - n0))
            n0, t0 = count["n"], time.perf_counter()
            while count["n"] - n0 < a.callbacks:
                batches.spin()
            batch_us.append(1e6 * (time.perf_counter() - t0) / (count["n"] - n0))
        batches.destroy()
    finally:
        spinning.close(executor, [node], context=context)
    once, batch = statistics.median(once_us), statistics.median(batch_us)
    print(f"load {os.getloadavg()[0]:.1f}; {a.rounds} rounds of {a.callbacks} callbacks a way")
    print("| spinning | us per callback, median | rounds |")
    print("|---|---|---|")
    print(f"| spin_once | {once:.2f} | {', '.join(f'{x:.2f}' for x in once_us)} |")
    print(f"| Batches (20 ms) | {batch:.2f} | {', '.join(f'{x:.2f}' for x in batch_us)} |")
    print(f"batches / spin_once: {batch / once:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
