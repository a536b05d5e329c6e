"""Simulated identification experiments under control, for the tests and the benchmarks.

`controlled_record` runs the in-process simulator (bridge_plant.simulator) with the controller
package's four tendons, their probe dither on, and records what the monitor receives: every
sample's four ram commands (m), four anchorage displacements (m, up), and the wind (m/s).
`theory_modes` gives the analysis's exact roots (bridge_plant.flutter) per mode, open and
closed loop, to compare with. Plain module: no ROS.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bridge_controller.params import config_from_params, dither_parameters
from bridge_controller.servo import gains_from_nondimensional
from bridge_controller.tendon import SimulatorTendon, TendonController
from bridge_graph.contract import CABLES
from bridge_monitor.closed_loop_id import (
    ClosedLoopIdentifier,
    DitherSpec,
    OpenLoopResult,
    TendonLaw,
    law_from_tendon_config,
)
from bridge_plant import flutter
from bridge_plant.bridge import Bridge
from bridge_plant.derived import mode_frequencies_hz
from bridge_plant.sensors import SensorNoiseConfig
from bridge_plant.simulator import SimResult, TendonModel, run_simulation
from bridge_plant.timedomain import Plant
from bridge_plant.wind import WindSchedule

if TYPE_CHECKING:
    from bridge_monitor.monitor_core import MonitorCore


@dataclass
class ControlledRecord:
    """A record as the monitor sees it (SI units; rows are samples)."""

    t_s: np.ndarray
    rams_m: np.ndarray  # (n, 4) commanded ram displacement, CABLES order
    anchorage_m: np.ndarray  # (n, 4) anchorage displacement, up
    wind_mps: np.ndarray  # (n,) mean + along-wind fluctuation at deck height
    laws: dict[str, TendonLaw]
    dither: DitherSpec | None
    result: SimResult


def controlled_record(
    bridge: Bridge,
    wind: float | WindSchedule,
    duration_s: float,
    sensor: str,
    eps: float,
    tau: float,
    seed: int,
    rate_hz: float = 100.0,
    dither: dict[str, Any] | None = None,
    sensor_noise: SensorNoiseConfig | None = None,
    warmup_s: float = 0.0,
) -> ControlledRecord:
    """Simulate duration_s seconds under the law (sensor, eps, tau) with the dither
    (tendon parameters; default: `dither_parameters` for this bridge) and the sensors' noise
    (default: the typical sensors of bridge_plant.sensors; the tendons and the record see
    the measured values); the result's statistics are taken after warmup_s."""
    hz = mode_frequencies_hz(bridge)
    params = dict(
        sensor=sensor,
        eps=eps,
        tau=tau,
        omega_f_radps=bridge.omega_f_radps,
        t0_n=bridge.dead_load_tension_n,
        stay_stiffness_npm=bridge.stay_stiffness_npm,
        sin_phi=math.sin(bridge.stay_angle_rad),
        **(dither if dither is not None else dither_parameters(hz["bending"], hz["torsion"])),
    )
    cfg = config_from_params(params)
    tendons = [SimulatorTendon(TendonController(cfg, c)) for c in CABLES]
    t, rams, anch, wind_v = [], [], [], []

    def hook(k: int, plant: Plant, tl: Sequence[TendonModel], s: list[float]) -> None:
        out = plant.outputs()
        t.append(plant.t_s)
        rams.append(list(s))
        anch.append([out.anchorage[c].displacement_m for c in CABLES])
        wind_v.append(out.wind_mean_mps + out.wind_u_mps)

    noise = SensorNoiseConfig.typical() if sensor_noise is None else sensor_noise
    res, _ = run_simulation(
        bridge,
        wind,
        duration_s,
        tendons=tendons,
        seed=seed,
        rate_hz=rate_hz,
        on_sample=hook,
        sensor_noise=noise,
        warmup_s=warmup_s,
    )
    law, spec = law_from_tendon_config(cfg)
    return ControlledRecord(
        np.array(t),
        np.array(rams),
        np.array(anch),
        np.array(wind_v),
        dict.fromkeys(CABLES, law),
        spec,
        res,
    )


def identify_record(
    rec: ControlledRecord, bridge: Bridge, window_s: float, rate_hz: float = 100.0
) -> OpenLoopResult:
    """The open-loop modes from the newest whole dither periods within window_s."""
    ident = ClosedLoopIdentifier(CABLES, rate_hz, window_s, mode_frequencies_hz(bridge))
    ident.set_dither(rec.dither)
    ident.add_many(rec.t_s, rec.rams_m, rec.anchorage_m)
    return ident.update()


def theory_modes(
    bridge: Bridge, u_mps: float, sensor: str = "none", eps: float = 0.0, tau: float = 0.0
) -> list[tuple[float, float]]:
    """(frequency Hz, damping ratio) of the theory's oscillatory roots, by frequency."""
    p = flutter.poles(bridge, u_mps, sensor, eps, tau)
    return sorted((abs(q) / (2 * math.pi), -q.real / abs(q)) for q in p if q.imag > 1e-9)


def exact_open_loop(bridge: Bridge, u_mps: float) -> dict[str, tuple[float, float, float]]:
    """The analysis's exact open loop at u_mps in closed_loop_id's form: {mode: (wn rad/s,
    zeta, modal gain c)}, the gains the thesis's Gamma_g (bending) and Gamma_f (torsion). Closed
    with a law (closed_loop_id.closed_loop_poles) it has the thesis's closed-loop roots
    (test_closed_loop_id.py)."""
    modes = {}
    for p in flutter.poles(bridge, u_mps):
        if p.imag > 0:
            wn, zeta = abs(p), -p.real / abs(p)
            near_f = abs(wn - bridge.omega_f_radps) < abs(wn - bridge.omega_g_radps)
            kind = "torsion" if near_f else "bending"
            modes[kind] = (wn, zeta, bridge.gamma_f if near_f else bridge.gamma_g)
    return modes


def feed_monitor(core: MonitorCore, rec: ControlledRecord, tension_n: float = 2.77e6) -> None:
    """Feed a record to a MonitorCore as the node does: each tendon's law, then per sample the
    four anchorages (a constant tension, N), the deck (the a-station's left and right
    anchorages stand in for the midspan, the same first-mode shape), the wind and the four
    commands (ACTIVE)."""
    for c in CABLES:
        core.set_law(c, rec.laws[c], rec.dither)
    for k, t in enumerate(rec.t_s):
        y, s = rec.anchorage_m[k], rec.rams_m[k]
        for j, c in enumerate(CABLES):
            core.add_anchorage(c, t, tension_n, False, y[j])
        core.add_deck(t, y[0], y[1])
        core.add_wind(t, rec.wind_mps[k])
        for j, c in enumerate(CABLES):
            core.add_command(c, t, 0.0, s[j], 1)


def theory_laws(bridge: Bridge, sensor: str, eps: float, tau: float) -> dict[str, TendonLaw]:
    """Every cable's law as the monitor learns it, from the thesis's nondimensional gains eps
    and tau (eq 134) for this bridge."""
    r1, r0 = gains_from_nondimensional(eps, tau, bridge.omega_f_radps)
    return {c: TendonLaw(sensor, r1, r0) for c in CABLES}
