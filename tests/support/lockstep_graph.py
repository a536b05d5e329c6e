"""The lockstep closed loop in one test process: a plant node and four active tendon nodes.

Shared by the tests that run the ROS graph in lockstep (graph equal to the in-process
simulator; every published message recorded). Needs rclpy and the built workspace.
"""

from __future__ import annotations

import time
from typing import Any

import rclpy
from rclpy.parameter import Parameter

from bridge_controller.tendon_node import TendonNode
from bridge_graph.contract import CABLES
from bridge_plant.bridge import Bridge
from bridge_plant.plant_node import PlantNode


def tendon_gains(bridge: Bridge, sensor: str, eps: float, tau: float) -> dict[str, Any]:
    """Tendon node parameters of a feedback law on `bridge` (its w_f, T0 and stay stiffness)."""
    return {
        "sensor": sensor,
        "eps": eps,
        "tau": tau,
        "omega_f_radps": bridge.omega_f_radps,
        "t0_n": bridge.dead_load_tension_n,
        "stay_stiffness_npm": bridge.stay_stiffness_npm,
    }


def active_tendon(ctx: Any, cable: str, gains: dict[str, Any], **kwargs: Any) -> TendonNode:
    """The tendon node of `cable` with `gains` (tendon_gains), configured and activated."""
    n = TendonNode(
        f"tendon_{cable}",
        context=ctx,
        parameter_overrides=[
            Parameter("cable", value=cable),
            Parameter("time_source", value="stamps"),
            *[
                Parameter(k, value=float(v) if not isinstance(v, str) else v)
                for k, v in gains.items()
            ],
        ],
        **kwargs,
    )
    n.trigger_configure()
    n.trigger_activate()
    return n


def active_tendons(ctx: Any, gains: dict[str, Any]) -> list[TendonNode]:
    """The four tendon nodes with `gains`, configured and activated."""
    return [active_tendon(ctx, c, gains) for c in CABLES]


def lockstep_nodes(
    ctx: Any,
    preset: str,
    seed: int,
    rate_hz: float,
    wind_mps: float,
    steps: int,
    gains: dict[str, Any] | None,
    startup_wait_s: float = 10.0,
) -> tuple[PlantNode, list[TendonNode]]:
    """A lockstep PlantNode running `steps` samples and the four tendon nodes, activated (none
    with `gains` None: the plant alone, for a graph whose tendons run elsewhere)."""
    plant = PlantNode(
        context=ctx,
        parameter_overrides=[
            Parameter("preset", value=preset),
            Parameter("seed", value=seed),
            Parameter("rate_hz", value=rate_hz),
            Parameter("wind_mps", value=wind_mps),
            Parameter("duration_s", value=steps / rate_hz),
            Parameter("startup_wait_s", value=startup_wait_s),
            Parameter("command_timeout_s", value=10.0),
        ],
    )
    return plant, [] if gains is None else active_tendons(ctx, gains)


def run_to_end(executor: Any, plant: PlantNode, timeout_s: float = 120.0) -> None:
    """Start the plant, spin until it has finished; assert a clean end with no timeouts."""
    plant.start()
    end = time.monotonic() + timeout_s
    while not plant.finished and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    assert plant.finished and plant.exit_code == 0
    assert sum(plant.timeouts.values()) == 0


def close_graph(executor: Any, nodes: list[Any], context: Any) -> None:
    """Remove and destroy the nodes (last first), shut the executor and the context down."""
    for n in reversed(nodes):
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()
    rclpy.shutdown(context=context)
