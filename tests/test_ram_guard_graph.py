"""A rogue publisher cannot take over a ram: with the lockstep graph running (plant, four
tendons), a second node publishing S = 3.0 m (ten times the stroke) on a_left's command topic
trips a_left's guard: /diagnostics says ERROR and names the rogue node, the ram holds and then
returns smoothly to neutral, never beyond its stroke, the deck stays calm; once the rogue is
gone the ram follows its tendon again. The other rams are untouched."""

from __future__ import annotations

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor

from bridge_graph.contract import CABLES, DIAGNOSTICS_TOPIC, anchorage_topic, command_topic
from bridge_msgs.msg import AnchorageState, TendonCommand
from bridge_plant.bridge import load_bridge
from bridge_plant.plant_node import COMMAND_QOS
from bridge_plant.ram_guard import GuardMode
from support.lockstep_graph import close_graph, lockstep_nodes, run_to_end, tendon_gains

pytestmark = pytest.mark.ros
RATE, STEPS, ROGUE_SAMPLES = 100.0, 500, 100


def test_a_rogue_publisher_cannot_take_over_a_ram() -> None:
    bridge = load_bridge("flexible")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    nodes = []
    try:
        plant, tendons = lockstep_nodes(
            ctx, "flexible", 3, RATE, 45.0, STEPS, tendon_gains(bridge, "acceleration", 0.1, 10.0)
        )
        nodes += [plant, *tendons]
        rogue = rclpy.create_node("rogue", context=ctx)
        nodes.append(rogue)
        # the rogue offers the QoS a ram requires (reliable, liveliness lease): the worst case
        pub = [rogue.create_publisher(TendonCommand, command_topic("a_left"), COMMAND_QOS)]
        seen = {"samples": 0}

        def attack(msg: AnchorageState) -> None:
            seen["samples"] += 1
            if seen["samples"] > ROGUE_SAMPLES:
                if pub:
                    rogue.destroy_publisher(pub.pop())
                return
            cmd = TendonCommand(cable_id="a_left", ram_displacement_m=3.0, mode=1)
            cmd.header.stamp = msg.header.stamp
            pub[0].publish(cmd)

        rogue.create_subscription(AnchorageState, anchorage_topic("a_left"), attack, 100)
        diags: list[DiagnosticStatus] = []
        rogue.create_subscription(
            DiagnosticArray,
            DIAGNOSTICS_TOPIC,
            lambda m: diags.extend(s for s in m.status if s.name == "bridge_plant: plant"),
            100,
        )
        applied: dict[str, list[float]] = {c: [] for c in CABLES}
        step = plant.plant.step

        def recording_step(ram: dict[str, float]) -> bool:
            for c in CABLES:
                applied[c].append(ram[c])
            return step(ram)

        plant.plant.step = recording_step
        for n in nodes:
            ex.add_node(n)
        run_to_end(ex, plant)
        for _ in range(20):
            ex.spin_once(timeout_sec=0.05)
        guard = plant.guard["a_left"]
        assert guard.trips >= 1
        assert "publishers" in guard.reason or "stroke" in guard.reason
        errors = [d for d in diags if d.level == DiagnosticStatus.ERROR]
        assert errors and any("rogue" in d.message for d in errors), [d.message for d in diags]
        stroke = plant.config.ram_limits.stroke_m
        a = applied["a_left"]
        assert max(abs(x) for x in a) <= stroke  # never beyond the stroke
        max_step = guard.max_step_m
        assert all(abs(y - x) <= max_step for x, y in zip(a, a[1:], strict=False))  # smooth
        assert guard.mode is GuardMode.FOLLOW  # the rogue is gone: following its tendon again
        assert all(plant.guard[c].trips == 0 for c in CABLES if c != "a_left")
        assert abs(plant.plant.outputs().z_left_m) < 0.1
    finally:
        close_graph(ex, nodes, ctx)
