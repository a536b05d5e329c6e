"""The plant node, recording what its rams did: `python recording_plant.py OUT.json --ros-args ...`.

Runs bridge_plant's PlantNode as `ros2 run bridge_plant plant` does (same parameters, same
executor loop) and, at every step, notes the wall time (time.monotonic, s), the sample index,
and per cable the ram position the guard applied (m), the guard's mode, whether the tendon's
liveliness is alive, and the age of the last valid command (the plant's sample time minus the
stamp of the sample it answers, s; None before the first); every command age the plant measures
(its sensor-to-ram latency, the figure behind command_age_*_ms on its /diagnostics: wall time
from a sample to the arrival of a tendon's command answering it), with the wall time it was
measured; and its missed ticks as they grow. At the end (duration reached, SIGINT or SIGTERM)
it writes them to OUT.json as {"steps": [[t_s, k, {cable: [ram_m, mode, alive, age_s]}], ...],
"lost": [[sim t s, cable], ...], "max_step_m": {cable: m}, "max_command_age_s": s,
"stale": {cable: n}, "commands_lost": {cable: n}, "slow_publishes": [[t_s, wall s], ...] (each
sample's publish that took over SLOW_PUBLISH_S), "exit_code": n, "ages": [[t_s, age_s], ...],
"missed": [[t_s, k, missed ticks so far], ...] (one entry each time the count grew),
"missed_steps": n}. For tests that cannot put the plant in their own process (another network
namespace).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor

from bridge_graph.contract import CABLES
from bridge_plant.plant_node import PlantNode

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from support.stop_signal import stop_on_signals  # noqa: E402

#: A publish of one sample's seven messages that took longer than this (wall s) is noted.
SLOW_PUBLISH_S = 0.02


class TimedAges(list[float]):
    """The plant's latency_record: every command age (s), and in `at` when it was measured
    (time.monotonic(), s)."""

    def __init__(self) -> None:
        super().__init__()
        self.at: list[float] = []

    def append(self, age_s: float) -> None:
        self.at.append(time.monotonic())
        super().append(age_s)


def main(argv: list[str]) -> int:
    """Run the plant until it finishes; write the record to argv[1]; its exit code."""
    out = Path(argv[1])
    rclpy.init(args=argv[1:])
    node = PlantNode()
    steps: list[list[Any]] = []
    missed: list[list[Any]] = []
    ages = TimedAges()
    node.latency_record = ages
    step = node.plant.step

    def age(cable: str) -> float | None:
        """The age of the last valid command of `cable`'s ram (the plant's sample clock), s."""
        stamp = node.guard[cable].accepted_stamp_s
        return None if stamp is None else node.plant.t_s - stamp

    def recording_step(ram: dict[str, float]) -> bool:
        rams = {c: [ram[c], node.guard[c].mode.value, node.alive[c], age(c)] for c in CABLES}
        now = time.monotonic()
        steps.append([now, node.plant.k, rams])
        if node.missed_steps != (missed[-1][2] if missed else 0):
            missed.append([now, node.plant.k, node.missed_steps])
        return bool(step(ram))

    node.plant.step = recording_step  # type: ignore[method-assign, assignment]
    publish = node.publish_sample
    slow: list[list[float]] = []

    def timed_publish() -> None:
        t0 = time.monotonic()
        publish()
        if time.monotonic() - t0 > SLOW_PUBLISH_S:
            slow.append([t0, time.monotonic() - t0])

    node.publish_sample = timed_publish  # type: ignore[method-assign]
    stop = stop_on_signals()
    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    node.start()
    try:
        while not stop() and not node.finished:
            ex.spin_once(timeout_sec=0.1)
        if node.finished:
            node.flush()  # as the plant's own main: the last samples reach the recorder
    finally:
        record = {
            "steps": steps,
            "lost": node.lost,
            "max_step_m": {c: node.guard[c].max_step_m for c in CABLES},
            "max_command_age_s": node.config.ram_limits.max_command_age_s,
            "stale": {c: node.guard[c].stale for c in CABLES},
            "commands_lost": {c: node.command_gaps[c].lost for c in CABLES},
            "slow_publishes": slow,
            "exit_code": node.exit_code,
            "ages": [list(a) for a in zip(ages.at, ages, strict=True)],
            "missed": missed,
            "missed_steps": node.missed_steps,
        }
        out.write_text(json.dumps(record))
        ex.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return node.exit_code


if __name__ == "__main__":
    sys.exit(main(sys.argv))
