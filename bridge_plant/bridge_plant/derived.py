"""The parameters a run derives from its bridge and rate: written once, computed here only.

A scenario names its bridge, sample rate and duration once; every node parameter that follows
from them (the tendons' torsional frequency, stay tension, stiffness and angle and their dither
bands; the monitor's expected frequencies and deck rate; the plant's preset, rate and duration)
is a field of DerivedParameters, and each node's schema says which of its parameters takes
which field (`bridge_graph.schema.Param.derived`). The scenario loader, the in-process
simulator, `bridge-identify`, the monitor and the tests all use `derive`, so the numbers are
never typed by hand.

Plain Python: no rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from bridge_controller.params import dither_parameters
from bridge_graph.schema import NodeSchema
from bridge_plant.bridge import Bridge


@dataclass(frozen=True)
class DerivedParameters:
    """Bridge- and rate-derived values (SI units; frequencies in Hz unless _radps)."""

    preset: str
    rate_hz: float
    duration_s: float
    omega_f_radps: float
    dead_load_tension_n: float
    stay_stiffness_npm: float
    sin_phi: float
    bending_hz: float
    torsion_hz: float
    dither_bending_lo_hz: float
    dither_bending_hi_hz: float
    dither_torsion_lo_hz: float
    dither_torsion_hi_hz: float
    dither_bending_gain_lo_hz: float
    dither_bending_gain_hi_hz: float
    dither_torsion_gain_lo_hz: float
    dither_torsion_gain_hi_hz: float

    @property
    def expected_hz(self) -> dict[str, float]:
        """The mode-1 frequencies as the identification takes them: {bending, torsion} (Hz)."""
        return {"bending": self.bending_hz, "torsion": self.torsion_hz}

    def value(self, quantity: str) -> Any:
        """One derived quantity by name (a schema's `derived` entry)."""
        return getattr(self, quantity)


def mode_frequencies_hz(bridge: Bridge) -> dict[str, float]:
    """Mode-1 bending and torsion frequencies of the bridge (Hz): omega / (2 pi)."""
    return {
        "bending": bridge.omega_g_radps / (2 * math.pi),
        "torsion": bridge.omega_f_radps / (2 * math.pi),
    }


def derive(
    bridge: Bridge, preset: str = "", rate_hz: float = 0.0, duration_s: float = 0.0
) -> DerivedParameters:
    """The derived values of a run of `bridge` (named `preset`) at rate_hz for duration_s."""
    hz = mode_frequencies_hz(bridge)
    bands = dither_parameters(hz["bending"], hz["torsion"])
    return DerivedParameters(
        preset=preset or bridge.name,
        rate_hz=float(rate_hz),
        duration_s=float(duration_s),
        omega_f_radps=bridge.omega_f_radps,
        dead_load_tension_n=bridge.dead_load_tension_n,
        stay_stiffness_npm=bridge.stay_stiffness_npm,
        sin_phi=math.sin(bridge.stay_angle_rad),
        bending_hz=hz["bending"],
        torsion_hz=hz["torsion"],
        dither_bending_lo_hz=bands["dither_bending_lo_hz"],
        dither_bending_hi_hz=bands["dither_bending_hi_hz"],
        dither_torsion_lo_hz=bands["dither_torsion_lo_hz"],
        dither_torsion_hi_hz=bands["dither_torsion_hi_hz"],
        dither_bending_gain_lo_hz=bands["dither_bending_gain_lo_hz"],
        dither_bending_gain_hi_hz=bands["dither_bending_gain_hi_hz"],
        dither_torsion_gain_lo_hz=bands["dither_torsion_gain_lo_hz"],
        dither_torsion_gain_hi_hz=bands["dither_torsion_gain_hi_hz"],
    )


def node_parameters(
    schema: NodeSchema, derived: DerivedParameters, given: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The derived parameters of one node, for those not in `given` (given values win).

    Returns only the derived entries; merge them under the node's own parameters. A rate or
    duration of 0 (not known to the caller) is left out.
    """
    out: dict[str, Any] = {}
    for name, quantity in schema.derived_names().items():
        if given is not None and name in given:
            continue
        value = derived.value(quantity)
        if quantity in ("rate_hz", "duration_s") and not value:
            continue
        out[name] = value
    return out
