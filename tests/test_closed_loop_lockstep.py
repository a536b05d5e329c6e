"""Lockstep ROS graph (plant node + four tendon nodes, one process) equals the in-process
simulator with this package's tendons, number for number."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from bridge_controller.params import simulator_tendons
from bridge_graph.contract import CABLES, command_topic, time_s
from bridge_msgs.msg import TendonCommand
from bridge_plant.bridge import load_bridge
from bridge_plant.simulator import run_simulation
from support.lockstep_graph import close_graph, lockstep_nodes, run_to_end, tendon_gains

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("sensor,eps,tau", [("acceleration", 0.1, 10.0), ("velocity", 0.5, 0.3)])
def test_lockstep_graph_equals_in_process_simulator(sensor, eps, tau) -> None:
    preset, seed, rate, wind, steps = "flexible", 3, 200.0, 45.0, 400
    bridge = load_bridge(preset)
    over = tendon_gains(bridge, sensor, eps, tau)
    # in-process
    tendons = simulator_tendons(over)
    log: dict[str, list] = {c: [] for c in CABLES}
    for c, t in zip(CABLES, tendons, strict=True):
        orig = t.update

        def rec(*a, _o=orig, _c=c, _t=t):
            s = _o(*a)
            log[_c].append((_t.last_command.stamp_s, s, _t.last_command.ram_velocity_mps))
            return s

        t.update = rec
    res, _ = run_simulation(
        bridge, wind, steps / rate, seed=seed, rate_hz=rate, engine="step", tendons=tendons
    )
    # ROS, lockstep
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    nodes = []
    try:
        plant, tendon_nodes = lockstep_nodes(ctx, preset, seed, rate, wind, steps, over)
        nodes += [plant, *tendon_nodes]
        got: dict[str, list] = {c: [] for c in CABLES}
        h = rclpy.create_node("cmd_listener", context=ctx)
        nodes.append(h)
        for c in CABLES:
            h.create_subscription(
                TendonCommand, command_topic(c), lambda m, c=c: got[c].append(m), 1000
            )
        for n in nodes:
            ex.add_node(n)
        run_to_end(ex, plant)
        for c in CABLES:
            ros = [
                (
                    time_s(m.header.stamp),
                    m.ram_displacement_m,
                    m.ram_velocity_mps,
                )
                for m in got[c]
                if m.mode == TendonCommand.MODE_ACTIVE
            ]
            sim = log[c]
            assert len(sim) == steps and len(ros) >= steps  # + the answer to the last sample
            assert [r[1:] for r in ros[:steps]] == [s[1:] for s in sim], c  # bit for bit
            assert [r[0] for r in ros[:steps]] == [s[0] for s in sim]
            assert any(r[1] != 0.0 for r in ros)
        # the ram work, hence the mean power, is the same
        assert plant.plant.energy_j / plant.plant.t_s == pytest.approx(res.mean_power_w, rel=1e-12)
        assert plant.plant.t_s == pytest.approx(res.simulated_s)
    finally:
        close_graph(ex, nodes, ctx)
